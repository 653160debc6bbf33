"""Placing parts on the table: stable resting poses, no two parts overlapping."""

from __future__ import annotations

import functools
import sys
from dataclasses import dataclass

import numpy as np
import trimesh

from synth.cad import scan_cad_folder
from synth.materials import MATERIAL_PRESETS
from synth.parts import PART_FAMILIES, build_mesh, sample_params
from synth.scenes import MeshSpec, matrix4


@dataclass(frozen=True)
class PartsConfig:
    """Which parts go on the table and how many."""

    families: tuple[str, ...] = tuple(k for k in PART_FAMILIES if k != "box")
    """Part families of ``synth.parts`` to draw from, uniformly (default: every industrial
    family; ``box`` is a test target)."""
    count: tuple[int, int] = (2, 5)
    """Inclusive range of the number of parts per scene."""
    materials: tuple[str, ...] = tuple(MATERIAL_PRESETS)
    """Material presets to draw from, uniformly (see ``synth.materials.MATERIAL_PRESETS``)."""
    spread_m: float = 0.15
    """Radius of the disc on the table in which part centres are placed, metres."""
    cad_folder: str = ""
    """A folder of the user's STL/OBJ/PLY/GLB parts; each file joins ``families`` as one more
    choice ("" = none). Bad files are reported on stderr and left out."""
    cad_units_m: float = 0.001
    """Metres per unit of the CAD files (0.001 = millimetres)."""


def resting_pose(mesh: trimesh.Trimesh, rng: np.random.Generator) -> np.ndarray:
    """(4, 4) stable resting pose on z = 0, drawn by its probability, with a random yaw."""
    transforms, probs = trimesh.poses.compute_stable_poses(mesh, n_samples=1)
    probs = np.asarray(probs, np.float64)
    T = transforms[rng.choice(len(transforms), p=probs / probs.sum())]
    yaw = trimesh.transformations.rotation_matrix(rng.uniform(0, 2 * np.pi), (0, 0, 1))
    T = yaw @ T
    bounds = trimesh.transform_points(mesh.vertices, T)
    T[:3, 3] -= [*bounds[:, :2].mean(axis=0), bounds[:, 2].min()]
    return T


def free_spot(
    radius: float, placed: list[tuple[np.ndarray, float]], spread_m: float, rng: np.random.Generator
) -> np.ndarray | None:
    """A centre (2,) in the spread disc whose bounding circle clears all placed ones, or None."""
    for _attempt in range(50):
        r = spread_m * np.sqrt(rng.uniform())
        a = rng.uniform(0, 2 * np.pi)
        c = np.array([r * np.cos(a), r * np.sin(a)])
        if all(np.linalg.norm(c - c2) > radius + r2 + 0.005 for c2, r2 in placed):
            return c
    return None


@functools.lru_cache(maxsize=8)
def cad_parts(folder: str, units_m: float) -> tuple[MeshSpec, ...]:
    """The MeshSpecs of the good CAD files of ``folder`` (sorted); bad files are reported."""
    if not folder:
        return ()
    scan = scan_cad_folder(folder, units_m)
    for _path, msg in scan.errors:
        print(f"skipping CAD file: {msg}", file=sys.stderr)
    return tuple(scan.mesh_specs())


def place_parts(
    cfg: PartsConfig, rng: np.random.Generator, on_placed=None
) -> list[tuple[MeshSpec, tuple]]:
    """Draw parts and their poses: ``[(mesh, T_world_obj), ...]`` resting on z = 0.

    ``on_placed(mesh_spec)`` is called right after each part is placed (the sampler draws the
    part's material there, keeping one generator stream per scene). A part with no free spot
    is left out: a scene has fewer parts, never overlapping ones.
    """
    n = int(rng.integers(cfg.count[0], cfg.count[1] + 1))
    choices: list[str | MeshSpec] = [*cfg.families, *cad_parts(cfg.cad_folder, cfg.cad_units_m)]
    placed: list[tuple[np.ndarray, float]] = []
    out = []
    for _ in range(n):
        choice = choices[int(rng.integers(len(choices)))]
        spec = (
            choice if isinstance(choice, MeshSpec) else MeshSpec(choice, sample_params(choice, rng))
        )
        mesh = build_mesh(spec)
        T = resting_pose(mesh, rng)
        xy = trimesh.transform_points(mesh.vertices, T)[:, :2]
        radius = float(np.linalg.norm(xy, axis=1).max())
        c = free_spot(radius, placed, cfg.spread_m, rng)
        if c is None:
            continue
        placed.append((c, radius))
        T = T.copy()
        T[:2, 3] += c
        out.append((spec, matrix4(T)))
        if on_placed is not None:
            on_placed(spec)
    return out
