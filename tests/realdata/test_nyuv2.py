"""NYU Depth v2 import: published HDF5 layouts, transposes, units, rescaling, splits, resume."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from realdata.frames import (
    BEYOND_FORMAT_KEY,
    FrameError,
    iter_frames,
    read_dataset_meta,
    read_manifest,
)
from realdata.nyuv2 import (
    NYU_INTRINSICS,
    NYUv2Config,
    add_parser,
    import_nyuv2,
    iter_h5_folder,
    iter_labeled_mat,
    iter_nyuv2_samples,
    read_mat_scenes,
    rescale_depth,
)
from realdata.sparsify import SparsifyConfig
from realdata.splits import hashed_split

MATLAB_HEADER = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: test HDF5 schema 1.00 ."


def _frame(rng: np.random.Generator, h: int, w: int, median_m: float = 2.5):
    """rgb (H, W, 3) uint8 with a bright top-left block; depth (H, W) m rising to the right."""
    rgb = rng.integers(0, 60, (h, w, 3)).astype(np.uint8)
    rgb[: h // 8, : w // 4] = 250  # asymmetric: wider than tall, at the top-left only
    depth = median_m * (0.8 + 0.4 * np.arange(w, dtype=np.float32) / w)[None, :].repeat(h, 0)
    depth[h // 2 :, w // 2 :] += 0.5  # a step, so the sparsifier has an edge to cut
    return rgb, depth.astype(np.float32)


def write_labeled_mat(path: Path, rgbs, depths, scenes=None, raw=None) -> Path:
    """A labeled .mat as MATLAB v7.3 writes it: HDF5 with MATLAB's axes reversed."""
    with h5py.File(path, "w", userblock_size=512) as f:
        f.create_dataset("images", data=np.stack(rgbs).transpose(0, 3, 2, 1))  # (N, 3, W, H)
        f.create_dataset("depths", data=np.stack(depths).transpose(0, 2, 1))  # (N, W, H)
        if raw is not None:
            f.create_dataset("rawDepths", data=np.stack(raw).transpose(0, 2, 1))
        if scenes is not None:
            refs = f.require_group("#refs#")
            ds = f.create_dataset("scenes", (1, len(scenes)), dtype=h5py.ref_dtype)
            for i, name in enumerate(scenes):
                chars = np.array([[ord(c)] for c in name], np.uint16)  # (n_chars, 1)
                ds[0, i] = refs.create_dataset(f"s{i}", data=chars).ref
    with open(path, "r+b") as fh:
        fh.write(MATLAB_HEADER.ljust(128, b" "))
    return path


