"""TSDF fusion ground truth: fidelity on exactly known geometry, pixel-centre convention, holes,
confidence, and ``fuse_dataset`` on a frame-format dataset (real Open3D, data made here)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import open3d as o3d
import open3d.core as o3c
import pytest

from realdata.camera import CameraInfo, Intrinsics, look_at, pixel_rays
from realdata.config import ConfigError, load_config
from realdata.frames import (
    SYNTHETIC_DEPTH_SCALE,
    DatasetWriter,
    iter_frames,
    quantize_depth,
    read_dataset_meta,
    write_frame_files,
    write_scene_json,
)
from realdata.fusion import (
    FusionConfig,
    FusionError,
    add_parser,
    fuse_dataset,
    fuse_views,
    render_view,
    voxel_linear_indices,
)

INTR = Intrinsics(fx=200.0, fy=200.0, cx=79.5, cy=59.5, width=160, height=120)
TARGET = np.array([0.0, 0.0, 0.05])
# Four views at about 0.88 m, 59 degrees above a 2 x 2 m table: they see its middle only.
POSES = [
    look_at(np.array([0.45 * np.cos(a), 0.45 * np.sin(a), 0.75]), TARGET)
    for a in np.deg2rad([0.0, 70.0, 150.0, 250.0])
]


def _box_scene() -> o3d.t.geometry.RaycastingScene:
    """A 0.2 x 0.15 x 0.1 m box standing on the 2 x 2 m top face (z = 0) of a table slab."""
    box = o3d.t.geometry.TriangleMesh.create_box(0.2, 0.15, 0.1)
    box.translate(o3c.Tensor([-0.1, -0.075, 0.0]))
    table = o3d.t.geometry.TriangleMesh.create_box(2.0, 2.0, 0.02)
    table.translate(o3c.Tensor([-1.0, -1.0, -0.02]))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(box)
    scene.add_triangles(table)
    return scene


def _true_depth(scene, intr: Intrinsics, T: np.ndarray) -> np.ndarray:
    """(H, W) float32 exact z-depth of ``scene`` through the project's pixel centres."""
    dirs = pixel_rays(intr).reshape(-1, 3) @ T[:3, :3].T  # camera z = 1: t is the z depth
    rays = np.concatenate([np.broadcast_to(T[:3, 3], dirs.shape), dirs], 1).astype(np.float32)
    t = scene.cast_rays(o3c.Tensor(rays))["t_hit"].numpy().reshape(intr.height, intr.width)
    return np.where(np.isfinite(t), t, 0.0).astype(np.float32)


def _plane_depth(intr: Intrinsics, T: np.ndarray, n: np.ndarray, d: float) -> np.ndarray:
    """(H, W) float32 analytic z-depth of the world plane ``n . X = d`` (0 where behind)."""
    dirs = pixel_rays(intr) @ T[:3, :3].T
    z = (d - n @ T[:3, 3]) / (dirs @ n)
    return np.where(z > 0, z, 0.0).astype(np.float32)


def _visible_count(pts: np.ndarray, views: list) -> np.ndarray:
    """(N,) number of views whose frustum holds each world point unoccluded (1 cm margin)."""
    count = np.zeros(len(pts), int)
    for depth, _, intr, T in views:
        pc = (pts - T[:3, 3]) @ T[:3, :3]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.rint(intr.fx * pc[:, 0] / pc[:, 2] + intr.cx)
            v = np.rint(intr.fy * pc[:, 1] / pc[:, 2] + intr.cy)
        inside = (pc[:, 2] > 0) & (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)
        z = np.zeros(len(pts))
        z[inside] = depth[v[inside].astype(int), u[inside].astype(int)]
        count += inside & (z > 0) & (z > pc[:, 2] - 0.01)
    return count


@pytest.fixture(scope="module")
def box_views():
    scene = _box_scene()
    return scene, [(_true_depth(scene, INTR, T), None, INTR, T) for T in POSES]


@pytest.fixture(scope="module")
def box_fused(box_views):
    return fuse_views(box_views[1], FusionConfig(voxel_m=0.004))


def test_box_on_plane_reprojects_within_2mm(box_fused, box_views):
    maes = []
    for depth, _, intr, T in box_views[1]:
        fused, confidence = render_view(box_fused, intr, T)
        both = (fused > 0) & (depth > 0)
        assert both.sum() > 0.98 * (depth > 0).sum()  # the fusion covers what was seen
        assert not np.any(fused[depth == 0])  # nothing where there is no surface
        assert np.all((confidence > 0) == (fused > 0))
        maes.append(float(np.abs(fused - depth)[both].mean()))
    # Measured: 0.47-0.52 mm per view at 4 mm voxels (160x120, 0.88 m).
    assert max(maes) <= 0.002, maes


