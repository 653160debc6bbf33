"""The frame format: bit-exact round trip, and errors that name the broken file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from realdata.camera import CameraInfo, Intrinsics, look_at
from realdata.frames import (
    DatasetWriter,
    FrameError,
    encode_depth,
    iter_frames,
    load_frame,
    read_manifest,
    write_frame_files,
)

W, H = 40, 30


def _frame_arrays(rng: np.random.Generator):
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    gt_units = rng.integers(1, 65535, (H, W)).astype(np.uint16)
    raw_units = np.where(rng.uniform(size=(H, W)) < 0.2, 0, gt_units).astype(np.uint16)
    normals = rng.normal(size=(H, W, 3))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    instance = rng.integers(0, 5, (H, W)).astype(np.uint16)
    return rgb, gt_units, raw_units, normals, instance


def _camera(scale: float = 1e-4) -> CameraInfo:
    intr = Intrinsics(fx=35.0, fy=36.0, cx=19.5, cy=14.5, width=W, height=H)
    return CameraInfo(intr, look_at([0.3, 0.2, 0.9], [0, 0, 0]), scale, {"model": "test"})


def _write(root: Path, rng: np.random.Generator, scene: str = "s0", view: str = "v0"):
    rgb, gt_u, raw_u, normals, instance = _frame_arrays(rng)
    cam = _camera()
    rec = write_frame_files(
        root,
        scene=scene,
        view=view,
        split="train",
        domain="synthetic",
        rgb=rgb,
        depth_raw=raw_u * 1e-4,
        depth_gt=gt_u * 1e-4,
        camera=cam,
        extras={"normals": normals, "instance": instance},
    )
    DatasetWriter(root, name="t", domain="synthetic").add([rec])
    return rec, (rgb, gt_u, raw_u, normals, instance, cam)


def test_round_trip_is_bit_exact(tmp_path):
    rng = np.random.default_rng(1)
    rec, (rgb, gt_u, raw_u, normals, instance, cam) = _write(tmp_path, rng)
    [rec2] = read_manifest(tmp_path)
    assert rec2 == rec
    f = load_frame(tmp_path, rec2, extras=("normals", "instance"))
    np.testing.assert_array_equal(f.rgb, rgb)
    np.testing.assert_array_equal(encode_depth(f.depth_gt, 1e-4), gt_u)
    np.testing.assert_array_equal(encode_depth(f.depth_raw, 1e-4), raw_u)
    np.testing.assert_array_equal(f.extras["instance"], instance)
    assert np.abs(f.extras["normals"] - normals).max() < 2 / 65535 + 1e-6
    assert f.camera.intrinsics == cam.intrinsics
    np.testing.assert_array_equal(f.camera.T_world_cam, cam.T_world_cam)
    assert f.camera.depth_scale == cam.depth_scale and f.camera.sensor == cam.sensor
    # writing what was read gives the same bytes
    rec3 = write_frame_files(
        tmp_path / "copy",
        scene="s0",
        view="v0",
        split="train",
        domain="synthetic",
        rgb=f.rgb,
        depth_raw=f.depth_raw,
        depth_gt=f.depth_gt,
        camera=f.camera,
    )
    for key in ("rgb", "depth_raw", "depth_gt"):
        assert (tmp_path / "copy" / rec3.paths[key]).read_bytes() == (
            tmp_path / rec.paths[key]
        ).read_bytes()


def test_corrupt_png_names_the_file(tmp_path):
    rec, _ = _write(tmp_path, np.random.default_rng(2))
    p = tmp_path / rec.paths["rgb"]
    p.write_bytes(p.read_bytes()[:50])
    with pytest.raises(FrameError) as err:
        load_frame(tmp_path, rec)
    assert err.value.path == p and "PNG" in str(err.value)


def test_depth_of_wrong_size_names_the_file(tmp_path):
    import cv2

    rec, _ = _write(tmp_path, np.random.default_rng(3))
    p = tmp_path / rec.paths["depth_gt"]
    cv2.imwrite(str(p), np.ones((H + 2, W), np.uint16))
    with pytest.raises(FrameError, match="depth_gt.png: depth size"):
        load_frame(tmp_path, rec)


def test_depth_of_wrong_dtype_is_refused(tmp_path):
    import cv2

    rec, _ = _write(tmp_path, np.random.default_rng(3))
    p = tmp_path / rec.paths["depth_raw"]
    cv2.imwrite(str(p), np.ones((H, W), np.uint8))
    with pytest.raises(FrameError, match="depth_raw.png: depth must be single-channel uint16"):
        load_frame(tmp_path, rec)


def test_missing_camera_json_names_the_file(tmp_path):
    rec, _ = _write(tmp_path, np.random.default_rng(4))
    (tmp_path / rec.paths["camera"]).unlink()
    with pytest.raises(FrameError, match="camera.json is missing") as err:
        load_frame(tmp_path, rec)
    assert err.value.path == tmp_path / rec.paths["camera"]


@pytest.mark.parametrize("bad", ["../outside/rgb.png", "/etc/passwd"])
def test_manifest_path_outside_root_is_rejected(tmp_path, bad):
    rec, _ = _write(tmp_path, np.random.default_rng(5))
    line = json.loads((tmp_path / "frames.jsonl").read_text())
    line["paths"]["rgb"] = bad
    (tmp_path / "frames.jsonl").write_text(json.dumps(line) + "\n")
    with pytest.raises(FrameError, match="leaves the root") as err:
        read_manifest(tmp_path)
    assert "frames.jsonl:1" in str(err.value)


def test_writer_refuses_depth_the_scale_cannot_hold(tmp_path):
    rgb, gt_u, _, _, _ = _frame_arrays(np.random.default_rng(6))
    gt = gt_u * 1e-4
    gt[0, 0] = 6.6
    with pytest.raises(ValueError, match="exceeds 6.5535 m"):
        write_frame_files(
            tmp_path,
            scene="s",
            view="v",
            split="train",
            domain="synthetic",
            rgb=rgb,
            depth_raw=gt,
            depth_gt=gt,
            camera=_camera(),
        )
    gt[0, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        encode_depth(gt, 1e-4)


def test_torn_manifest_line_is_repaired_and_frames_are_kept(tmp_path):
    rng = np.random.default_rng(7)
    _write(tmp_path, rng, scene="s0")
    with open(tmp_path / "frames.jsonl", "a") as f:
        f.write('{"id": "s1/v0", "sce')  # a writer killed mid-line
    with pytest.raises(FrameError, match="frames.jsonl:2"):
        read_manifest(tmp_path)
    writer = DatasetWriter(tmp_path, name="t", domain="synthetic")
    assert writer.has("s0/v0") and not writer.has("s1/v0")
    assert [r.id for r in read_manifest(tmp_path)] == ["s0/v0"]
    assert len(list(iter_frames(tmp_path))) == 1


def test_writer_refuses_a_dataset_of_another_domain(tmp_path):
    DatasetWriter(tmp_path, name="t", domain="synthetic")
    with pytest.raises(FrameError, match="dataset.json: existing dataset has domain"):
        DatasetWriter(tmp_path, name="t", domain="real")


def test_writer_add_view_writes_the_frame_and_its_record_or_nothing(tmp_path):
    rng = np.random.default_rng(7)
    rgb, gt_u, raw_u, _, _ = _frame_arrays(rng)
    writer = DatasetWriter(tmp_path, name="t", domain="real")
    rec = writer.add_view(scene="s0", view="v0", split="val", rgb=rgb, depth_raw=raw_u * 1e-4,
                          depth_gt=gt_u * 1e-4, camera=_camera())  # fmt: skip
    assert rec.domain == "real" and writer.has(rec.id)
    assert [r.id for r in read_manifest(tmp_path)] == [rec.id]
    frame = load_frame(tmp_path, rec)
    np.testing.assert_array_equal(frame.rgb, rgb)
    # millimetres passed as metres: refused by name, and the manifest is unchanged
    with pytest.raises(FrameError, match="depth_raw"):
        writer.add_view(scene="s1", view="v0", split="train", rgb=rgb,
                        depth_raw=raw_u.astype(np.float32), depth_gt=gt_u * 1e-4,
                        camera=_camera(1.0))  # fmt: skip
    assert [r.id for r in read_manifest(tmp_path)] == [rec.id]
