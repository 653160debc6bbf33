"""The seeded scene sampler: (SceneConfig, seed, index) -> SceneSpec.

Scene ``k`` of a batch with seed ``s`` draws from its own generator,
``np.random.default_rng(SeedSequence([s, k]))``, so a scene is the same whatever the worker
count, shard or retry. The parts of a scene are drawn by :mod:`synth.placement`, their
materials by :mod:`synth.materials`, the views by :mod:`synth.rigs` and the lights by
:mod:`synth.lighting`, all from that one generator, in that order. The views look at the table
centre, or with ``rig.target: parts`` at :func:`parts_centre` of the parts placed before them
(what is drawn is the same either way).

Quantities added later are drawn after the views, and only when the config asks for them:
the table's texture (``textured`` tables, or ``textures.probability > 0``), the lighting level
(two or more levels possible), the HDRI (``lighting.hdri_probability > 0``). A config that
asks for none of them gives the scenes it always gave, and turning them on keeps the table
preset, parts, materials, poses, views and lights of each (seed, index) (at the dark level the
same lights, dimmer).

Capture-protocol mode (``protocol.enabled``), like the paper's real captures: the same
objects photographed in ``protocol.poses`` resting poses by a static rig. Scenes come in
groups of ``poses`` consecutive indices; group ``g = index // poses`` draws the table, the
objects (families, parameters, materials), the lights, the world light and the views from
:func:`group_rng` ``(seed, g)``, and each scene draws only the poses and positions of those
objects (new stable pose, yaw, spot or pile drop; every part kept) and its lighting level from
its own :func:`scene_rng` ``(seed, index)``. The rig's ``views`` (4 or 5 in the paper) are the
fixed views of the group.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from synth.camera_models import load_camera_model
from synth.lighting import (
    LightingConfig,
    apply_level,
    sample_environment,
    sample_level,
    sample_lights,
)
from synth.materials import (
    MATERIAL_PRESETS,
    TABLE_PRESETS,
    TEXTURED_TABLES,
    check_texture_kinds,
    sample_material,
    sample_texture,
)
from synth.parts import PART_FAMILIES, build_mesh
from synth.placement import PartsConfig, draw_parts, place_parts, pose_parts
from synth.rigs import RigConfig, sample_views
from synth.scenes import MaterialSpec, MeshSpec, ObjectSpec, SceneSpec, TableSpec


@dataclass(frozen=True)
class TextureConfig:
    """Random procedural colour textures on the table top."""

    kinds: tuple[str, ...] = ("noise", "checker", "brushed", "voronoi")
    """Texture kinds to draw from, uniformly (see ``synth.scenes.TextureSpec``)."""
    scale_per_m: tuple[float, float] = (3.0, 40.0)
    """Range of the pattern frequency, features per metre (drawn log-uniformly)."""
    probability: float = 0.0
    """Probability that a plain table (``white``, ``blue``, ``metal``) gets a texture too, its
    second colour from its own preset's range; ``textured`` tables always have one."""

    def __post_init__(self) -> None:
        check_texture_kinds(self.kinds)
        lo, hi = self.scale_per_m
        if not 0 < lo <= hi:
            raise ValueError(f"textures.scale_per_m must be 0 < min <= max, got {lo, hi}")
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(f"textures.probability must be in [0, 1], got {self.probability}")


@dataclass(frozen=True)
class ProtocolConfig:
    """The capture protocol: groups of scenes of the same objects in new poses, fixed rig."""

    enabled: bool = False
    """Draw scenes in groups (see the module docstring); off: every scene its own objects."""
    poses: int = 4
    """Scenes (resting poses of the same objects) per group."""

    def __post_init__(self) -> None:
        if self.poses < 1:
            raise ValueError(f"protocol.poses must be >= 1, got {self.poses}")


@dataclass(frozen=True)
class SceneConfig:
    """Everything the sampler draws a scene from."""

    parts: PartsConfig = field(default_factory=PartsConfig)
    rig: RigConfig = field(default_factory=RigConfig)
    lighting: LightingConfig = field(default_factory=LightingConfig)
    tables: tuple[str, ...] = ("white", "blue", "metal", "textured")
    """Table presets to draw from, uniformly (see ``synth.materials.TABLE_PRESETS``; ``textured``
    is a random-texture table)."""
    table_size_m: tuple[float, float] = (1.2, 0.8)
    """Table top extent (x, y), metres."""
    textures: TextureConfig = field(default_factory=TextureConfig)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    sensor: str = "d415"
    """Depth camera: a preset of ``synth.camera_models`` (``d415``, ``d435``) or a camera model
    YAML file; its geometry (baseline, projector and colour camera positions) goes into the
    SceneSpec."""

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
        if self.rig.min_range_m > 0 and self.protocol.enabled:
            raise ValueError(
                "rig.min_range_m needs protocol.enabled false: a capture group's rig is fixed "
                "before its parts are posed"
            )
        if self.rig.target == "parts" and self.protocol.enabled:
            raise ValueError(
                "rig.target 'parts' needs protocol.enabled false: a capture group's rig is "
                "fixed before its parts are posed (use rig.target 'table')"
            )