def test_unobserved_surface_is_a_hole_and_confidence_counts_views(box_fused, box_views):
    scene, views = box_views
    wide = Intrinsics(fx=50.0, fy=50.0, cx=79.5, cy=59.5, width=160, height=120)
    T = look_at(np.array([0.0, -0.2, 1.2]), np.zeros(3))  # sees the whole table
    truth = _true_depth(scene, wide, T)
    fused, confidence = render_view(box_fused, wide, T)
    pts = (pixel_rays(wide) * truth[..., None]).reshape(-1, 3) @ T[:3, :3].T + T[:3, 3]
    count = _visible_count(pts, views).reshape(truth.shape)
    surface = truth > 0
    unseen = surface & (count == 0)
    assert unseen.sum() > 2000
    assert (fused[unseen] > 0).mean() < 0.02  # measured: 0.0
    assert (fused[surface & (count >= 2)] > 0).mean() > 0.95
    conf = {k: confidence[surface & (count == k) & (fused > 0)].mean() for k in (1, 2, 4)}
    # Measured: 1.01, 2.01, 3.95: the weight is the number of views that saw the surface.
    assert conf[1] < conf[2] < conf[4]
    assert conf[4] > 3.5 and conf[1] < 1.5


@pytest.mark.parametrize("z_plane", [1.0, 1.0021])
def test_fronto_parallel_plane_reprojects_to_its_depth(z_plane):
    """No depth bias: the plane z = z_plane comes back at z_plane +- 0.5 mm everywhere."""
    n = np.array([0.0, 0.0, 1.0])
    poses = [np.eye(4) for _ in range(3)]
    for T, (dx, dy) in zip(poses, [(0.0, 0.0), (0.03, 0.0), (0.0, 0.03)], strict=True):
        T[:3, 3] = (dx, dy, 0.0)
    views = [(_plane_depth(INTR, T, n, z_plane), None, INTR, T) for T in poses]
    fused_scene = fuse_views(views, FusionConfig(voxel_m=0.004))
    fused, _ = render_view(fused_scene, INTR, poses[0])
    assert (fused > 0).mean() > 0.97
    err = np.abs(fused[fused > 0] - z_plane)
    assert err.max() <= 0.0005, err.max()


