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
    """

    name: str
    material_id: int
    base_color: tuple[float, float, float]
    metallic: float
    roughness: float


@dataclass(frozen=True)
class MeshSpec:
    """A mesh by reference: a procedural part family of :mod:`synth.parts` and its parameters.

    Attributes:
        kind: part family name, a key of ``synth.parts.PART_FAMILIES``.
        params: the family's parameters, metres (angles in degrees, counts as floats).
    """

    kind: str
    params: dict[str, float]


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


@dataclass(frozen=True)
class TableSpec:
    """The table: a box whose top face is the plane z = 0, centred on the world origin.

    Attributes:
        size: (x, y) extent of the top, metres.
        thickness: metres, below z = 0.
        material: its surface (the paper's white, blue or metal-sheet tables).
    """

    size: tuple[float, float]
    thickness: float
    material: MaterialSpec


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
    """

    model: str = "d415"
    baseline_m: float = 0.055
    projector_offset_m: tuple[float, float, float] = (0.03, 0.0, 0.0)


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
        ambient: strength of a uniform grey world light (0 = dark room).
        views: the camera views.
        sensor: the depth sensor's geometry.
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

    def to_dict(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict, source: str = "<scene>") -> SceneSpec:
        return from_dict(cls, d, source)

    @classmethod
    def from_json(cls, text: str, source: str = "<scene>") -> SceneSpec:
        return cls.from_dict(json.loads(text), source)

    def view(self, name: str) -> ViewSpec:
        for v in self.views:
            if v.name == name:
                return v
        raise KeyError(f"{self.scene_id}: no view {name!r}")
