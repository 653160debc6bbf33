"""realdata import: the capture layout, RealSense PNG dumps, ClearGrasp EXR; unit checks."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from realdata.frames import FrameError, iter_frames, read_dataset_meta
from realdata.importers import check_depth_units, import_capture_layout

H, W = 48, 64
INTR = {"fx": 60.0, "fy": 60.0, "cx": 31.5, "cy": 23.5, "width": W, "height": H}


def _rgb(seed=0):
    return np.random.default_rng(seed).integers(0, 255, (H, W, 3), dtype=np.uint8)


def _depth_mm(z_m=0.8):
    d = np.full((H, W), z_m * 1000, np.float64)
    d[:10, :10] = 0  # a hole
    d[20:30, 20:40] = (z_m - 0.1) * 1000
    return d.astype(np.uint16)


def test_capture_layout_with_rig_poses(tmp_path):
    src = tmp_path / "capture"
    rig = {}
    for s in ("scene_a", "scene_b"):
        for c, cam in enumerate(("cam0", "cam1")):
            d = src / s / cam
            d.mkdir(parents=True)
            cv2.imwrite(str(d / "rgb.png"), _rgb(c))
            cv2.imwrite(str(d / "depth.png"), _depth_mm())
            (d / "intrinsics.json").write_text(json.dumps({**INTR, "depth_scale": 0.001}))
            T = np.eye(4)
            T[0, 3] = 0.1 * c
            rig[cam] = {"T_world_cam": T.tolist()}
    (src / "rig.json").write_text(json.dumps(rig))
    out = tmp_path / "ds"
    assert import_capture_layout("capture", src, out, val_fraction=0.5) == 4
    frames = list(iter_frames(out))
    assert len(frames) == 4 and read_dataset_meta(out)["domain"] == "real"
    assert {f.record.split for f in frames} == {"train", "val"}
    f = next(f for f in frames if f.record.view == "cam1")
    assert f.camera.depth_scale == 0.001 and f.camera.T_world_cam[0, 3] == pytest.approx(0.1)
    assert f.depth_raw[25, 30] == pytest.approx(0.7) and f.depth_raw[0, 0] == 0
    assert not f.mask_gt.any()  # no truth until realdata fuse
    # A rerun skips what is there.
    assert import_capture_layout("capture", src, out) == 0


@pytest.mark.parametrize(
    "names", [("color_{}.png", "depth_{}.png"), ("s{}_Color.png", "s{}_Depth.png")]
)
def test_realsense_dumps_with_rs2_intrinsics(tmp_path, names):
    src = tmp_path / "rs"
    src.mkdir()
    rs2 = {
        "width": W,
        "height": H,
        "ppx": 31.0,
        "ppy": 24.0,
        "fx": 61.0,
        "fy": 62.0,
        "model": "brown_conrady",
        "coeffs": [0, 0, 0, 0, 0],
    }
    (src / "intrinsics.json").write_text(json.dumps({"color": rs2, "depth_scale": 0.001}))
    for k in (2, 10, 1):
        cv2.imwrite(str(src / names[0].format(k)), _rgb(k))
        cv2.imwrite(str(src / names[1].format(k)), _depth_mm(0.5 + 0.1 * k))
    out = tmp_path / "ds"
    assert import_capture_layout("realsense", src, out) == 3
    frames = sorted(iter_frames(out), key=lambda f: f.record.view)
    # Natural order of the dump numbers: 1, 2, 10.
    assert [round(float(f.depth_raw[40, 60]), 3) for f in frames] == [0.6, 0.7, 1.5]
    assert frames[0].camera.intrinsics.cx == 31.0 and frames[0].camera.intrinsics.fy == 62.0


def _write_exr(path, arr):
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {"R": arr.astype(np.float32)}).write(str(path))


def test_cleargrasp_real_folder(tmp_path):
    src = tmp_path / "cleargrasp-dataset-test-val" / "real-test" / "d415"
    src.mkdir(parents=True)
    (src / "camera_intrinsics.yaml").write_text("fx: 60.0\nfy: 60.0\ncx: 31.5\ncy: 23.5\n")
    gt = np.full((H, W), 0.6, np.float32)
    raw = gt.copy()
    raw[20:30, 20:30] = np.nan  # the transparent object: no depth
    for k in range(2):
        cv2.imwrite(str(src / f"{k:09d}-transparent-rgb-img.jpg"), _rgb(k))
        _write_exr(src / f"{k:09d}-transparent-depth-img.exr", raw)
        _write_exr(src / f"{k:09d}-opaque-depth-img.exr", gt)
    out = tmp_path / "ds"
    assert import_capture_layout("cleargrasp", tmp_path, out) == 2
    f = next(iter(iter_frames(out)))
    assert f.depth_gt[25, 25] == pytest.approx(0.6, abs=1e-4) and f.depth_raw[25, 25] == 0
    assert f.record.scene == "cleargrasp-dataset-test-val_real-test_d415"


def test_wrong_units_are_caught_with_the_suspected_mistake(tmp_path):
    metres = np.full((H, W), 0.9)
    check_depth_units(metres, "ok.png")
    with pytest.raises(FrameError, match="millimetres read as metres"):
        check_depth_units(metres * 1000, "mm.png")
    with pytest.raises(FrameError, match="metres stored as uint16"):
        check_depth_units(np.full((H, W), 1.0) * 0.001, "int_metres.png")
    # Through the importer: integer metres in a uint16 PNG with the usual 1 mm scale.
    src = tmp_path / "capture" / "s" / "cam0"
    src.mkdir(parents=True)
    cv2.imwrite(str(src / "rgb.png"), _rgb())
    cv2.imwrite(str(src / "depth.png"), np.full((H, W), 1, np.uint16))
    (src / "intrinsics.json").write_text(json.dumps({**INTR, "depth_scale": 0.001}))
    with pytest.raises(FrameError, match=r"depth\.png.*metres stored as uint16"):
        import_capture_layout("capture", tmp_path / "capture", tmp_path / "ds")


def test_missing_intrinsics_and_bag_without_pyrealsense_are_named(tmp_path):
    (tmp_path / "rs").mkdir()
    with pytest.raises(FrameError, match="intrinsics.json"):
        import_capture_layout("realsense", tmp_path / "rs", tmp_path / "ds")
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        (tmp_path / "x.bag").write_bytes(b"")
        with pytest.raises(FrameError, match=r"pyrealsense2.*\[bag\]"):
            import_capture_layout("bag", tmp_path / "x.bag", tmp_path / "ds_bag")


def _record(path, depths_mm, W=64, H=48):
    """A recording made with librealsense's software device and recorder (no camera)."""
    import time

    rs = pytest.importorskip("pyrealsense2")
    dev = rs.software_device()
    ds, cs = dev.add_sensor("Depth"), dev.add_sensor("Color")

    def stream(kind, uid, fmt, bpp):
        i = rs.intrinsics()
        i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = W, H, 60.0, 60.0, 31.5, 23.5
        i.model, i.coeffs = rs.distortion.none, [0.0] * 5
        v = rs.video_stream()
        v.type, v.index, v.uid, v.width, v.height, v.fps, v.bpp, v.fmt = (
            kind,
            0,
            uid,
            W,
            H,
            30,
            bpp,
            fmt,
        )
        v.intrinsics = i
        return v

    dp = ds.add_video_stream(stream(rs.stream.depth, 0, rs.format.z16, 2))
    cp = cs.add_video_stream(stream(rs.stream.color, 1, rs.format.rgb8, 3))
    ds.add_read_only_option(rs.option.depth_units, 0.001)
    e = rs.extrinsics()
    e.rotation, e.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
    dp.register_extrinsics_to(cp, e)
    rec = rs.recorder(str(path), dev)
    ds.open(dp)
    cs.open(cp)
    q = rs.frame_queue(10)
    ds.start(q)
    cs.start(q)
    for k, mm in enumerate(depths_mm):
        for sensor, prof, arr, bpp in (
            (ds, dp, np.full((H, W), mm, np.uint16), 2),
            (cs, cp, np.full((H, W, 3), 40 * k, np.uint8), 3),
        ):
            f = rs.software_video_frame()
            f.pixels, f.stride, f.bpp = arr, W * bpp, bpp
            f.timestamp, f.frame_number = k * 33.0, k
            f.domain = rs.timestamp_domain.hardware_clock
            f.profile = prof.as_video_stream_profile()
            sensor.on_video_frame(f)
        time.sleep(0.05)
    ds.stop()
    cs.stop()
    ds.close()
    cs.close()
    del rec


def test_realsense_recording_is_read_with_the_device_depth_units(tmp_path):
    path = tmp_path / "session.db3"  # librealsense >= 2.56 records rosbag2 (.db3)
    _record(path, [700, 800, 900, 1000])
    out = tmp_path / "ds"
    n = import_capture_layout("bag", path, out, every=1)
    frames = list(iter_frames(out))
    assert n == len(frames) >= 2  # the recorder may drop the first frameset
    depths = sorted(round(float(f.depth_raw[10, 10]), 3) for f in frames)
    assert set(depths) <= {0.7, 0.8, 0.9, 1.0}
    assert frames[0].camera.intrinsics.fx == 60.0 and frames[0].camera.depth_scale == 0.001
