"""realdata import --layout files: depth encodings, invalid values, poses, low-res depth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml

from realdata.frames import FrameError, iter_frames
from realdata.import_spec import decode_depth_units
from realdata.importers import import_capture_layout

H, W = 48, 64
INTR = {"fx": 60.0, "fy": 60.0, "cx": 31.5, "cy": 23.5}


def _write(tmp_path, units: np.ndarray, spec: dict, rgb_shape=(H, W, 3)) -> object:
    data = tmp_path / "data"
    data.mkdir(exist_ok=True)
    cv2.imwrite(str(data / "c0.jpg"), np.full(rgb_shape, 128, np.uint8))
    cv2.imwrite(str(data / "d0.png"), units)
    spec = {
        "root": "data",
        "intrinsics": INTR,
        "frames": [{"rgb": "c0.jpg", "depth": "d0.png"}],
        **spec,
    }
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def test_tum_scale_and_kinect_v2_invalid_value(tmp_path):
    units = np.full((H, W), 0.9 * 5000, np.uint16)  # TUM: 1/5000 m
    units[:4] = 65535
    path = _write(
        tmp_path, units, {"depth_scale": 0.0002, "invalid": [65535], "sensor": {"model": "X"}}
    )
    assert import_capture_layout("files", path, tmp_path / "out") == 1
    (f,) = iter_frames(tmp_path / "out")
    assert f.record.scene == "spec" and f.camera.sensor["model"] == "X"
    assert np.all(f.depth_raw[:4] == 0)  # 65535 = no return, not 13 m
    np.testing.assert_allclose(f.depth_raw[4:], 0.9, atol=2e-4)
    assert f.camera.intrinsics.fx == 60.0


def test_sun_rotated_bits_decode_to_millimetres(tmp_path):
    mm = np.full((H, W), 1500, np.uint16)
    stored = ((mm << 3) | (mm >> 13)).astype(np.uint16)  # SUN RGB-D's encoding of 1500 mm
    np.testing.assert_array_equal(decode_depth_units(stored, "sun", []), 1500)
    path = _write(tmp_path, stored, {"depth_scale": 0.001, "encoding": "sun"})
    import_capture_layout("files", path, tmp_path / "out")
    (f,) = iter_frames(tmp_path / "out")
    np.testing.assert_allclose(f.depth_raw, 1.5, atol=1e-3)
    # Read as linear millimetres the same file is 12 m: the unit check does not catch that,
    # which is why the spec names the encoding.
    assert np.median(decode_depth_units(stored, "linear", [])) * 0.001 > 10


def test_low_resolution_depth_resizes_rgb_and_intrinsics(tmp_path):
    units = np.full((H // 4, W // 4), 2000, np.uint16)
    spec = {"depth_scale": 0.001, "rgb_to_depth_size": True}
    path = _write(tmp_path, units, spec, rgb_shape=(H, W, 3))
    import_capture_layout("files", path, tmp_path / "out")
    (f,) = iter_frames(tmp_path / "out")
    assert f.rgb.shape == (H // 4, W // 4, 3)
    assert f.camera.intrinsics.fx == pytest.approx(15.0)
    assert f.camera.intrinsics.cx == pytest.approx((31.5 + 0.5) / 4 - 0.5)


def test_pose_file_and_errors_name_the_file(tmp_path):
    units = np.full((H, W), 1000, np.uint16)
    path = _write(tmp_path, units, {"depth_scale": 0.001})
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.2, 0.3]
    np.savetxt(tmp_path / "data" / "p0.txt", T)
    spec = yaml.safe_load(path.read_text())
    spec["frames"][0]["pose"] = "p0.txt"
    path.write_text(yaml.safe_dump(spec))
    import_capture_layout("files", path, tmp_path / "out")
    (f,) = iter_frames(tmp_path / "out")
    np.testing.assert_allclose(f.camera.T_world_cam, T)
    for bad, words in (
        ({"depth_scale": -1}, "depth_scale"),
        ({"depth_scale": 0.001, "encoding": "bits"}, "encoding"),
        ({"depth_scale": 0.001, "colour": 1}, "unknown keys"),
    ):
        p = _write(tmp_path, units, bad)
        with pytest.raises(FrameError, match=words) as err:
            import_capture_layout("files", p, tmp_path / "o2")
        assert "spec.yaml" in str(err.value)
    # millimetres declared as metres: refused by the unit check, with the depth file named
    p = _write(tmp_path, units, {"depth_scale": 1.0})
    with pytest.raises(FrameError, match="d0.png.*millimetres"):
        import_capture_layout("files", p, tmp_path / "o3")
