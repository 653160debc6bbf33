"""bench/real_selfsup_set.py: real frames at the network's pixel scale, their own depth as truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bench import real_hidden_check
from bench.real_selfsup_set import write_selfsup_set
from model.data import SourceConfig
from model.data.mixed import MixedDataset
from model.inference import resize_depth_area
from realdata.frames import iter_frames
from realdata.toy import make_toy_dataset


def _one_pose(seed: int, h: int, w: int):
    """(depth (h, w) metres near 1 m, RGB, camera at the identity pose, fx 50 px)."""
    from realdata.camera import CameraInfo, Intrinsics

    rng = np.random.default_rng(seed)
    depth = (1.0 + 0.2 * rng.random((h, w))).astype(np.float32)
    rgb = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    cam = CameraInfo(Intrinsics(50.0, 50.0, (w - 1) / 2, (h - 1) / 2, w, h), np.eye(4), 0.001)
    return depth, rgb, cam


def _write_views(root, depths: dict, rgb, cam) -> None:
    """One scene ``cam`` of views named as ``depths``' keys, their measured depth its values."""
    from realdata.frames import DatasetWriter

    writer = DatasetWriter(root, name="cam", domain="real", generator={"t": 1})
    for view, d in depths.items():
        writer.add_view(scene="cam", view=view, split="val", rgb=rgb, depth_raw=d,
                        depth_gt=np.zeros_like(d), camera=cam)  # fmt: skip


def test_frames_are_resized_to_the_network_scale_with_their_depth_as_truth(tmp_path):
    imported = tmp_path / "imported"
    make_toy_dataset(imported / "cam", scenes=2, views=2, w=64, h=48, seed=3)
    src = {(f.record.scene, f.record.view): f for f in iter_frames(imported / "cam")}
    fx = next(iter(src.values())).camera.intrinsics.fx / 2  # half the frames' focal length
    out = tmp_path / "selfsup"
    assert write_selfsup_set(imported, ["cam"], out, fx) == 4
    assert write_selfsup_set(imported, ["cam"], out, fx) == 0  # resumed: nothing twice
    frames = list(iter_frames(out))
    assert len(frames) == 4
    for f in frames:
        assert f.record.split == "train" and f.depth_raw.shape == (24, 32)
        assert f.camera.intrinsics.fx == pytest.approx(fx)
        np.testing.assert_array_equal(f.depth_gt, f.depth_raw)
    for f in frames:  # scenes kept apart: cam__<scene>
        g = src[(f.record.scene.split("__", 1)[1], f.record.view)]
        want = resize_depth_area(g.depth_raw, (32, 24))
        np.testing.assert_allclose(f.depth_raw, want, atol=1e-3)  # uint16 mm round trip
    # trained with transfer_holes 1.0, each sample has pixels to learn: holes with truth
    ds = MixedDataset([SourceConfig(str(out), transfer_holes=1.0)], "train")
    for i in range(len(ds)):
        s = ds[(i, 5 + i)]
        assert ((s["depth_raw"] <= 0) & (s["depth_gt"] > 0)).any(), i
    with pytest.raises(FileNotFoundError, match="missing"):
        write_selfsup_set(imported, ["cam", "missing"], tmp_path / "x", fx)
    assert not (tmp_path / "x").exists()  # refused before anything was written


def test_hide_removes_every_pixel_the_transfer_set_scores_from_input_and_truth(tmp_path):
    """With ``hide`` a frame keeps only what its camera measured outside the holes laid on it
    by a hole-transfer set (over all its masks), in input and truth alike; frames the set has
    no holes for are written as they are; a transfer set of other frames is refused."""
    from realdata.hole_transfer import HoleMask, write_transfer_dataset

    imported = tmp_path / "imported"
    make_toy_dataset(imported / "cam", scenes=2, views=1, w=64, h=48, seed=3)
    frames = list(iter_frames(imported / "cam"))
    rng = np.random.default_rng(0)
    masks = [HoleMask(f"m{k}", "other", rng.random((48, 64)) < 0.2) for k in range(2)]
    transfer = tmp_path / "transfer"
    write_transfer_dataset([("cam", frames[0])], masks, transfer)  # holes on frame 0 only
    scored = (frames[0].depth_raw > 0) & (masks[0].holes | masks[1].holes)
    assert scored.sum() > 100
    out = tmp_path / "own"
    fx = frames[0].camera.intrinsics.fx  # the frames' own scale: nothing resized
    assert write_selfsup_set(imported, ["cam"], out, fx, hide=[transfer]) == 2
    got = {(f.record.scene, f.record.view): f for f in iter_frames(out)}
    a = got[(f"cam__{frames[0].record.scene}", frames[0].record.view)]
    assert (a.depth_raw[scored] == 0).all() and (a.depth_gt[scored] == 0).all()
    keep = ~scored
    np.testing.assert_allclose(a.depth_raw[keep], frames[0].depth_raw[keep], atol=1e-3)
    np.testing.assert_array_equal(a.depth_gt, a.depth_raw)
    assert "hidden" in a.camera.sensor
    b = got[(f"cam__{frames[1].record.scene}", frames[1].record.view)]
    np.testing.assert_allclose(b.depth_raw, frames[1].depth_raw, atol=1e-3)
    assert "hidden" not in b.camera.sensor
    wrong = tmp_path / "imported_big"
    make_toy_dataset(wrong / "cam", scenes=2, views=1, w=80, h=60, seed=3)
    with pytest.raises(ValueError, match="not the frames it was made from"):
        write_selfsup_set(wrong, ["cam"], tmp_path / "y", fx, hide=[transfer])
    with pytest.raises(FileNotFoundError, match="no frames.jsonl"):
        write_selfsup_set(imported, ["cam"], tmp_path / "z", fx, hide=[tmp_path / "none"])


