"""SceneSpec: a plain, renderer-neutral description of one synthetic scene.

A SceneSpec holds everything a renderer or an artifact model needs and nothing random: the
sampler (:mod:`synth.sampler`) draws it from (config, seed, scene index), renderers only read
it. It round-trips through JSON exactly (``SceneSpec.from_json(spec.to_json()) == spec``).

World frame: metres, z up, the table top is the plane z = 0. Poses are 4x4 row-major
``T_world_obj`` / ``T_world_cam`` (camera-to-world, OpenCV camera axes).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

import numpy as np

from realdata.camera import Intrinsics
from realdata.config import from_dict
from synth import d415

Matrix4 = tuple[tuple[float, ...], ...]


def matrix4(T: np.ndarray) -> Matrix4:
    """(4, 4) array -> nested tuple for a spec field."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"expected a 4x4 matrix, got {T.shape}")
    return tuple(tuple(float(x) for x in row) for row in T)


@dataclass(frozen=True)
class MaterialSpec:
    """A principled-BSDF material.

    Attributes:
        name: preset name (e.g. ``steel``, ``aluminium``, ``painted``).
        material_id: > 0, written to the material id pass; 0 is reserved for "none".
        base_color: linear RGB in [0, 1].
        metallic: 0 (dielectric) to 1 (metal).
        roughness: 0 (mirror) to 1 (matte), principled-BSDF convention.
        anisotropy: 0 (isotropic) to 1, principled-BSDF ``Anisotropic``: highlights stretched
            along the surface tangent, as on brushed or turned metal (grooves run across the
            stretch). The tangent is Blender's default one, along circles about the mesh's own
            z axis (the turning axis of the round part families).
        anisotropic_rotation: 0 to 1, a turn of the tangent about the normal in fractions of
            360 degrees: 0 stretches highlights along those circles (radial grooves), 0.25
            radially (circular grooves: the look of turned or spun metal).
        coat: 0 to 1, weight of a clear dielectric coat (IOR 1.5) over the base layer, as a
            clear coat over paint or an oil film; 0 = no coat.
        coat_roughness: roughness of that coat (unused when ``coat`` is 0).
    """

    name: str
    material_id: int
    base_color: tuple[float, float, float]
    metallic: float
    roughness: float
    anisotropy: float = 0.0
    anisotropic_rotation: float = 0.0
    coat: float = 0.0
    coat_roughness: float = 0.03


@dataclass(frozen=True)
class MeshSpec:
    """A mesh by reference: a procedural part family of :mod:`synth.parts` and its parameters,
    or a user CAD file (``kind="cad"``); ``synth.parts.build_mesh`` builds either.

    Attributes:
        kind: part family name, a key of ``synth.parts.PART_FAMILIES``, or ``"cad"``.
        params: the family's parameters, metres (angles in degrees, counts as floats); for
            ``"cad"``, ``{"units_m": metres per file unit}`` (0.001 for a file in mm).
        path: the CAD file (STL, OBJ, PLY or GLB) for ``"cad"``, relative to a CAD root (the
            config's ``scene.parts.cad_folder``, or ``$METALDEPTH_CAD_ROOT`` on another
            machine), never absolute; empty for a family.
        sha256: the CAD file's SHA-256 (hex), checked when it is loaded; empty for a family
            (and then left out of the JSON).
    """

    kind: str
    params: dict[str, float]
    path: str = ""
    sha256: str = ""


@dataclass(frozen=True)
class ObjectSpec:
    """One part on the table.

    Attributes:
        instance_id: >= 1, written to the instance id pass (0 = table and background).
        mesh: what to build.
        T_world_obj: (4, 4) pose of the mesh's own frame in the world, metres.
        material: its surface.
    """

    instance_id: int
    mesh: MeshSpec
    T_world_obj: Matrix4
    material: MaterialSpec


