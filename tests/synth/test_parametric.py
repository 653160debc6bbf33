"""The parametric artifact model: holes at depth edges, z^2 noise, dropout on metal."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from realdata.camera import D415_COLOR, Intrinsics
from synth.artifacts import GeometryPasses, SensorView
from synth.artifacts.parametric import ParametricConfig, degrade

W, H = 160, 90
INTR = D415_COLOR.resized(W, H)


def _passes(depth, normals=None, metallic=0.0, roughness=0.5):
    h, w = depth.shape
    if normals is None:
        normals = np.zeros((h, w, 3), np.float32)
        normals[..., 2] = -1.0
    return GeometryPasses(
        depth=depth.astype(np.float32),
        normals=normals.astype(np.float32),
        instance=np.zeros((h, w), np.uint16),
        metallic=np.full((h, w), metallic, np.float32),
        roughness=np.full((h, w), roughness, np.float32),
    )


def _sensor(intr: Intrinsics = INTR, lights=()):
    return SensorView(intr, 0.055, (0.03, 0.0, 0.0), tuple(lights))


def test_noise_on_a_flat_wall_grows_as_z_squared_per_formula():
    cfg = ParametricConfig(edge_band_px=0.0)
    big = D415_COLOR.resized(320, 180)
    f_ir = big.fx * cfg.ir_width_px / big.width
    for z in (0.5, 1.0, 2.0, 4.0):
        depth = np.full((180, 320), z)
        out = degrade(_passes(depth), _sensor(big), cfg, np.random.default_rng(0))
        valid = out > 0
        assert valid.mean() > 0.99
        expected = z**2 * cfg.disparity_noise_px / (f_ir * 0.055)
        measured = float(out[valid].std())
        assert measured == pytest.approx(expected, rel=0.2), (z, measured, expected)
        assert abs(float(out[valid].mean()) - z) < 3 * expected


def test_view_bounds_cut_a_band_at_the_left_as_wide_as_the_right_imagers_disparity():
    quiet = ParametricConfig(edge_band_px=0.0, disparity_noise_px=0.0, blob_noise_px=0.0)
    cfg = dataclasses.replace(quiet, stereo_view_bounds=True)
    big = D415_COLOR.resized(320, 180)
    sensor = _sensor(big)
    for z in (0.4, 0.8):
        wall = _passes(np.full((180, 320), z))
        assert (degrade(wall, sensor, quiet, np.random.default_rng(0)) > 0).all()
        out = degrade(wall, sensor, cfg, np.random.default_rng(0))
        # Right imager at ir_left + baseline along x: pixel u lands at u - fx * x / z.
        expected = big.fx * (sensor.ir_left_m[0] + sensor.baseline_m) / z
        width = int((out == 0).all(axis=0).sum())
        assert (out[:, :width] == 0).all() and (out[:, width:] > 0).all()
        assert abs(width - expected) <= 1.0, (z, width, expected)


def test_holes_lie_along_depth_discontinuities():
    depth = np.full((H, W), 1.0)
    depth[30:60, 50:110] = 0.9  # a 10 cm step: a part on the table
    out = degrade(_passes(depth), _sensor(), ParametricConfig(), np.random.default_rng(1))
    holes = out == 0
    step = np.zeros((H, W), bool)
    step[28:32, 48:112] = step[58:62, 48:112] = True
    step[28:62, 48:52] = step[28:62, 108:112] = True
    assert holes[step].mean() > 0.5
    far = np.ones((H, W), bool)
    far[24:66, 44:116] = False
    assert holes[far].mean() < 0.01
    assert holes[36:54, 58:102].mean() < 0.01  # inside the part's top, away from its edges


def test_metal_near_the_mirror_direction_drops_out_and_diffuse_does_not():
    depth = np.full(
        (H, W), 0.8
    )  # a wall facing the camera: mirror direction = back to the projector
    cfg = ParametricConfig(edge_band_px=0.0)
    metal = degrade(
        _passes(depth, metallic=1.0, roughness=0.05), _sensor(), cfg, np.random.default_rng(2)
    )
    diffuse = degrade(
        _passes(depth, metallic=0.0, roughness=0.05), _sensor(), cfg, np.random.default_rng(2)
    )
    from realdata.camera import pixel_rays

    rays = pixel_rays(INTR)
    off_axis = np.rad2deg(np.arccos(rays[..., 2] / np.linalg.norm(rays, axis=-1)))
    centre = off_axis < 3.0  # the mirror direction points back at the projector
    assert (metal[centre] == 0).mean() > 0.6
    assert (metal[off_axis > 20] == 0).mean() < 0.5 * (metal[centre] == 0).mean()
    assert (diffuse == 0).mean() < 0.01
    # a tilted metal wall, mirror direction away from all sources: far fewer holes
    n = np.zeros((H, W, 3))
    n[..., 0], n[..., 2] = np.sin(np.deg2rad(40)), -np.cos(np.deg2rad(40))
    tilted = degrade(
        _passes(depth, n, metallic=1.0, roughness=0.6), _sensor(), cfg, np.random.default_rng(2)
    )
    assert (tilted[centre] == 0).mean() < 0.5 * (metal[centre] == 0).mean()


def test_grazing_angles_drop_out():
    depth = np.full((H, W), 0.8)
    n = np.zeros((H, W, 3))
    n[..., 0], n[..., 2] = np.sin(np.deg2rad(87)), -np.cos(np.deg2rad(87))
    out = degrade(
        _passes(depth, n), _sensor(), ParametricConfig(edge_band_px=0.0), np.random.default_rng(3)
    )
    centre = np.s_[
        H // 2 - 5 : H // 2 + 5, W // 2 - 5 : W // 2 + 5
    ]  # view ray ~ optical axis: 87 deg
    assert (out[centre] == 0).mean() > 0.7
    front = degrade(
        _passes(depth), _sensor(), ParametricConfig(edge_band_px=0.0), np.random.default_rng(3)
    )
    assert (front[centre] == 0).mean() < 0.05


def test_same_generator_seed_same_output_and_range_limits():
    depth = np.full((H, W), 1.0)
    depth[:, :10] = 0.2  # nearer than min range
    a = degrade(
        _passes(depth, metallic=1.0, roughness=0.1),
        _sensor(),
        ParametricConfig(),
        np.random.default_rng(4),
    )
    b = degrade(
        _passes(depth, metallic=1.0, roughness=0.1),
        _sensor(),
        ParametricConfig(),
        np.random.default_rng(4),
    )
    c = degrade(
        _passes(depth, metallic=1.0, roughness=0.1),
        _sensor(),
        ParametricConfig(),
        np.random.default_rng(5),
    )
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not a[:, :10].any()


def test_the_artifacts_config_sets_up_the_model_that_render_calls(artifact_scenes):
    from synth.artifacts.models import ArtifactsConfig, ParametricModel

    spec = artifact_scenes.scene(0)
    geo, sensor = artifact_scenes.passes(spec)
    model = ArtifactsConfig().setup(spec)
    assert isinstance(model, ParametricModel)
    got = model.degrade(0, geo, np.random.default_rng(5))
    want = degrade(geo, sensor, ArtifactsConfig().parametric, np.random.default_rng(5))
    np.testing.assert_array_equal(got.depth_raw, want)
    assert got.extras == {} and got.sensor == {}
    assert (got.depth_raw == 0).any() and (got.depth_raw > 0).any()  # holes and measurements
    model.close()


def test_the_artifacts_config_sets_up_the_active_stereo_model_with_the_scenes_camera(
    artifact_scenes,
):
    from synth.artifacts.active_stereo import ActiveStereoConfig
    from synth.artifacts.models import ActiveStereoModel, ArtifactsConfig

    spec = artifact_scenes.scene(0)
    cfg = ArtifactsConfig(model="active_stereo")
    model = cfg.setup(spec, camera="d415", threads=1)
    assert isinstance(model, ActiveStereoModel)
    assert model.simulator.cfg.camera == "d415" and model.simulator.cfg.threads == 1
    model.close()
    # The config's own camera wins over the scene's: a D435 refuses a scene drawn for a D415.
    own = ArtifactsConfig(model="active_stereo", active_stereo=ActiveStereoConfig(camera="d435"))
    with pytest.raises(ValueError, match="is not that of camera model 'd435'"):
        own.setup(spec, camera="d415", threads=1)
