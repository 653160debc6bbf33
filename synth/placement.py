"""Placing parts on the table: stable resting poses, no two parts overlapping.

Two arrangements, mixed by ``PartsConfig.clutter``:

- *spread* (``clutter = 0``, the default): each part rests on the table in one of its stable
  poses (``trimesh.poses.compute_stable_poses``, drawn by probability, random yaw), at a
  random spot of the spread disc whose bounding circle clears those of the parts already
  there. A part with no free spot is left out.
- *pile*: the part, in the same kind of stable pose, is dropped at a random point within
  ``pile_radius_m`` of the table centre and lowered straight down until it touches the table
  or a part already placed (:func:`drop_height`). With ``clutter = c`` each part goes on the
  pile with probability ``c`` (``1``: every part, one heap), else it is spread.

The pile is an approximation of rigid-body settling, not physics: a dropped part keeps the
orientation of a pose that is stable *on the table* and only translates vertically, so it
can come to rest balanced on an edge or a point of the parts below, where a real part
would tip or slide. What holds is geometric: every part touches support (the table, or
another part within ``contact_gap_m`` plus the ray-sampling error, well under 1 mm) and no two
parts interpenetrate (checked with an exact manifold intersection; a part found overlapping
is nudged up until the overlap volume is below ``1e-11`` m^3).
"""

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
    clutter: float = 0.0
    """Probability that a part is dropped onto the pile at the table centre instead of being
    placed apart (0 = all apart, as always; 1 = one pile). See the module docstring."""
    pile_radius_m: float = 0.04
    """Radius of the disc around the table centre in which pile parts are dropped, metres."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.clutter <= 1.0:
            raise ValueError(f"parts.clutter must be in [0, 1], got {self.clutter}")
        if self.pile_radius_m < 0:
            raise ValueError(f"parts.pile_radius_m must be >= 0, got {self.pile_radius_m}")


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


CONTACT_GAP_M = 5e-5
"""Gap left between a dropped part and the part it rests on (float32 ray hits and exactly
coplanar faces would otherwise give slivers of overlap), metres."""
PROBE_SPACING_M = 0.001
"""Spacing of the probe points along mesh edges in :func:`probe_points`, metres."""
OVERLAP_TOL_M3 = 1e-11
"""Intersection volume above which two parts count as interpenetrating, m^3."""


def probe_points(mesh: trimesh.Trimesh, spacing: float = PROBE_SPACING_M) -> np.ndarray:
    """(N, 3) points on ``mesh``: its vertices and points every ``spacing`` along its edges
    (edge-edge contacts between two meshes are missed by vertices alone)."""
    edges = mesh.edges_unique
    a, b = mesh.vertices[edges[:, 0]], mesh.vertices[edges[:, 1]]
    k = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / spacing).astype(int) - 1, 0)
    rows = np.repeat(np.arange(len(edges)), k)
    starts = np.cumsum(k) - k
    t = (np.arange(k.sum()) - np.repeat(starts, k) + 1) / np.repeat(k + 1, k)
    inner = a[rows] + (b[rows] - a[rows]) * t[:, None]
    return np.vstack([mesh.vertices, inner])


def _vertical_hits(target: trimesh.Trimesh, origins: np.ndarray, up: bool) -> np.ndarray:
    """Distance along z from each origin to its first hit on ``target`` (inf for a miss)."""
    d = np.full(len(origins), np.inf)
    if len(origins) == 0:
        return d
    dirs = np.tile([0.0, 0.0, 1.0 if up else -1.0], (len(origins), 1))
    locs, idx, _tri = target.ray.intersects_location(origins, dirs, multiple_hits=False)
    if len(idx):
        gap = (locs[:, 2] - origins[idx, 2]) * (1.0 if up else -1.0)
        np.minimum.at(d, idx, gap)
    return d


def _xy_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two (2, 3) bounds overlap in x and y."""
    return bool(np.all(a[0, :2] <= b[1, :2]) and np.all(b[0, :2] <= a[1, :2]))


def overlap_volume(a: trimesh.Trimesh, b: trimesh.Trimesh) -> float:
    """Volume of the intersection of two watertight meshes (manifold engine), m^3."""
    if not np.all(a.bounds[0] <= b.bounds[1]) or not np.all(b.bounds[0] <= a.bounds[1]):
        return 0.0
    inter = trimesh.boolean.intersection([a, b], engine="manifold")
    return 0.0 if inter.is_empty else float(abs(inter.volume))