TEXTURE_KINDS = ("none", "noise", "checker", "brushed", "voronoi")
"""Procedural colour textures of :class:`TextureSpec`."""


@dataclass(frozen=True)
class TextureSpec:
    """A procedural colour texture over a surface, renderer-neutral and fully determined.

    The texture mixes the material's ``base_color`` (weight 0) with ``color2`` (weight 1) by a
    pattern over the object's own coordinates in metres; metallic and roughness stay those of
    the material, so per-object material maps remain exact.

    Attributes:
        kind: ``none`` (plain base colour), ``noise`` (fractal noise blotches), ``checker``
            (squares of edge ``1 / scale``), ``brushed`` (fine streaks along x, as on a brushed
            or rolled metal sheet), ``voronoi`` (cells, like terrazzo or a speckled coating).
        scale: pattern frequency, features per metre (across the streaks for ``brushed``).
        color2: the second colour, linear RGB in [0, 1].
        seed: picks one pattern of the kind: a float, so that any renderer can use it as a
            noise coordinate or offset.
        rotation_deg: turn of the pattern about the object's z axis, degrees (for ``brushed``
            the streaks run along the object's x turned by this angle).
    """

    kind: str = "none"
    scale: float = 1.0
    color2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: float = 0.0
    rotation_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in TEXTURE_KINDS:
            raise ValueError(f"unknown texture kind {self.kind!r} (known: {TEXTURE_KINDS})")


@dataclass(frozen=True)
class TableSpec:
    """The table: a box whose top face is the plane z = 0, centred on the world origin.

    Attributes:
        size: (x, y) extent of the top, metres.
        thickness: metres, below z = 0.
        material: its surface (the paper's white, blue or metal-sheet tables).
        texture: a colour pattern over the material (kind ``none``: plain).
    """

    size: tuple[float, float]
    thickness: float
    material: MaterialSpec
    texture: TextureSpec = field(default_factory=TextureSpec)


@dataclass(frozen=True)
class LightSpec:
    """A square area light at ``position`` facing ``target``.

    Attributes:
        position: world position, metres.
        target: the point it faces, metres.
        power: radiant power, watts (Blender's light power).
        size: edge length, metres.
    """

    position: tuple[float, float, float]
    target: tuple[float, float, float]
    power: float
    size: float


@dataclass(frozen=True)
class EnvironmentSpec:
    """Image-based world light: an equirectangular HDRI around the scene.

    Attributes:
        hdri: file name of one of the CC0 studio HDRIs that ship with Blender (e.g.
            ``studio.exr``, found in bpy's ``datafiles/studiolights/world``) or a path to an
            equirectangular image; ``""`` = no HDRI.
        strength: multiplier of the HDRI's radiance.
        rotation_deg: turn of the HDRI about the world z axis, degrees, counter-clockwise seen
            from above (at +90, what was seen towards +x is seen towards +y).
    """

    hdri: str = ""
    strength: float = 0.0
    rotation_deg: float = 0.0


@dataclass(frozen=True)
class ViewSpec:
    """One camera view: RGB intrinsics and pose (depth is registered to this camera).

    Attributes:
        name: view folder name, e.g. ``view_00``.
        intrinsics: pinhole, pixels.
        T_world_cam: (4, 4) camera-to-world, OpenCV axes.
    """

    name: str
    intrinsics: Intrinsics
    T_world_cam: Matrix4