def test_slanted_plane_has_no_half_pixel_shift():
    """z = 1 + 0.6 x + 0.4 y: a half-pixel shift in u and v adds 1.5 + 1.0 mm here."""
    n = np.array([-0.6, -0.4, 1.0])
    poses = [np.eye(4) for _ in range(3)]
    for T, (dx, dy) in zip(poses, [(0.0, 0.0), (0.04, 0.0), (0.0, 0.04)], strict=True):
        T[:3, 3] = (dx, dy, 0.0)
    views = [(_plane_depth(INTR, T, n, 1.0), None, INTR, T) for T in poses]
    fused_scene = fuse_views(views, FusionConfig(voxel_m=0.004))
    a = np.deg2rad(1.5)  # an unseen pose: turned 1.5 degrees about y, moved 2 cm
    T_new = np.eye(4)
    T_new[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    T_new[:3, 3] = (0.02, 0.02, 0.0)
    for T in (poses[0], T_new):
        truth = _plane_depth(INTR, T, n, 1.0)
        fused, _ = render_view(fused_scene, INTR, T)
        ok = fused > 0
        assert ok.mean() > 0.9
        err = fused[ok] - truth[ok]
        # Measured: mean +0.05 mm, MAE 0.39 / 0.51 mm (the voxels read their nearest pixel);
        # integrating with Open3D's own pixel centres (no +0.5 on cx, cy) gives -2.7 mm.
        assert abs(err.mean()) < 0.0002, err.mean()
        assert np.abs(err).mean() < 0.0008


def test_voxel_lookup_matches_open3d_layout(box_fused):
    coords, index = box_fused.vbg.voxel_coordinates_and_flattened_indices()
    coords, index = coords.numpy(), index.numpy()
    pick = np.random.default_rng(0).choice(len(index), 500, replace=False)
    # Points up to 0.4 voxel off the voxel still find it.
    jitter = np.random.default_rng(1).uniform(-0.4, 0.4, (500, 3)) * box_fused.cfg.voxel_m
    mine, found = voxel_linear_indices(box_fused, coords[pick] + jitter)
    assert found.all()
    np.testing.assert_array_equal(mine, index[pick])


def test_no_valid_depth_raises_fusion_error():
    empty = np.zeros((INTR.height, INTR.width), np.float32)
    with pytest.raises(FusionError, match="no view has valid depth"):
        fuse_views([(empty, None, INTR, np.eye(4))])
    with pytest.raises(ValueError, match="depth shape"):
        fuse_views([(np.ones((10, 10), np.float32), None, INTR, np.eye(4))])


def _write_scene(root, scene: str, views, rng, broken: bool = False, real: bool = False) -> list:
    """Frames of the views: depth_gt = truth (empty for ``real``), depth_raw = noisy truth
    with 5% dropouts (all 0 when ``broken``); ``real``: 1 mm depth units, domain real."""
    records = []
    scale = 0.001 if real else SYNTHETIC_DEPTH_SCALE
    for i, (truth, _, intr, T) in enumerate(views):
        gt = np.zeros_like(truth) if real else quantize_depth(truth, scale)
        noisy = np.where(truth > 0, truth + rng.normal(0, 0.001, truth.shape), 0.0)
        noisy[rng.uniform(size=truth.shape) < 0.05] = 0.0  # dropouts
        raw = np.zeros_like(gt) if broken else quantize_depth(noisy, scale)
        rgb = rng.integers(0, 256, (intr.height, intr.width, 3), dtype=np.uint8)
        camera = CameraInfo(intr, T, scale, {"model": "test"})
        records.append(
            write_frame_files(
                root,
                scene=scene,
                view=f"view_{i}",
                split="train",
                domain="real" if real else "synthetic",
                rgb=rgb,
                depth_raw=raw,
                depth_gt=gt,
                camera=camera,
            )
        )
    write_scene_json(root, scene, {"scene_id": scene})
    return records


def test_fuse_dataset_writes_truth_fused_gt_mesh_and_resumes(tmp_path, box_views, capsys):
    src, out = tmp_path / "src", tmp_path / "out"
    rng = np.random.default_rng(0)
    writer = DatasetWriter(src, name="toy", domain="synthetic")
    writer.add(_write_scene(src, "scene_a", box_views[1], rng))
    writer.add(_write_scene(src, "scene_bad", box_views[1][:2], rng, broken=True))

    summary = fuse_dataset(src, out, FusionConfig(voxel_m=0.004))
    assert summary["fused"] == 1 and summary["skipped"] == 0
    assert [f["scene"] for f in summary["failed"]] == ["scene_bad"]
    assert "scene_bad failed" in capsys.readouterr().err
    stats = summary["per_scene"]["scene_a"]
    # Measured: fused MAE 0.69 mm against the truth, holes 0.025; noisy input 0.80 mm, 0.05.
    assert stats["fused_vs_true"]["mae_m"] < 0.002
    assert stats["fused_vs_true"]["hole_rate"] < 0.05
    assert stats["raw_vs_true"]["hole_rate"] > 0.04
    assert read_dataset_meta(out)["domain"] == "synthetic"
    assert (out / "scenes" / "scene_a" / "scene.json").is_file()
    mesh = o3d.io.read_triangle_mesh(str(out / "scenes" / "scene_a" / "fused.ply"))
    assert len(mesh.triangles) == stats["triangles"] > 0

    src_frames = {f.record.id: f for f in iter_frames(src)}
    out_frames = list(iter_frames(out, extras=("depth_true", "confidence")))
    assert len(out_frames) == 4
    for f in out_frames:
        s = src_frames[f.record.id]
        np.testing.assert_array_equal(f.extras["depth_true"], s.depth_gt)  # the truth, kept
        np.testing.assert_array_equal(f.depth_raw, s.depth_raw)
        np.testing.assert_array_equal(f.rgb, s.rgb)
        assert not np.array_equal(f.depth_gt, s.depth_gt)  # depth_gt is the fusion now
        both = (f.depth_gt > 0) & (s.depth_gt > 0)
        assert np.abs(f.depth_gt - s.depth_gt)[both].mean() < 0.002
        assert np.all((f.extras["confidence"] > 0) == (f.depth_gt > 0))
        assert f.camera.sensor["depth_gt_source"] == "tsdf_fusion"
        np.testing.assert_array_equal(f.camera.T_world_cam, s.camera.T_world_cam)

    again = fuse_dataset(src, out, FusionConfig(voxel_m=0.004))
    assert again["skipped"] == 1 and again["fused"] == 0 and again["frames_written"] == 0
    assert [f["scene"] for f in again["failed"]] == ["scene_bad"]  # retried, fails again


def test_cli_on_a_real_capture_and_bad_config(tmp_path, box_views, capsys):
    src = tmp_path / "src"
    DatasetWriter(src, name="toy", domain="real").add(
        _write_scene(src, "scene_a", box_views[1][:2], np.random.default_rng(1), real=True)
    )
    parser = argparse.ArgumentParser(prog="realdata")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args_bad = parser.parse_args(["fuse", str(src), "--out", str(tmp_path / "o"), "--set", "vox=1"])
    assert args_bad.func(args_bad) == 2
    assert "realdata fuse:" in capsys.readouterr().err
    args = parser.parse_args(
        ["fuse", str(src), "--out", str(tmp_path / "o"), "--set", "voxel_m=0.008"]
    )
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["fused"] == 1 and "fused_vs_true" not in summary["per_scene"]["scene_a"]
    assert read_dataset_meta(tmp_path / "o")["domain"] == "real"
    for f in iter_frames(tmp_path / "o"):
        assert "depth_true" not in f.record.paths  # an empty depth_gt is no truth
        assert f.record.domain == "real" and f.camera.depth_scale == SYNTHETIC_DEPTH_SCALE
        assert (f.depth_gt > 0).mean() > 0.8  # measured: 0.87 (2 views, 8 mm voxels)
    with pytest.raises(ConfigError, match="voxel_m"):
        load_config(FusionConfig, None, ["voxel_m=-1"])
