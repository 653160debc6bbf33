"""Fixtures of the synth tests: small scenes with geometry passes by ray casting (no Blender)."""

from __future__ import annotations

import types

import numpy as np
import pytest

from realdata.camera import Intrinsics, look_at
from synth.artifacts import GeometryPasses, SensorView
from synth.artifacts.models import sensor_view
from synth.ir_render import raycast_passes
from synth.render import surface_maps
from synth.scenes import (
    LightSpec,
    MaterialSpec,
    MeshSpec,
    ObjectSpec,
    SceneSpec,
    TableSpec,
    ViewSpec,
    matrix4,
)

INTR = Intrinsics(fx=115.0, fy=115.0, cx=79.5, cy=44.5, width=160, height=90)
METAL_TABLE = MaterialSpec("metal", 12, (0.6, 0.6, 0.6), 1.0, 0.1)
CHROME = MaterialSpec("chrome", 3, (0.6, 0.6, 0.6), 1.0, 0.05)
PAINT = MaterialSpec("painted", 6, (0.5, 0.5, 0.5), 0.0, 0.6)


def box(instance_id: int, xy: tuple[float, float], size: float, material: MaterialSpec):
    T = np.eye(4)
    T[:3, 3] = (xy[0], xy[1], size / 2)
    mesh = MeshSpec("box", {"size_x": size, "size_y": size, "size_z": size})
    return ObjectSpec(instance_id, mesh, matrix4(T), material)


def scene(index: int = 0, views: int = 1, table: MaterialSpec = METAL_TABLE) -> SceneSpec:
    """A metal table with a chrome and a painted box, seen obliquely from about 0.8 m, and a
    light where the table mirrors the centre of the first view."""
    rng = np.random.default_rng(index)
    objects = (
        box(1, tuple(rng.uniform(-0.08, 0.0, 2)), 0.08, CHROME),
        box(2, tuple(rng.uniform(0.02, 0.1, 2)), 0.06, PAINT),
    )
    vs = []
    for k in range(views):
        az = np.deg2rad(-90 + 25 * k + 10 * index)
        eye = np.array([0.6 * np.cos(az), 0.6 * np.sin(az), 0.55])
        vs.append(ViewSpec(f"view_{k:02d}", INTR, matrix4(look_at(eye, np.zeros(3)))))
    # The mirror image of the first camera in the table plane, seen from the table centre.
    eye0 = np.asarray(vs[0].T_world_cam)[:3, 3]
    light = LightSpec((-eye0[0], -eye0[1], eye0[2]), (0.0, 0.0, 0.0), 10.0, 0.1)
    return SceneSpec(
        f"scene_{index:06d}",
        0,
        index,
        objects,
        TableSpec((1.2, 0.8), 0.05, table),
        (light,),
        0.3,
        tuple(vs),
    )


def passes(spec: SceneSpec, view: int = 0) -> tuple[GeometryPasses, SensorView]:
    v = spec.views[view]
    depth, normals, instance = raycast_passes(spec, np.asarray(v.T_world_cam), v.intrinsics)
    _, metallic, rough = surface_maps(spec, instance, depth)
    return GeometryPasses(depth, normals, instance, metallic, rough), sensor_view(spec, view)


@pytest.fixture
def artifact_scenes():
    """``scene(index, views, table)`` and ``passes(spec, view)`` (see their docstrings)."""
    return types.SimpleNamespace(
        scene=scene, passes=passes, intr=INTR, chrome=CHROME, paint=PAINT, metal_table=METAL_TABLE
    )