@dataclass(frozen=True)
class SensorSpec:
    """Geometry of the active-IR stereo depth sensor, in each view's camera frame.

    Attributes:
        model: sensor preset name, e.g. ``d415``.
        baseline_m: distance between the two IR imagers, metres (the right one at +x).
        projector_offset_m: dot projector position in the camera frame, metres.
        ir_left_offset_m: the left (reference) IR imager's position in the RGB camera frame,
            metres; both IR imagers share the RGB camera's orientation (D415: the colour
            camera sits 15 mm to the left of the left imager, so the imager is at +15 mm).

    The defaults are the D415 preset's (``synth.camera_models.D415.sensor_spec()``).
    """

    model: str = "d415"
    baseline_m: float = d415.BASELINE_M
    projector_offset_m: tuple[float, float, float] = d415.PROJECTOR_IN_RGB_M
    ir_left_offset_m: tuple[float, float, float] = d415.IR_LEFT_IN_RGB_M

    def T_cam_ir(self, side: str) -> np.ndarray:
        """(4, 4) pose of the ``left`` or ``right`` IR imager in the RGB camera frame."""
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        T = np.eye(4)
        T[:3, 3] = self.ir_left_offset_m
        if side == "right":
            T[0, 3] += self.baseline_m
        return T


@dataclass(frozen=True)
class BoxSpec:
    """An axis-aligned box of the scene's backdrop (a floor, a wall, furniture), world frame.

    Attributes:
        size: (x, y, z) extent, metres.
        centre: (x, y, z) of its centre, metres.
    """

    size: tuple[float, float, float]
    centre: tuple[float, float, float]


@dataclass(frozen=True)
class SceneSpec:
    """Everything to render and degrade one scene.

    Attributes:
        scene_id: folder name of the scene, e.g. ``scene_000012``.
        seed: the batch seed the scene was drawn with.
        index: the scene's index in its batch (with ``seed``, it determines the scene).
        objects: the parts.
        table: the table under them.
        lights: area lights.
        ambient: strength of a uniform white world light (0 = dark room); it adds to the
            HDRI of ``environment`` when there is one.
        views: the camera views.
        sensor: the depth sensor's geometry.
        environment: an HDRI world light (``hdri == ""``: none).
        lighting_level: the lighting level the scene was drawn at (``bright`` or ``dark``, see
            :mod:`synth.lighting`); a label: ``lights``, ``ambient`` and ``environment``
            already hold the level's powers.
        backdrop: a floor and walls around the table (a robot cell), then any furniture
            boxes standing on that floor, all surfaced like the table
            (its material and texture) and labelled as it is (instance 0, not a part); empty:
            the table alone, nothing behind it.
    """

    scene_id: str
    seed: int
    index: int
    objects: tuple[ObjectSpec, ...]
    table: TableSpec
    lights: tuple[LightSpec, ...]
    ambient: float
    views: tuple[ViewSpec, ...]
    sensor: SensorSpec = field(default_factory=SensorSpec)
    environment: EnvironmentSpec = field(default_factory=EnvironmentSpec)
    lighting_level: str = "bright"
    backdrop: tuple[BoxSpec, ...] = ()

    def to_dict(self) -> dict:
        d = json.loads(json.dumps(dataclasses.asdict(self)))
        for obj in d["objects"]:  # a family's mesh has no file: its JSON is as it always was
            if not obj["mesh"]["sha256"]:
                del obj["mesh"]["sha256"]
        if not d["backdrop"]:  # nor has a scene without a backdrop
            del d["backdrop"]
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict, source: str = "<scene>") -> SceneSpec:
        return from_dict(cls, d, source)

    @classmethod
    def from_json(cls, text: str, source: str = "<scene>") -> SceneSpec:
        return cls.from_dict(json.loads(text), source)

    def static_boxes(self) -> list[tuple[str, tuple[float, float, float], tuple[float, ...]]]:
        """(name, size, centre) in metres of the table and each backdrop box, world frame:
        what the renderers build with the table's surface and instance 0."""
        t = self.table
        boxes = [("table", (t.size[0], t.size[1], t.thickness), (0.0, 0.0, -t.thickness / 2))]
        boxes += [(f"backdrop_{k:02d}", b.size, b.centre) for k, b in enumerate(self.backdrop)]
        return boxes

    def view(self, name: str) -> ViewSpec:
        for v in self.views:
            if v.name == name:
                return v
        raise KeyError(f"{self.scene_id}: no view {name!r}")