def test_hide_seen_removes_the_pixels_that_see_a_scored_point_from_another_frame(tmp_path):
    """Two frames of one scene from the same pose: holes laid on the first only. With
    ``hide_seen_m`` the second loses the pixels that show the first's scored points (at most
    one pixel beyond them), without it keeps them; a far-off depth is not the same point."""
    from realdata.frames import DatasetWriter
    from realdata.hole_transfer import HoleMask, write_transfer_dataset

    h, w = 48, 64
    depth, rgb, cam = _one_pose(1, h, w)
    imported = tmp_path / "imported"
    far = depth.copy()
    far[:, : w // 2] += 0.5  # the left half of the second frame sees something else
    _write_views(imported / "cam", {"0": depth, "1": far}, rgb, cam)
    first = next(f for f in iter_frames(imported / "cam") if f.record.view == "0")
    holes = np.zeros((h, w), bool)
    holes[10:20, 5:60] = True
    transfer = tmp_path / "transfer"
    write_transfer_dataset([("cam", first)], [HoleMask("m", "other", holes)], transfer)
    fx = 50.0
    write_selfsup_set(imported, ["cam"], tmp_path / "plain", fx, hide=[transfer])
    write_selfsup_set(imported, ["cam"], tmp_path / "seen", fx, hide=[transfer], hide_seen_m=0.02)
    get = {p: {f.record.view: f for f in iter_frames(tmp_path / p)} for p in ("plain", "seen")}
    assert (get["plain"]["1"].depth_raw > 0).all()  # only the first frame's pixels are hidden
    gone = get["seen"]["1"].depth_raw <= 0
    right = np.zeros((h, w), bool)
    right[:, w // 2 :] = True
    assert gone[holes & right].all()  # the same points, seen by the second frame
    near = np.zeros((h, w), bool)
    near[9:21, 4:61] = True
    assert not gone[~(near & right)].any()  # nothing else, and not the far-off left half
    np.testing.assert_array_equal(get["seen"]["0"].depth_raw, get["plain"]["0"].depth_raw)
    # a set of fused truth (one view per frame, its holes' truth): its points, scored in the
    # second frame's holes, are hidden in the first, which measured them
    fused = DatasetWriter(tmp_path / "fused", name="f", domain="real", generator={"t": 1})
    raw = far.copy()
    raw[30:40, 40:60] = 0.0  # holes of the second frame's own sensor, with fused truth
    fused.add_view(scene="cam", view="1", split="val", rgb=rgb, depth_raw=raw, depth_gt=far,
                   camera=cam)  # fmt: skip
    write_selfsup_set(imported, ["cam"], tmp_path / "f", fx, hide=[tmp_path / "fused"],
                      hide_seen_m=0.02)  # fmt: skip
    a = {f.record.view: f for f in iter_frames(tmp_path / "f")}["0"]
    assert (a.depth_raw[30:40, 40:60] == 0).all()
    assert (a.depth_raw[:28] > 0).all() and (a.depth_raw[42:] > 0).all()
    # bench/real_hidden_check.py, written apart from seen_elsewhere, agrees: the second frame
    # shows the first's scored points until --hide-seen removes them
    argv = [
        "--frames",
        str(imported / "cam"),
        "--hide",
        str(transfer),
        "--out",
        str(tmp_path / "c"),
    ]
    assert real_hidden_check.main(argv) == 0
    rows = {
        r["frame"]: r
        for r in json.loads((tmp_path / "c" / "hidden_check.json").read_text())["rows"]
    }
    assert rows["cam__0"]["shown_hide"] > 0.4 and rows["cam__0"]["shown_hide_seen"] == 0.0
    assert rows["cam__1"]["scored_px"] == 0
    with pytest.raises(ValueError, match="needs hide"):
        write_selfsup_set(imported, ["cam"], tmp_path / "x", fx, hide_seen_m=0.02)


def test_val_holes_write_a_selfval_view_whose_scored_pixels_no_train_view_holds(tmp_path):
    """Each frame gets a ``val`` view scored on its own holes mirrored top to bottom over its
    measured depth (truth: that depth); its ``train`` view has lost exactly those pixels; the
    trainer's validation split reads the val views; a second call writes nothing twice."""
    imported = tmp_path / "imported"
    make_toy_dataset(imported / "cam", scenes=2, views=1, w=64, h=48, seed=3)
    src = {f.record.scene: f for f in iter_frames(imported / "cam")}
    fx = next(iter(src.values())).camera.intrinsics.fx  # the frames' own scale
    out = tmp_path / "own"
    assert write_selfsup_set(imported, ["cam"], out, fx, val_holes=True) == 2
    assert write_selfsup_set(imported, ["cam"], out, fx, val_holes=True) == 0
    frames = {(f.record.scene, f.record.view): f for f in iter_frames(out)}
    assert sorted(f.record.split for f in frames.values()) == ["train", "train", "val", "val"]
    for scene, g in src.items():
        v = frames[(f"cam__{scene}", f"{g.record.view}_selfval")]
        t = frames[(f"cam__{scene}", g.record.view)]
        measured = g.depth_raw > 0
        want = np.flipud(~measured) & measured
        assert want.sum() > 20
        np.testing.assert_array_equal((v.depth_raw <= 0) & (v.depth_gt > 0), want)
        np.testing.assert_allclose(v.depth_gt[measured], g.depth_raw[measured], atol=1e-3)
        assert (t.depth_raw[want] == 0).all() and (t.depth_gt[want] == 0).all()
        keep = measured & ~want
        np.testing.assert_allclose(t.depth_raw[keep], g.depth_raw[keep], atol=1e-3)
        assert "self-validation" in t.camera.sensor["hidden"]
    assert len(MixedDataset([SourceConfig(str(out))], "val")) == 2
    assert len(MixedDataset([SourceConfig(str(out))], "train")) == 2


def test_val_holes_with_hide_seen_hide_the_selfval_points_from_the_other_frames(tmp_path):
    """Two frames of one scene from one pose: the first has a hole block, so its self-
    validation scores the mirrored block; with ``hide_seen_m`` the second frame's train view
    loses the pixels showing those points, and the scoring set's pixels as before."""
    from realdata.hole_transfer import HoleMask, write_transfer_dataset

    h, w = 48, 64
    depth, rgb, cam = _one_pose(2, h, w)
    imported = tmp_path / "imported"
    holed = depth.copy()
    holed[4:8, 10:30] = 0.0  # mirrored: rows 40-43
    _write_views(imported / "cam", {"0": holed, "1": depth}, rgb, cam)
    first = next(f for f in iter_frames(imported / "cam") if f.record.view == "0")
    scored = np.zeros((h, w), bool)
    scored[20:24, 40:60] = True
    transfer = tmp_path / "transfer"
    write_transfer_dataset([("cam", first)], [HoleMask("m", "other", scored)], transfer)
    out = tmp_path / "own"
    write_selfsup_set(imported, ["cam"], out, 50.0, hide=[transfer], hide_seen_m=0.02,
                      val_holes=True)  # fmt: skip
    got = {f.record.view: f for f in iter_frames(out)}
    assert sorted(got) == ["0", "0_selfval", "1"]  # the second frame has no holes to mirror
    val = np.zeros((h, w), bool)
    val[40:44, 10:30] = True
    v = got["0_selfval"]
    np.testing.assert_array_equal((v.depth_raw <= 0) & (v.depth_gt > 0), val)
    assert (v.depth_gt[scored] == 0).all()  # the scoring set's pixels stay hidden
    second = got["1"].depth_raw <= 0
    assert second[val].all() and second[scored].all()  # both seen from the second frame
    near = np.zeros((h, w), bool)
    near[39:45, 9:31] = True
    near[19:25, 39:61] = True
    assert not second[~near].any()  # nothing else
