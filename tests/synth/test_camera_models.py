"""Camera models as data, the projector pattern and the IR sensor response."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from realdata.config import ConfigError
from synth.camera_models import D415, D435, IRResponseConfig, load_camera_model
from synth.ir_sensor import exposure_for, sensor_response
from synth.projector_pattern import make_pattern, texture_size
from synth.scenes import SensorSpec


def test_presets_field_of_view_and_scene_geometry():
    k = D415.ir_intrinsics()
    assert (k.width, k.height) == (1280, 720)
    assert math.degrees(2 * math.atan(640 / k.fx)) == pytest.approx(71.57)
    half = D415.ir_intrinsics(640)
    assert (half.width, half.height) == (640, 360) and half.fx == pytest.approx(k.fx / 2)
    # SceneSpec's default sensor is the D415 preset's geometry.
    assert D415.sensor_spec() == SensorSpec()
    s = D435.sensor_spec()
    assert s.model == "d435" and s.baseline_m == 0.050
    # Projector relative to the colour camera = its position minus the colour camera's.
    assert s.projector_offset_m[0] == pytest.approx(0.025 + 0.0147)


def test_camera_yaml_starts_from_a_preset_and_rejects_unknown_keys(tmp_path):
    good = tmp_path / "mycam.yaml"
    good.write_text("base: d415\nname: mycam\nbaseline_m: 0.06\nresponse: {bits: 10}\n")
    cam = load_camera_model(str(good))
    assert cam.name == "mycam" and cam.baseline_m == 0.06 and cam.response.bits == 10
    assert cam.response.full_well_e == D415.response.full_well_e  # merged field by field
    assert cam.ir_hfov_deg == D415.ir_hfov_deg
    bad = tmp_path / "bad.yaml"
    bad.write_text("base: d415\nbaseline: 0.06\n")
    with pytest.raises(ConfigError, match="baseline"):
        load_camera_model(str(bad))
    with pytest.raises(ConfigError, match="not a preset"):
        load_camera_model("d999")


def test_random_dots_are_seeded_even_and_of_the_configured_count():
    a, b = make_pattern(D415), make_pattern(D415)
    assert np.array_equal(a, b)
    w, h = texture_size(D415)
    assert a.shape == (h, w)
    peaks = (a == cv2.dilate(a, np.ones((3, 3), np.uint8))) & (a > 0.3)
    assert abs(int(peaks.sum()) - D415.pattern.dots) < 0.2 * D415.pattern.dots
    # Stratified: no 40x40-texel window (about 3 expected dots' spacing) without a dot.
    box = cv2.boxFilter(peaks.astype(np.float32), -1, (40, 40), normalize=False)
    assert box[20:-20, 20:-20].min() >= 1
    other = make_pattern(D435)
    assert other.shape != a.shape or not np.array_equal(other, a)


def test_pattern_image_file_is_used_and_a_missing_one_is_named(tmp_path):
    import dataclasses

    img = np.zeros((50, 80), np.uint8)
    img[:, 40:] = 255
    path = tmp_path / "pattern.png"
    cv2.imwrite(str(path), img)
    cam = dataclasses.replace(
        D415, pattern=dataclasses.replace(D415.pattern, kind="image", path=str(path))
    )
    tex = make_pattern(cam)
    w, _ = texture_size(cam)
    assert tex[:, : w // 2 - 20].max() == 0 and tex[:, w // 2 + 20 :].min() == pytest.approx(1)
    missing = dataclasses.replace(
        cam, pattern=dataclasses.replace(cam.pattern, path=str(tmp_path / "x.png"))
    )
    with pytest.raises(ValueError, match="x.png"):
        make_pattern(missing)


def test_sensor_response_noise_saturation_and_bits():
    cfg = IRResponseConfig(full_well_e=10000.0, read_noise_e=0.0, bits=10, auto_exposure=False)
    rng = np.random.default_rng(0)
    flat = np.full((200, 200), 0.25, np.float32)
    dn = sensor_response(flat, 10000.0, cfg, rng)
    assert dn.dtype == np.uint16
    # 2500 e-: mean 0.25 of 1023 levels, shot noise sqrt(2500) = 50 e- = 5.1 levels.
    assert dn.mean() == pytest.approx(0.25 * 1023, rel=0.01)
    assert dn.std() == pytest.approx(50 / 10000 * 1023, rel=0.1)
    hot = sensor_response(np.full((4, 4), 5.0, np.float32), 10000.0, cfg, rng)
    assert (hot == 1023).all()
    eight = sensor_response(flat, 10000.0, IRResponseConfig(bits=8, auto_exposure=False), rng)
    assert eight.dtype == np.uint8


def test_auto_exposure_sets_the_mean_level():
    cfg = IRResponseConfig(exposure_target=0.2, read_noise_e=0.0)
    img = np.random.default_rng(1).random((100, 100)).astype(np.float32) * 0.01
    e = exposure_for(img, cfg)
    dn = sensor_response(img, e, cfg, np.random.default_rng(2))
    assert dn.mean() / 255 == pytest.approx(0.2, rel=0.03)


def test_example_camera_file_loads_and_scenes_take_its_geometry():
    from realdata.config import load_config
    from synth.render import SynthConfig
    from synth.sampler import sample_scene

    cam = load_camera_model("configs/cameras/my_d415.yaml")
    assert cam.name == "my_d415" and cam.response.bits == 10
    cfg = load_config(
        SynthConfig,
        "configs/synth/active_stereo.yaml",
        ["scene.sensor=configs/cameras/my_d415.yaml"],
    )
    spec = sample_scene(cfg.scene, 0, 0)
    assert spec.sensor == cam.sensor_spec() and spec.sensor.baseline_m == 0.055