def write_h5(path: Path, rgb: np.ndarray, depth: np.ndarray) -> Path:
    """A sparse-to-dense file: rgb (3, H, W) uint8, depth (H, W) float32 metres."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f.create_dataset("rgb", data=rgb.transpose(2, 0, 1))
        f.create_dataset("depth", data=depth.astype(np.float32))
    return path


SCENES = ["kitchen_0001", "kitchen_0001", "bedroom_0002", "bedroom_0002", "office_0003", "bath_4"]


@pytest.fixture
def small_mat(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    frames = [_frame(rng, 48, 64) for _ in SCENES]
    return write_labeled_mat(
        tmp_path / "nyu_depth_v2_labeled.mat",
        [f[0] for f in frames],
        [f[1] for f in frames],
        scenes=SCENES,
    )


def test_labeled_mat_in_the_published_layout_reads_upright(tmp_path):
    rng = np.random.default_rng(1)
    frames = [_frame(rng, 480, 640) for _ in range(2)]
    raw = [np.where(rng.random((480, 640)) < 0.2, 0.0, d).astype(np.float32) for _, d in frames]
    path = write_labeled_mat(
        tmp_path / "nyu.mat", [f[0] for f in frames], [f[1] for f in frames], ["a_1", "b_2"], raw
    )
    with h5py.File(path, "r") as f:  # the shapes h5py shows for the real file
        assert f["images"].shape == (2, 3, 640, 480) and f["depths"].shape == (2, 640, 480)
    got = list(iter_labeled_mat(path))
    assert [g[0] for g in got] == [0, 1]
    for (_, rgb, depth, raw_depth), (rgb0, depth0), r0 in zip(got, frames, raw, strict=True):
        assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8
        assert (rgb[:59, :159] == 250).all() and rgb[100:, 200:].max() < 60  # bright top-left
        assert depth.shape == (480, 640) and depth.dtype == np.float32
        assert depth[0, 639] > depth[0, 0] and depth[479, 639] > depth[0, 639]
        np.testing.assert_array_equal(rgb, rgb0)
        np.testing.assert_array_equal(depth, depth0)
        np.testing.assert_array_equal(raw_depth, r0)
    assert read_mat_scenes(path) == ["a_1", "b_2"]


def test_h5_folder_in_the_published_layout(tmp_path):
    rng = np.random.default_rng(2)
    root = tmp_path / "nyudepthv2"
    rgb, depth = _frame(rng, 480, 640)
    write_h5(root / "train" / "basement_0001a" / "00001.h5", rgb, depth)
    write_h5(root / "val" / "official" / "00002.h5", *_frame(rng, 48, 64))
    with h5py.File(root / "train" / "basement_0001a" / "00001.h5", "r") as f:
        assert f["rgb"].shape == (3, 480, 640) and f["depth"].shape == (480, 640)
    got = list(iter_h5_folder(root))
    assert [(g[0], g[1]) for g in got] == [
        ("train/basement_0001a/00001", "train"),
        ("val/official/00002", "val"),
    ]
    assert got[0][2].shape == (480, 640, 3) and (got[0][2][:59, :159] == 250).all()
    np.testing.assert_array_equal(got[0][3], depth)
    assert got[1][2].shape == (48, 64, 3)


def test_millimetres_all_zero_and_bad_layouts_are_refused_by_name(tmp_path):
    rng = np.random.default_rng(3)
    rgb, depth = _frame(rng, 24, 32)
    mm = write_h5(tmp_path / "mm" / "train" / "s" / "1.h5", rgb, depth * 1000)
    with pytest.raises(FrameError, match="looks like millimetres") as err:
        list(iter_h5_folder(tmp_path / "mm"))
    assert str(mm) in str(err.value)
    mat = write_labeled_mat(tmp_path / "mm.mat", [rgb], [depth * 1000])
    with pytest.raises(FrameError, match=r"mm\.mat: depths\[0\]: median .* looks like millimetres"):
        list(iter_labeled_mat(mat))
    zero = write_h5(tmp_path / "zero" / "1.h5", rgb, np.zeros_like(depth))
    with pytest.raises(FrameError, match="all zero"):
        list(iter_h5_folder(zero.parent))
    nokey = tmp_path / "nokey" / "1.h5"
    nokey.parent.mkdir()
    with h5py.File(nokey, "w") as f:
        f.create_dataset("rgb", data=rgb.transpose(2, 0, 1))
    with pytest.raises(FrameError, match="dataset 'depth' is missing") as err:
        list(iter_h5_folder(nokey.parent))
    assert "1.h5" in str(err.value)
    wrong = tmp_path / "wrong.mat"
    with h5py.File(wrong, "w") as f:
        f.create_dataset("images", data=np.stack([rgb]))  # (N, H, W, 3): not MATLAB's layout
        f.create_dataset("depths", data=np.stack([depth]))
    with pytest.raises(FrameError, match=r"wrong\.mat: 'images' has shape \(1, 24, 32, 3\)"):
        list(iter_labeled_mat(wrong))


def test_rescale_depth_gives_the_target_median():
    rng = np.random.default_rng(4)
    depth = rng.uniform(1.0, 8.0, (30, 40)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.3] = 0.0
    scaled, factor = rescale_depth(depth, 1.0)
    assert np.median(scaled[scaled > 0]) == pytest.approx(1.0, rel=1e-6)
    np.testing.assert_array_equal(scaled == 0, depth == 0)
    np.testing.assert_allclose(scaled, depth * factor, rtol=1e-6)
    with pytest.raises(ValueError, match="no valid pixel"):
        rescale_depth(np.zeros((4, 4), np.float32))


def test_import_writes_a_valid_dataset_split_by_scene(small_mat, tmp_path):
    cfg = NYUv2Config(split="fraction", val_fraction=0.5, seed=3)
    splits = {hashed_split(s, 3, 0.5) for s in SCENES}
    assert splits == {"train", "val"}, "seed chosen so both splits occur"
    out = tmp_path / "ds"
    assert import_nyuv2(small_mat, out, cfg) == len(SCENES)
    meta = read_dataset_meta(out)
    assert meta["domain"] == "nyuv2" and meta["licence"] == "NYU Depth v2 (see its terms)"
    frames = list(iter_frames(out))
    assert len(frames) == len(SCENES)
    by_scene: dict[str, set[str]] = {}
    for fr, scene in zip(frames, SCENES, strict=True):
        assert fr.record.domain == "nyuv2" and fr.record.scene == scene
        by_scene.setdefault(scene, set()).add(fr.record.split)
        assert fr.camera.intrinsics.fx == pytest.approx(NYU_INTRINSICS.fx * 0.1)
        assert fr.camera.intrinsics.cx == pytest.approx((NYU_INTRINSICS.cx + 0.5) * 0.1 - 0.5)
        np.testing.assert_array_equal(fr.camera.T_world_cam, np.eye(4))
        assert fr.camera.depth_scale == 1e-4
        assert np.median(fr.depth_gt[fr.depth_gt > 0]) == pytest.approx(1.0, abs=2e-4)
        assert fr.camera.sensor["depth_rescale_factor"] == pytest.approx(1.0 / 2.5, rel=0.1)
        raw = fr.depth_raw > 0
        assert 0.2 < raw.mean() < 1.0
        np.testing.assert_array_equal(fr.depth_raw[raw], fr.depth_gt[raw])
        assert (fr.rgb[:5, :15] == 250).all()
    assert all(len(s) == 1 for s in by_scene.values())  # no scene in both splits
    assert {fr.record.split for fr in frames} == {"train", "val"}


def test_rerun_resumes_without_duplicates_and_reproduces(small_mat, tmp_path):
    out = tmp_path / "ds"
    cfg = NYUv2Config(max_frames=2)
    assert import_nyuv2(small_mat, out, cfg) == 2
    first = {f.record.id: f.depth_raw for f in iter_frames(out)}
    assert import_nyuv2(small_mat, out, NYUv2Config()) == len(SCENES) - 2
    assert import_nyuv2(small_mat, out, NYUv2Config()) == 0
    records = read_manifest(out)  # raises on a duplicate id
    assert len(records) == len(SCENES)
    again = tmp_path / "again"
    import_nyuv2(small_mat, again, NYUv2Config())
    for fa, fb in zip(iter_frames(out), iter_frames(again), strict=True):
        np.testing.assert_array_equal(fa.depth_raw, fb.depth_raw)
        if fa.record.id in first:
            np.testing.assert_array_equal(fa.depth_raw, first[fa.record.id])
    with pytest.raises(FrameError, match="another config"):
        import_nyuv2(small_mat, out, NYUv2Config(seed=1))


def test_streamed_samples_equal_what_is_written_and_far_pixels_are_counted(tmp_path):
    rng = np.random.default_rng(5)
    rgb, depth = _frame(rng, 24, 32, median_m=1.0)
    depth[:4, :4] = 9.0  # beyond 6.5535 m at 0.1 mm units
    root = tmp_path / "nyudepthv2"
    write_h5(root / "train" / "living_room_0001" / "00001.h5", rgb, depth)
    write_h5(root / "val" / "official" / "00001.h5", *_frame(rng, 24, 32, median_m=1.0))
    cfg = NYUv2Config(target_median_m=0.0, sparsify=SparsifyConfig(kind="uniform"))
    out = tmp_path / "ds"
    assert import_nyuv2(root, out, cfg) == 2
    samples = list(iter_nyuv2_samples(root, cfg))
    frames = list(iter_frames(out))
    assert [s.split for s in samples] == ["train", "val"]
    assert [s.scene for s in samples] == ["living_room_0001", "official"]
    for s, fr in zip(samples, frames, strict=True):
        assert s.id == fr.record.id and s.split == fr.record.split
        np.testing.assert_array_equal(s.rgb, fr.rgb)
        np.testing.assert_array_equal(s.depth_gt, fr.depth_gt)
        np.testing.assert_array_equal(s.depth_raw, fr.depth_raw)
    assert frames[0].camera.sensor[BEYOND_FORMAT_KEY] == 16
    assert not frames[0].depth_gt[:4, :4].any() and not frames[0].depth_raw[:4, :4].any()
    assert frames[1].camera.sensor[BEYOND_FORMAT_KEY] == 0


def test_crop_and_resize_move_the_intrinsics(small_mat):
    cfg = NYUv2Config(crop=(4, 8, 60, 44), resize=(28, 18), max_frames=1)
    (s,) = iter_nyuv2_samples(small_mat, cfg)
    assert s.rgb.shape == (18, 28, 3) and s.depth_gt.shape == (18, 28)
    base = NYU_INTRINSICS.resized(64, 48)
    intr = s.camera.intrinsics
    assert (intr.width, intr.height) == (28, 18)
    assert intr.fx == pytest.approx(base.fx * 0.5)
    assert intr.cx == pytest.approx((base.cx - 4 + 0.5) * 0.5 - 0.5)
    assert intr.cy == pytest.approx((base.cy - 8 + 0.5) * 0.5 - 0.5)


def test_cli_imports_and_reports_errors(small_mat, tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="realdata")
    add_parser(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "cli"
    args = parser.parse_args(["nyuv2", str(small_mat), "--out", str(out), "--set", "max_frames=2"])
    assert args.func(args) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("realdata nyuv2: wrote 2 new frames") and "\n" not in line
    assert json.loads((out / "dataset.json").read_text())["generator"]["config"]["max_frames"] == 2
    bad = parser.parse_args(["nyuv2", str(small_mat), "--out", str(out), "--set", "sed=1"])
    assert bad.func(bad) == 2
    assert capsys.readouterr().err.startswith("realdata nyuv2: ")
    rng = np.random.default_rng(6)
    rgb, depth = _frame(rng, 24, 32)
    mm = write_labeled_mat(tmp_path / "mm.mat", [rgb], [depth * 1000])
    args = parser.parse_args(["nyuv2", str(mm), "--out", str(tmp_path / "mm_ds")])
    assert args.func(args) == 2
    assert "looks like millimetres" in capsys.readouterr().err
