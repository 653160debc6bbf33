"""The seeded scene sampler: (SceneConfig, seed, index) -> SceneSpec.

Scene ``k`` of a batch with seed ``s`` draws from its own generator,
``np.random.default_rng(SeedSequence([s, k]))``, so a scene is the same whatever the worker
count, shard or retry.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from realdata.camera import D415_COLOR, look_at
from synth.parts import PART_FAMILIES, build_part, sample_params
from synth.scenes import (
    LightSpec,
    MaterialSpec,
    MeshSpec,
    ObjectSpec,
    SceneSpec,
    SensorSpec,
    TableSpec,
    ViewSpec,
    matrix4,
)

# name -> (material id, base colour range low/high (linear RGB), metallic, roughness range)
MATERIAL_PRESETS: dict[str, tuple[int, tuple, tuple, float, tuple[float, float]]] = {
    "steel": (1, (0.50, 0.50, 0.52), (0.62, 0.62, 0.64), 1.0, (0.15, 0.45)),
    "aluminium": (2, (0.85, 0.86, 0.87), (0.92, 0.92, 0.93), 1.0, (0.10, 0.40)),
    "chrome": (3, (0.55, 0.56, 0.58), (0.60, 0.60, 0.62), 1.0, (0.02, 0.08)),
    "brass": (4, (0.80, 0.60, 0.25), (0.90, 0.70, 0.35), 1.0, (0.15, 0.40)),
    "copper": (5, (0.85, 0.45, 0.30), (0.95, 0.55, 0.38), 1.0, (0.15, 0.40)),
    "painted": (6, (0.05, 0.05, 0.05), (0.70, 0.70, 0.70), 0.0, (0.30, 0.70)),
}
# name -> material preset of the table top; the paper's three backgrounds.
TABLE_PRESETS: dict[str, tuple[int, tuple, tuple, float, tuple[float, float]]] = {
    "white": (10, (0.75, 0.75, 0.75), (0.85, 0.85, 0.85), 0.0, (0.5, 0.8)),
    "blue": (11, (0.05, 0.10, 0.45), (0.10, 0.18, 0.60), 0.0, (0.5, 0.8)),
    "metal": (12, (0.55, 0.55, 0.57), (0.65, 0.65, 0.67), 1.0, (0.20, 0.40)),
}


@dataclass(frozen=True)
class PartsConfig:
    """Which parts go on the table and how many."""

    families: tuple[str, ...] = ("l_bracket", "hex_nut", "washer", "flange", "shaft")
    """Part families of ``synth.parts`` to draw from, uniformly."""
    count: tuple[int, int] = (2, 5)
    """Inclusive range of the number of parts per scene."""
    materials: tuple[str, ...] = ("steel", "aluminium", "chrome", "brass", "copper", "painted")
    """Material presets to draw from, uniformly (see ``MATERIAL_PRESETS``)."""
    spread_m: float = 0.15
    """Radius of the disc on the table in which part centres are placed, metres."""


@dataclass(frozen=True)
class RigConfig:
    """Camera views on a hemisphere around the table centre, D415 colour intrinsics."""

    views: int = 4
    """Number of views, evenly spaced in azimuth (plus jitter)."""
    distance_m: tuple[float, float] = (0.6, 0.9)
    """Range of camera distances to the look-at point, metres."""
    elevation_deg: tuple[float, float] = (45.0, 70.0)
    """Range of elevation above the table plane, degrees."""
    azimuth_jitter_deg: float = 10.0
    """Uniform jitter of each view's azimuth, +- degrees."""
    target_jitter_m: float = 0.03
    """Uniform jitter of the look-at point on the table, +- metres."""
    width: int = 320
    """Image width, pixels (the D415's 1280x720 colour camera, downscaled)."""
    height: int = 180
    """Image height, pixels."""


@dataclass(frozen=True)
class LightingConfig:
    """Area lights above the table and a uniform ambient term."""

    count: tuple[int, int] = (1, 2)
    """Inclusive range of the number of area lights."""
    power_w: tuple[float, float] = (3.0, 20.0)
    """Range of each light's power, watts."""
    height_m: tuple[float, float] = (0.9, 1.6)
    """Range of light heights above the table, metres."""
    size_m: tuple[float, float] = (0.2, 0.6)
    """Range of light edge lengths, metres."""
    ambient: tuple[float, float] = (0.05, 0.4)
    """Range of the world light's strength (0 = dark room)."""


@dataclass(frozen=True)
class SceneConfig:
    """Everything the sampler draws a scene from."""

    parts: PartsConfig = field(default_factory=PartsConfig)
    rig: RigConfig = field(default_factory=RigConfig)
    lighting: LightingConfig = field(default_factory=LightingConfig)
    tables: tuple[str, ...] = ("white", "blue", "metal")
    """Table presets to draw from, uniformly (see ``TABLE_PRESETS``)."""
    table_size_m: tuple[float, float] = (1.2, 0.8)
    """Table top extent (x, y), metres."""

    def __post_init__(self) -> None:
        for name in self.parts.families:
            if name not in PART_FAMILIES:
                raise ValueError(f"unknown part family {name!r} (known: {sorted(PART_FAMILIES)})")
        for name in self.parts.materials:
            if name not in MATERIAL_PRESETS:
                raise ValueError(f"unknown material {name!r} (known: {sorted(MATERIAL_PRESETS)})")
        for name in self.tables:
            if name not in TABLE_PRESETS:
                raise ValueError(f"unknown table {name!r} (known: {sorted(TABLE_PRESETS)})")
        lo, hi = self.parts.count
        if not 1 <= lo <= hi:
            raise ValueError(f"parts.count must be 1 <= min <= max, got {self.parts.count}")


