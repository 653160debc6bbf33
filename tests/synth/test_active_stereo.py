"""The active-stereo simulator with real Mitsuba renders and real SGBM, at small sizes."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from realdata.camera import Intrinsics, look_at
from realdata.config import load_config
from realdata.frames import iter_frames
from synth.artifacts.active_stereo import ActiveStereoConfig, ActiveStereoSimulator
from synth.camera_models import D415
from synth.ir_render import raycast_depth
from synth.render import SynthConfig, render_batch
from synth.scenes import (
    MaterialSpec,
    MeshSpec,
    ObjectSpec,
    SceneSpec,
    SensorSpec,
    TableSpec,
    ViewSpec,
    matrix4,
)

pytestmark = pytest.mark.mitsuba
WHITE = MaterialSpec("white", 10, (0.8, 0.8, 0.8), 0.0, 1.0)
RGB = Intrinsics(fx=230.0, fy=230.0, cx=159.5, cy=89.5, width=320, height=180)
CFG = ActiveStereoConfig(ir_width=640, spp=16)


def _scene(objects=(), eye=(0.0, 0.0, 1.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)):
    T = look_at(np.array(eye), np.array(target), up=np.array(up))
    view = ViewSpec("view_00", RGB, matrix4(T))
    table = TableSpec((8.0, 8.0), 0.05, WHITE)
    return SceneSpec(
        "scene_test", 0, 0, tuple(objects), table, (), 0.0, (view,), sensor=D415.sensor_spec()
    )


@pytest.mark.parametrize("z", [0.5, 1.0, 2.0])
def test_flat_diffuse_wall_fill_and_rms_match_intels_formula(z):
    with ActiveStereoSimulator(_scene(eye=(0.0, 0.0, z)), CFG) as sim:
        out = sim.degrade(0, np.random.default_rng(0))
    h, w = out.depth_ir.shape
    roi = out.depth_ir[h // 10 : h - h // 10, w // 10 : w - w // 10]  # Intel's central 80%
    valid = roi > 0
    assert valid.mean() >= 0.99
    rms = float(np.sqrt(np.mean((roi[valid] - z) ** 2)))
    intel = z * z * 0.08 / (out.ir_intrinsics.fx * D415.baseline_m)
    assert 0.5 <= rms / intel <= 2.0, (rms, intel)
    # Registered into the colour camera, the wall is still there and at the right depth.
    rgb = out.depth_raw[18:-18, 32:-32]
    assert (rgb > 0).mean() > 0.97
    assert np.median(np.abs(rgb[rgb > 0] - z)) < 3 * intel + 0.001


def _shaft_scene(material: MaterialSpec) -> SceneSpec:
    T_obj = np.eye(4)
    T_obj[:3, 3] = (0.0, 0.0, 0.04)
    mesh = MeshSpec("shaft", {"length": 0.16, "diameter": 0.05, "collar_d": 0.06, "collar_l": 0.02})
    return _scene(
        [ObjectSpec(1, mesh, matrix4(T_obj), material)],
        eye=(0.05, -0.35, 0.55),
        target=(0.0, 0.0, 0.03),
        up=(0.0, 0.0, 1.0),
    )


def _part_figures(spec: SceneSpec) -> tuple[float, float]:
    """(good, bad) fractions of the part's IR pixels: within 5 mm of the truth; hole or off."""
    with ActiveStereoSimulator(spec, CFG) as sim:
        out = sim.degrade(0, np.random.default_rng(0))
    T_left = np.asarray(spec.views[0].T_world_cam) @ spec.sensor.T_cam_ir("left")
    truth = raycast_depth(spec, T_left, out.ir_intrinsics)
    table = raycast_depth(dataclasses.replace(spec, objects=()), T_left, out.ir_intrinsics)
    part = (truth > 0) & (truth < table - 0.005)
    assert part.sum() > 1000
    good = (out.depth_ir > 0) & (np.abs(out.depth_ir - truth) < 0.005)
    return float(good[part].mean()), float(1 - good[part].mean())


def test_mirror_finish_part_loses_depth_where_its_diffuse_twin_does_not():
    diffuse = MaterialSpec("painted", 6, (0.6, 0.6, 0.6), 0.0, 1.0)
    mirror = MaterialSpec("chrome", 3, (0.6, 0.6, 0.6), 1.0, 0.0)
    good_diffuse, _ = _part_figures(_shaft_scene(diffuse))
    good_mirror, bad_mirror = _part_figures(_shaft_scene(mirror))
    assert good_diffuse > 0.7
    assert good_mirror < 0.3 and bad_mirror > 0.7


def test_same_generator_same_measurement_and_geometry_mismatch_is_refused():
    """Bitwise with one render thread; with more, Dr.Jit's threads splat the reconstruction
    filter in varying order (radiance differs by ~1e-7, bench/mitsuba_determinism.py), which
    can flip an IR grey level under load: the depth then agrees almost everywhere."""
    spec = _scene(eye=(0.0, 0.0, 0.8))
    cfg = dataclasses.replace(CFG, ir_width=320, spp=4, threads=1)
    with ActiveStereoSimulator(spec, cfg) as sim:
        a = sim.degrade(0, np.random.default_rng(3))
        b = sim.degrade(0, np.random.default_rng(3))
    assert np.array_equal(a.ir_left, b.ir_left) and np.array_equal(a.depth_raw, b.depth_raw)
    with ActiveStereoSimulator(spec, dataclasses.replace(cfg, threads=2)) as sim:
        c = sim.degrade(0, np.random.default_rng(3))
    assert np.mean(c.depth_raw == a.depth_raw) > 0.99
    other = dataclasses.replace(spec, sensor=SensorSpec(baseline_m=0.08))
    with pytest.raises(ValueError, match="sensor geometry"):
        ActiveStereoSimulator(other, cfg)


@pytest.mark.blender
def test_synth_render_with_active_stereo_writes_the_ir_pair(tmp_path):
    cfg = load_config(
        SynthConfig,
        "configs/synth/tiny.yaml",
        [
            "artifacts.model=active_stereo",
            "artifacts.active_stereo.ir_width=320",
            "artifacts.active_stereo.spp=4",
        ],
    )
    summary = render_batch(cfg, tmp_path, scenes=1, seed=2, workers=0)
    assert summary["rendered"] == 1 and not summary["failed"]
    frames = list(iter_frames(tmp_path, extras=("ir_left", "ir_right")))
    assert len(frames) == 4
    for f in frames:
        assert f.extras["ir_left"].shape == (180, 320) and f.extras["ir_left"].dtype == np.uint8
        assert f.extras["ir_left"].std() > 1  # the dots are there
        assert f.camera.sensor["artifacts"] == "active_stereo"
        both = (f.depth_raw > 0) & (f.depth_gt > 0)
        assert both.mean() > 0.3
        assert np.median(np.abs(f.depth_raw[both] - f.depth_gt[both])) < 0.02
    cam = json.loads(next(tmp_path.glob("scenes/*/view_00/camera.json")).read_text())
    assert cam["sensor"]["ir_intrinsics"]["width"] == 320
