"""Hole transfer: a real mask over another frame's valid depth, truth = that depth."""

from __future__ import annotations

import numpy as np

from realdata.camera import CameraInfo, Intrinsics
from realdata.frames import Frame, FrameRecord, iter_frames
from realdata.hole_transfer import HoleMask, hole_mask, transfer_holes, write_transfer_dataset


def _frame(h, w, scene, seed=0):
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.5, 1.5, (h, w)).astype(np.float32)
    depth[: h // 8] = 0  # the frame's own holes: no truth there
    rec = FrameRecord(id=f"{scene}/v", scene=scene, view="v", split="val", domain="real", paths={})
    cam = CameraInfo(Intrinsics(50, 50, w / 2, h / 2, w, h), np.eye(4), 0.0001, {"model": scene})
    return Frame(rec, rng.integers(0, 255, (h, w, 3), dtype=np.uint8), depth, depth * 0, cam)


def test_hole_mask_box_and_resize():
    d = np.ones((40, 60), np.float32)
    d[0, :] = 0
    d[20, 30] = np.nan
    assert hole_mask(d).sum() == 61
    assert hole_mask(d, (5, 35, 5, 55)).sum() == 1  # the border is not a sensor hole
    holes = np.zeros((20, 30), bool)
    holes[5:10, 5:10] = True
    out = transfer_holes(d, holes)
    assert out.shape == d.shape and (out[10:20, 10:20] == 0).all() and out[30, 50] == 1


def test_transfer_dataset_pairs_sensors_by_aspect(tmp_path):
    a, b, c = _frame(48, 64, "a"), _frame(24, 32, "b", 1), _frame(36, 64, "c", 2)
    holes = np.zeros((48, 64), bool)
    holes[20:30, 10:40] = True
    masks = [
        HoleMask("ma", "a", holes),
        HoleMask("mb", "b", holes[::2, ::2]),
        HoleMask("mc", "c", holes[:36]),
    ]
    report = write_transfer_dataset([("a", a), ("b", b), ("c", c)], masks, tmp_path / "t")
    written = {e["frame"] for e in report if e["written"]}
    assert written == {"a__v/holes_mb", "b__v/holes_ma"}  # c is 16:9; own sensor's mask skipped
    frames = {f.record.id: f for f in iter_frames(tmp_path / "t")}
    f = frames["a__v/holes_mb"]
    scored = (f.depth_raw == 0) & (f.depth_gt > 0)
    assert scored.sum() == 10 * 30  # the transferred holes, all on valid depth
    np.testing.assert_allclose(f.depth_gt[scored], a.depth_raw[scored], atol=1e-4)
    assert (f.depth_gt[: 48 // 8] == 0).all()  # no truth where the frame had none
    assert f.camera.sensor["hole_source_sensor"] == "b"
    again = write_transfer_dataset([("a", a), ("b", b), ("c", c)], masks, tmp_path / "t")
    assert [e["frame"] for e in again] == [e["frame"] for e in report]  # resumes, no duplicates
    assert len(list(iter_frames(tmp_path / "t"))) == 2


def test_holes_moved_without_shift_keep_a_border_band_along_a_border():
    """A stereo camera's band at the left side: shifted it lands inside the frame on most
    draws; mirrored only, it is the band at the left or the right side, every draw."""
    from realdata.hole_transfer import moved_holes

    holes = np.zeros((30, 40), bool)
    holes[:, :6] = True
    bands = [holes, holes[:, ::-1]]
    rng = np.random.default_rng(0)
    kept = [moved_holes(holes, rng, shift=False) for _ in range(20)]
    assert all(any(np.array_equal(k, b) for b in bands) for k in kept)
    assert {bool(k[0, 0]) for k in kept} == {True, False}  # both sides drawn
    shifted = [moved_holes(holes, rng) for _ in range(20)]
    assert sum(not any(np.array_equal(s, b) for b in bands) for s in shifted) >= 15
    assert all(s.sum() == holes.sum() for s in kept + shifted)