def scene_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of scene ``index`` in a batch with ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def _material(name: str, preset: tuple, rng: np.random.Generator) -> MaterialSpec:
    mid, lo, hi, metallic, (rlo, rhi) = preset
    color = tuple(float(c) for c in rng.uniform(lo, hi))
    return MaterialSpec(name, mid, color, float(metallic), float(rng.uniform(rlo, rhi)))


def _resting_pose(mesh: trimesh.Trimesh, rng: np.random.Generator) -> np.ndarray:
    """A stable resting pose on z = 0, drawn by its probability, with a random yaw."""
    transforms, probs = trimesh.poses.compute_stable_poses(mesh, n_samples=1)
    probs = np.asarray(probs, np.float64)
    T = transforms[rng.choice(len(transforms), p=probs / probs.sum())]
    yaw = trimesh.transformations.rotation_matrix(rng.uniform(0, 2 * np.pi), (0, 0, 1))
    T = yaw @ T
    bounds = trimesh.transform_points(mesh.vertices, T)
    T[:3, 3] -= [*bounds[:, :2].mean(axis=0), bounds[:, 2].min()]
    return T


def _place_parts(cfg: SceneConfig, rng: np.random.Generator) -> tuple[ObjectSpec, ...]:
    n = int(rng.integers(cfg.parts.count[0], cfg.parts.count[1] + 1))
    placed: list[tuple[np.ndarray, float]] = []
    objects = []
    for _ in range(n):
        kind = cfg.parts.families[int(rng.integers(len(cfg.parts.families)))]
        params = sample_params(kind, rng)
        mesh = build_part(kind, params)
        T = _resting_pose(mesh, rng)
        xy_extent = trimesh.transform_points(mesh.vertices, T)[:, :2]
        radius = float(np.linalg.norm(xy_extent, axis=1).max())
        for _attempt in range(50):
            r = cfg.parts.spread_m * np.sqrt(rng.uniform())
            a = rng.uniform(0, 2 * np.pi)
            c = np.array([r * np.cos(a), r * np.sin(a)])
            if all(np.linalg.norm(c - c2) > radius + r2 + 0.005 for c2, r2 in placed):
                break
        else:
            continue  # no free spot: the scene has fewer parts, never overlapping ones
        placed.append((c, radius))
        T = T.copy()
        T[:2, 3] += c
        mat_name = cfg.parts.materials[int(rng.integers(len(cfg.parts.materials)))]
        material = _material(mat_name, MATERIAL_PRESETS[mat_name], rng)
        objects.append(ObjectSpec(len(objects) + 1, MeshSpec(kind, params), matrix4(T), material))
    return tuple(objects)


def _views(rig: RigConfig, rng: np.random.Generator) -> tuple[ViewSpec, ...]:
    intr = D415_COLOR.resized(rig.width, rig.height)
    az0 = rng.uniform(0, 2 * np.pi)
    views = []
    for i in range(rig.views):
        az = (
            az0
            + 2 * np.pi * i / rig.views
            + np.deg2rad(rng.uniform(-1, 1) * rig.azimuth_jitter_deg)
        )
        el = np.deg2rad(rng.uniform(*rig.elevation_deg))
        dist = rng.uniform(*rig.distance_m)
        target = np.array([*rng.uniform(-1, 1, 2) * rig.target_jitter_m, 0.0])
        eye = target + dist * np.array(
            [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)]
        )
        views.append(ViewSpec(f"view_{i:02d}", intr, matrix4(look_at(eye, target))))
    return tuple(views)


def _lights(cfg: LightingConfig, rng: np.random.Generator) -> tuple[LightSpec, ...]:
    n = int(rng.integers(cfg.count[0], cfg.count[1] + 1))
    lights = []
    for _ in range(n):
        xy = rng.uniform(-0.6, 0.6, 2)
        pos = (float(xy[0]), float(xy[1]), float(rng.uniform(*cfg.height_m)))
        lights.append(
            LightSpec(
                pos,
                (0.0, 0.0, 0.0),
                float(rng.uniform(*cfg.power_w)),
                float(rng.uniform(*cfg.size_m)),
            )
        )
    return tuple(lights)


def sample_scene(cfg: SceneConfig, seed: int, index: int) -> SceneSpec:
    """Draw scene ``index`` of the batch with ``seed``; a pure function of its arguments."""
    rng = scene_rng(seed, index)
    table_name = cfg.tables[int(rng.integers(len(cfg.tables)))]
    table = TableSpec(
        size=cfg.table_size_m,
        thickness=0.03,
        material=_material(table_name, TABLE_PRESETS[table_name], rng),
    )
    objects = _place_parts(cfg, rng)
    lights = _lights(cfg.lighting, rng)
    ambient = float(rng.uniform(*cfg.lighting.ambient))
    views = _views(cfg.rig, rng)
    return SceneSpec(
        scene_id=f"scene_{index:06d}",
        seed=int(seed),
        index=int(index),
        objects=objects,
        table=table,
        lights=lights,
        ambient=ambient,
        views=views,
        sensor=SensorSpec(),
    )