def scene_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of scene ``index`` in a batch with ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def group_rng(seed: int, group: int) -> np.random.Generator:
    """The generator of capture-protocol group ``group`` in a batch with ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(group), 7]))


def parts_centre(objects: tuple[ObjectSpec, ...]) -> np.ndarray | None:
    """(3,) mean of the centres of the parts' mesh-frame bounding boxes in the world, metres (a
    part's mesh is centred on its bounding box: the mean of the poses' translations); None for
    no parts."""
    if not objects:
        return None
    return np.mean([np.asarray(o.T_world_obj)[:3, 3] for o in objects], axis=0)


def part_spheres(objects: tuple[ObjectSpec, ...]) -> list[tuple[np.ndarray, float]]:
    """Bounding spheres of the parts in the world: (centre (3,), radius) in metres, about the
    centre of each mesh's bounding box (its own frame's origin), radius half its diagonal."""
    out = []
    for o in objects:
        mesh = build_mesh(o.mesh)
        T = np.asarray(o.T_world_obj)
        radius = 0.5 * float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
        centre = T[:3, :3] @ mesh.bounds.mean(axis=0) + T[:3, 3]
        out.append((centre, radius))
    return out


def _maybe_textured(
    cfg: SceneConfig, table_name: str, table: TableSpec, rng: np.random.Generator
) -> TableSpec:
    """The table with a random texture if its preset is textured or the dice say so."""
    tex = cfg.textures
    if table_name in TEXTURED_TABLES or (tex.probability > 0 and rng.uniform() < tex.probability):
        texture = sample_texture(tex.kinds, tex.scale_per_m, TABLE_PRESETS[table_name], rng)
        table = dataclasses.replace(table, texture=texture)
    return table


def _world(cfg: SceneConfig, ambient: float, rng: np.random.Generator):
    """(environment, ambient): an HDRI world, when drawn, replaces the uniform ambient."""
    environment = sample_environment(cfg.lighting, rng)
    return environment, (0.0 if environment.hdri else ambient)


def _assemble(cfg, seed, index, objects, table, lights, ambient, views, environment, level):
    """The SceneSpec of drawn parts, with the lighting level applied; draws nothing."""
    lights, ambient, environment = apply_level(cfg.lighting, level, lights, ambient, environment)
    return SceneSpec(
        scene_id=f"scene_{index:06d}",
        seed=int(seed),
        index=int(index),
        objects=objects,
        table=table,
        lights=lights,
        ambient=ambient,
        views=views,
        sensor=load_camera_model(cfg.sensor).sensor_spec(),
        environment=environment,
        lighting_level=level,
    )


def sample_scene(cfg: SceneConfig, seed: int, index: int) -> SceneSpec:
    """Draw scene ``index`` of the batch with ``seed``; a pure function of its arguments."""
    if cfg.protocol.enabled:
        return sample_protocol_scene(cfg, seed, index)
    rng = scene_rng(seed, index)
    table_name = cfg.tables[int(rng.integers(len(cfg.tables)))]
    table_material = sample_material(table_name, TABLE_PRESETS[table_name], rng)
    table = TableSpec(size=cfg.table_size_m, thickness=0.03, material=table_material)

    materials: list[MaterialSpec] = []

    def draw_material(_mesh: MeshSpec) -> None:
        name = cfg.parts.materials[int(rng.integers(len(cfg.parts.materials)))]
        materials.append(sample_material(name, MATERIAL_PRESETS[name], rng))

    placed = place_parts(cfg.parts, rng, on_placed=draw_material)
    objects = tuple(
        ObjectSpec(i + 1, mesh, T, mat)
        for i, ((mesh, T), mat) in enumerate(zip(placed, materials, strict=True))
    )
    lights = sample_lights(cfg.lighting, rng)
    ambient = float(rng.uniform(*cfg.lighting.ambient))
    centre = parts_centre(objects) if cfg.rig.target == "parts" else None
    spheres = part_spheres(objects) if cfg.rig.min_range_m > 0 else None
    views = sample_views(cfg.rig, rng, centre, spheres)
    # Later additions, drawn only when asked for (see the module docstring).
    table = _maybe_textured(cfg, table_name, table, rng)
    level = sample_level(cfg.lighting, rng)
    environment, ambient = _world(cfg, ambient, rng)
    return _assemble(cfg, seed, index, objects, table, lights, ambient, views, environment, level)


def sample_protocol_scene(cfg: SceneConfig, seed: int, index: int) -> SceneSpec:
    """Scene ``index`` in capture-protocol mode: the objects, table, lights and views of its
    group, the poses and lighting level of its own (see the module docstring)."""
    grng, rng = group_rng(seed, index // cfg.protocol.poses), scene_rng(seed, index)
    table_name = cfg.tables[int(grng.integers(len(cfg.tables)))]
    table_material = sample_material(table_name, TABLE_PRESETS[table_name], grng)
    table = TableSpec(size=cfg.table_size_m, thickness=0.03, material=table_material)
    meshes = draw_parts(cfg.parts, grng)
    materials = []
    for _mesh in meshes:
        name = cfg.parts.materials[int(grng.integers(len(cfg.parts.materials)))]
        materials.append(sample_material(name, MATERIAL_PRESETS[name], grng))
    lights = sample_lights(cfg.lighting, grng)
    ambient = float(grng.uniform(*cfg.lighting.ambient))
    views = sample_views(cfg.rig, grng)
    table = _maybe_textured(cfg, table_name, table, grng)
    environment, ambient = _world(cfg, ambient, grng)
    placed = pose_parts(cfg.parts, meshes, rng)
    level = sample_level(cfg.lighting, rng)
    objects = tuple(
        ObjectSpec(i + 1, mesh, T, mat)
        for i, ((mesh, T), mat) in enumerate(zip(placed, materials, strict=True))
    )
    return _assemble(cfg, seed, index, objects, table, lights, ambient, views, environment, level)
