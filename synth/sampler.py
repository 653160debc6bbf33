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
(two or more levels possible), the HDRI (``lighting.hdri_probability > 0``), the room
(``room.probability > 0``: floor and walls around the table, then its furniture if
``room.furniture`` asks for any, :func:`sample_room`). A config that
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
from synth.scenes import BoxSpec, MaterialSpec, MeshSpec, ObjectSpec, SceneSpec, TableSpec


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
class RoomConfig:
    """A floor and four walls around the table, as in a robot cell (``SceneSpec.backdrop``):
    depth edges from the table to what lies behind it, and surfaces metres away.

    The floor and walls take the table's surface. Each wall stands a drawn gap beyond its
    table edge, and further if needed: every camera and light stays inside, 0.3 m from it."""

    probability: float = 0.0
    """Probability that a scene has the room (0: none, and nothing is drawn for it)."""
    floor_drop_m: tuple[float, float] = (0.7, 0.9)
    """Range of the table top's height above the floor, metres."""
    wall_gap_m: tuple[float, float] = (0.2, 1.5)
    """Range of each wall's distance from its table edge, metres, drawn per wall."""
    height_m: float = 2.0
    """Wall height above the table top, metres."""
    furniture: tuple[int, int] = (0, 0)
    """Range of the number of boxes (cabinets, shelves, crates) standing on the floor against
    the walls, drawn per room after the walls; (0, 0) draws nothing for them."""
    furniture_size_m: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (0.3, 1.2),
        (0.3, 0.6),
        (0.3, 1.8),
    )
    """Ranges of a box's width along its wall, depth out from it and height above the floor,
    metres. A box never reaches within 5 cm of the table or 0.3 m of a camera or light: its
    depth is cut to fit, and a box left less than half the least depth is not placed."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(f"room.probability must be in [0, 1], got {self.probability}")
        for name in ("floor_drop_m", "wall_gap_m"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"room.{name} must be 0 <= min <= max, got {lo, hi}")
        if self.height_m <= 0:
            raise ValueError(f"room.height_m must be > 0, got {self.height_m}")
        lo, hi = self.furniture
        if not 0 <= lo <= hi:
            raise ValueError(f"room.furniture must be 0 <= min <= max, got {lo, hi}")
        for name, (lo, hi) in zip(("width", "depth", "height"), self.furniture_size_m, strict=True):
            if not 0 < lo <= hi:
                raise ValueError(
                    f"room.furniture_size_m {name} must be 0 < min <= max, got {lo, hi}"
                )


_WALL_M = 0.02  # wall and floor thickness
_INSIDE_M = 0.3  # least distance from a camera or light to a wall


def sample_room(
    cfg: RoomConfig,
    table_size: tuple[float, float],
    inside: np.ndarray,
    rng: np.random.Generator,
) -> tuple[BoxSpec, ...]:
    """The floor and four walls (:class:`RoomConfig`), or () by its probability; draws
    nothing when the probability is 0. ``inside``: (N, 3) points (cameras, lights), metres,
    that the walls must enclose with 0.3 m to spare."""
    if cfg.probability <= 0 or rng.uniform() >= cfg.probability:
        return ()
    drop = float(rng.uniform(*cfg.floor_drop_m))
    gaps = rng.uniform(*cfg.wall_gap_m, size=4)
    half = np.array(table_size, np.float64) / 2
    # the walls' inner faces and top, pushed out to enclose every point of ``inside``
    pts = np.asarray(inside, np.float64).reshape(-1, 3)
    x0, y0 = np.minimum(-half - gaps[:2], pts[:, :2].min(axis=0, initial=np.inf) - _INSIDE_M)
    x1, y1 = np.maximum(half + gaps[2:], pts[:, :2].max(axis=0, initial=-np.inf) + _INSIDE_M)
    top = max(cfg.height_m, float(pts[:, 2].max(initial=-np.inf)) + _INSIDE_M)
    zc, zh = (top - drop) / 2, top + drop
    t = _WALL_M
    w, d = x1 - x0 + 2 * t, y1 - y0 + 2 * t
    xc, yc = (x0 + x1) / 2, (y0 + y1) / 2
    boxes = [
        ((w, d, t), (xc, yc, -drop - t / 2)),  # floor
        ((t, d, zh), (x0 - t / 2, yc, zc)),
        ((t, d, zh), (x1 + t / 2, yc, zc)),
        ((w, t, zh), (xc, y0 - t / 2, zc)),
        ((w, t, zh), (xc, y1 + t / 2, zc)),
    ]
    if cfg.furniture[1] > 0:
        inner = np.array([[x0, y0], [x1, y1]])
        boxes += _furniture(cfg, inner, half, drop, pts, rng)
    return tuple(
        BoxSpec(tuple(float(v) for v in size), tuple(float(v) for v in centre))
        for size, centre in boxes
    )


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
    room: RoomConfig = field(default_factory=RoomConfig)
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


def _furniture(
    cfg: RoomConfig,
    inner: np.ndarray,
    half: np.ndarray,
    drop: float,
    pts: np.ndarray,
    rng: np.random.Generator,
) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    """(size, centre) of :attr:`RoomConfig.furniture` boxes on the floor (its top at ``-drop``),
    backs against the walls' inner faces ``inner`` ((2, 2): [[x0, y0], [x1, y1]], metres),
    each kept 5 cm clear of the table (``half``: its half extents) and 0.3 m of ``pts``."""
    out = []
    (wlo, whi), (dlo, dhi), (hlo, hhi) = cfg.furniture_size_m
    for _ in range(int(rng.integers(cfg.furniture[0], cfg.furniture[1] + 1))):
        wall = int(rng.integers(4))  # x0, x1, y0, y1
        width, depth, height = rng.uniform(wlo, whi), rng.uniform(dlo, dhi), rng.uniform(hlo, hhi)
        along = 1 - wall // 2  # the axis the wall runs along: y for the x walls
        out_axis = 1 - along
        lo, hi = inner[0, along], inner[1, along]
        width = min(width, hi - lo)
        c_along = rng.uniform(lo + width / 2, hi - width / 2)
        face = inner[wall % 2, out_axis]
        sign = 1.0 if wall % 2 == 0 else -1.0  # from the wall into the room
        span = (c_along - width / 2, c_along + width / 2)
        # room left between the wall and the table (if the box faces it) and every point near it
        room = np.inf
        if span[0] < half[along] + 0.05 and span[1] > -half[along] - 0.05:
            room = abs(face + sign * half[out_axis]) - 0.05
        for p in pts:
            if (
                span[0] - _INSIDE_M < p[along] < span[1] + _INSIDE_M
                and p[2] < -drop + height + _INSIDE_M
            ):
                room = min(room, sign * (p[out_axis] - face) - _INSIDE_M)
        depth = min(depth, room)
        if depth < dlo / 2:
            continue
        size, centre = [0.0, 0.0, height], [0.0, 0.0, -drop + height / 2]
        size[along], size[out_axis] = width, depth
        centre[along], centre[out_axis] = c_along, face + sign * depth / 2
        out.append((tuple(size), tuple(centre)))
    return out


def _room(cfg: SceneConfig, views, lights, rng: np.random.Generator) -> tuple[BoxSpec, ...]:
    inside = [np.asarray(v.T_world_cam)[:3, 3] for v in views] + [li.position for li in lights]
    return sample_room(cfg.room, cfg.table_size_m, np.array(inside, np.float64), rng)


def _assemble(
    cfg, seed, index, objects, table, lights, ambient, views, environment, level, backdrop=()
):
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
        backdrop=backdrop,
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
    backdrop = _room(cfg, views, lights, rng)
    return _assemble(
        cfg, seed, index, objects, table, lights, ambient, views, environment, level, backdrop
    )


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
    backdrop = _room(cfg, views, lights, grng)
    placed = pose_parts(cfg.parts, meshes, rng)
    level = sample_level(cfg.lighting, rng)
    objects = tuple(
        ObjectSpec(i + 1, mesh, T, mat)
        for i, ((mesh, T), mat) in enumerate(zip(placed, materials, strict=True))
    )
    return _assemble(
        cfg, seed, index, objects, table, lights, ambient, views, environment, level, backdrop
    )