def drop_height(
    mesh: trimesh.Trimesh,
    supports: list[tuple[trimesh.Trimesh, np.ndarray]],
    gap: float = CONTACT_GAP_M,
) -> float:
    """Height z to lift ``mesh`` (resting on z = 0, at its final x, y) by so that, lowered
    straight down from above everything, it stops on the table or on a support.

    ``supports`` are ``(world mesh, its probe points)`` of the parts already placed. The
    clearance is the smallest vertical gap of rays cast down from the probe points of
    ``mesh`` onto the supports and up from the supports' probe points onto ``mesh``; a
    part resting on another is left ``gap`` above it. The result is checked with exact
    manifold intersections and raised in small steps while any overlap remains.
    """
    bounds = mesh.bounds
    near = [(m, p) for m, p in supports if _xy_overlap(bounds, m.bounds)]
    if not near:
        return 0.0
    lift = max(m.bounds[1, 2] for m, _ in near) + 0.01
    moving = mesh.copy()
    moving.apply_translation((0.0, 0.0, lift))
    below = trimesh.util.concatenate([m for m, _ in near]) if len(near) > 1 else near[0][0]
    down = _vertical_hits(below, probe_points(moving), up=False)
    ups = [p[(p[:, 0] >= bounds[0, 0]) & (p[:, 0] <= bounds[1, 0])] for _, p in near]
    ups = np.vstack(ups)
    ups = ups[(ups[:, 1] >= bounds[0, 1]) & (ups[:, 1] <= bounds[1, 1])]
    up = _vertical_hits(moving, ups, up=True)
    clearance = min(float(down.min(initial=np.inf)), float(up.min(initial=np.inf)))
    if clearance >= lift:  # nothing below before the table
        return 0.0
    z = lift - clearance + gap
    step = 1e-4
    for _ in range(30):
        placed = mesh.copy()
        placed.apply_translation((0.0, 0.0, z))
        if all(overlap_volume(placed, m) <= OVERLAP_TOL_M3 for m, _ in near):
            break
        z += step
        step *= 1.5
    return z


class Placer:
    """The parts on one table so far, and where the next one goes."""

    def __init__(self, cfg: PartsConfig) -> None:
        self.cfg = cfg
        self.circles: list[tuple[np.ndarray, float]] = []
        self.supports: list[tuple[trimesh.Trimesh, np.ndarray]] = []

    def place(self, mesh: trimesh.Trimesh, rng: np.random.Generator, keep: bool = False):
        """A (4, 4) pose of ``mesh`` on the table, or None when a spread part finds no free
        spot (``keep``: try wider discs, then drop it on the pile, never None)."""
        cfg = self.cfg
        T = resting_pose(mesh, rng)
        xy = trimesh.transform_points(mesh.vertices, T)[:, :2]
        radius = float(np.linalg.norm(xy, axis=1).max())
        pile = cfg.clutter >= 1.0 or (cfg.clutter > 0 and rng.uniform() < cfg.clutter)
        c = None if pile else free_spot(radius, self.circles, cfg.spread_m, rng)
        if c is None and not pile and keep:
            for grow in (1.5, 2.25, 3.0):
                c = free_spot(radius, self.circles, cfg.spread_m * grow, rng)
                if c is not None:
                    break
            pile = c is None
        if pile:
            r, a = cfg.pile_radius_m * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
            c = np.array([r * np.cos(a), r * np.sin(a)])
        if c is None:
            return None
        T = T.copy()
        T[:2, 3] += c
        world = mesh.copy()
        world.apply_transform(T)
        if pile:
            z = drop_height(world, self.supports)
            T[2, 3] += z
            world.apply_translation((0.0, 0.0, z))
        self.circles.append((c, radius))
        if cfg.clutter > 0 or keep:  # probes are only needed to drop parts on the others
            self.supports.append((world, probe_points(world)))
        return T


def part_choices(cfg: PartsConfig) -> list[str | MeshSpec]:
    """What a part can be: the families of ``cfg`` and its CAD folder's parts."""
    return [*cfg.families, *cad_parts(cfg.cad_folder, cfg.cad_units_m)]


def draw_part(choices: list[str | MeshSpec], rng: np.random.Generator) -> MeshSpec:
    """One part: a choice, and for a family, its parameters."""
    choice = choices[int(rng.integers(len(choices)))]
    return choice if isinstance(choice, MeshSpec) else MeshSpec(choice, sample_params(choice, rng))


def draw_parts(cfg: PartsConfig, rng: np.random.Generator) -> list[MeshSpec]:
    """The parts of a scene, without poses (the capture protocol poses them per scene)."""
    n = int(rng.integers(cfg.count[0], cfg.count[1] + 1))
    choices = part_choices(cfg)
    return [draw_part(choices, rng) for _ in range(n)]


def pose_parts(
    cfg: PartsConfig, specs: list[MeshSpec], rng: np.random.Generator
) -> list[tuple[MeshSpec, tuple]]:
    """Poses of the given parts, every one of them kept (see :meth:`Placer.place`)."""
    placer = Placer(cfg)
    return [(spec, matrix4(placer.place(build_mesh(spec), rng, keep=True))) for spec in specs]


def place_parts(
    cfg: PartsConfig, rng: np.random.Generator, on_placed=None
) -> list[tuple[MeshSpec, tuple]]:
    """Draw parts and their poses: ``[(mesh, T_world_obj), ...]`` resting on the table.

    ``on_placed(mesh_spec)`` is called right after each part is placed (the sampler draws the
    part's material there, keeping one generator stream per scene). A spread part with no
    free spot is left out: a scene has fewer parts, never overlapping ones. With
    ``clutter = 0`` nothing more is drawn than before piles existed.
    """
    n = int(rng.integers(cfg.count[0], cfg.count[1] + 1))
    choices = part_choices(cfg)
    placer = Placer(cfg)
    out = []
    for _ in range(n):
        spec = draw_part(choices, rng)
        T = placer.place(build_mesh(spec), rng)
        if T is None:
            continue
        out.append((spec, matrix4(T)))
        if on_placed is not None:
            on_placed(spec)
    return out
