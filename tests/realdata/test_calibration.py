"""Rig calibration with an AprilTag board: real OpenCV on board images rendered by the test.

The board is rendered into virtual 640x480 pinhole cameras of known pose by warping its
printable image with the exact plane homography ``K [r1 r2 t]`` (4x supersampled, then
area-averaged, blurred and noised), so every recovered pose has a known truth.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from realdata.calibration import (
    CAPTION_STRIP_M,
    INCH_M,
    PAGE_MARGIN_M,
    BoardConfig,
    CalibrationError,
    add_parsers,
    board_image,
    calibrate_rig,
    depth_check,
    detect_board,
    detect_tags,
    load_board,
    make_board_pose,
    write_board,
)
from realdata.camera import Intrinsics, look_at
from realdata.config import ConfigError
from realdata.frames import iter_frames

ROOT = Path(__file__).resolve().parents[2]
BOARD_YAML = ROOT / "configs" / "boards" / "apriltag_36h11_4x3.yaml"
CFG = BoardConfig()
INTR = Intrinsics(fx=600.0, fy=600.0, cx=319.5, cy=239.5, width=640, height=480)
# Source image of the board for rendering: 4000 px/m = 200 px tags, 50 px gaps, 40 px margin.
PX_PER_M = 4000.0
# (distance m, azimuth deg, elevation deg) of each camera, looking at the board's centre.
CAMERAS = {
    "cam0": (0.6, 0.0, 5.0),
    "cam1": (0.8, 35.0, 10.0),
    "cam2": (0.9, -30.0, 25.0),
    "cam3": (1.0, 10.0, -40.0),
}


def camera_pose(dist: float, az_deg: float, el_deg: float) -> np.ndarray:
    """(4, 4) T_world_cam (world = board frame) of a camera in front of the board (z < 0)."""
    centre = np.array([CFG.size_m[0] / 2, CFG.size_m[1] / 2, 0.0])
    a, e = np.radians(az_deg), np.radians(el_deg)
    direction = np.array([np.sin(a) * np.cos(e), -np.sin(e), -np.cos(a) * np.cos(e)])
    return look_at(centre + dist * direction, centre, up=(0.0, -1.0, 0.0))


def render_board(
    T_cam_board: np.ndarray, seed: int, blur: float = 0.8, noise: float = 3.0
) -> np.ndarray:
    """(480, 640) uint8 image of the board seen by INTR at T_cam_board, grey background."""
    board = board_image(CFG, PX_PER_M, caption=False)
    m = round(PAGE_MARGIN_M * PX_PER_M)
    # Board-image pixel (integer = pixel centre) -> board plane metres (origin at pixel edge m).
    S = np.array(
        [
            [1 / PX_PER_M, 0, (0.5 - m) / PX_PER_M],
            [0, 1 / PX_PER_M, (0.5 - m) / PX_PER_M],
            [0, 0, 1],
        ]
    )
    ss = 4
    big = INTR.resized(INTR.width * ss, INTR.height * ss)
    H = big.K @ np.column_stack([T_cam_board[:3, 0], T_cam_board[:3, 1], T_cam_board[:3, 3]]) @ S
    img = cv2.warpPerspective(
        board, H, (big.width, big.height), flags=cv2.INTER_LINEAR, borderValue=128
    )
    img = cv2.resize(img, (INTR.width, INTR.height), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img.astype(np.float64), (0, 0), blur)
    img += np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def plane_depth(T_cam_board: np.ndarray) -> np.ndarray:
    """(480, 640) float64 z-depth (m) of the board's plane z = 0 seen at T_cam_board."""
    n, t = T_cam_board[:3, 2], T_cam_board[:3, 3]
    u, v = np.meshgrid(np.arange(INTR.width), np.arange(INTR.height))
    rays = np.stack([(u - INTR.cx) / INTR.fx, (v - INTR.cy) / INTR.fy, np.ones(u.shape)], -1)
    return (n @ t) / (rays @ n)


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(translation error in mm, rotation error in degrees) between two 4x4 poses."""
    dt = 1000 * np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])
    R = T_est[:3, :3].T @ T_true[:3, :3]
    return dt, float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


@pytest.fixture(scope="module")
def rig() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """camera -> (true T_world_cam, rendered image)."""
    out = {}
    for k, (name, spec) in enumerate(CAMERAS.items()):
        T_world_cam = camera_pose(*spec)
        out[name] = (T_world_cam, render_board(np.linalg.inv(T_world_cam), seed=k))
    return out


def test_rig_poses_within_2mm_and_0_2_degrees(rig):
    images = {name: img for name, (_, img) in rig.items()}
    poses = calibrate_rig(images, dict.fromkeys(rig, INTR), CFG)
    assert sorted(poses) == sorted(rig)
    for name, (T_true, _) in rig.items():
        dt, dr = pose_error(poses[name], T_true)
        print(f"{name}: {dt:.3f} mm {dr:.4f} deg")
        assert dt < 2.0 and dr < 0.2, f"{name}: {dt:.3f} mm, {dr:.4f} deg"
        # The board frame's z points into the board: cameras facing its printed side are at z < 0.
        assert poses[name][2, 3] < -0.3


def test_detect_board_reports_tags_and_centres(rig):
    T_true, img = rig["cam1"]
    pose = detect_board(img, INTR, CFG)
    assert pose.ids == tuple(range(12)) and pose.n_corners == 48
    assert pose.reprojection_rms_px < 0.3
    truth = make_board_pose(np.linalg.inv(T_true), CFG, INTR)
    assert np.abs(pose.centres_px - truth.centres_px).max() < 0.3
    assert np.abs(pose.centres_cam - truth.centres_cam).max() < 0.002
    np.testing.assert_allclose(pose.T_board_cam, np.linalg.inv(pose.T_cam_board), atol=1e-12)


def test_apriltag_corner_method_has_the_half_pixel_shift_removed(rig):
    T_true, img = rig["cam0"]
    pose = detect_board(img, INTR, CFG, corners="apriltag")
    assert pose is not None and pose.reprojection_rms_px < 0.6
    dt, dr = pose_error(pose.T_board_cam, T_true)
    assert dt < 5.0 and dr < 0.5


def test_camera_without_board_is_named(rig):
    images = {name: img for name, (_, img) in rig.items()}
    rng = np.random.default_rng(9)
    images["cam_away"] = rng.integers(100, 156, (480, 640)).astype(np.uint8)
    with pytest.raises(CalibrationError, match="cam_away"):
        calibrate_rig(images, dict.fromkeys(images, INTR), CFG)


def test_depth_check_recovers_scale_and_bias_with_holes(rig):
    T_true, _ = rig["cam2"]
    T_cam_board = np.linalg.inv(T_true)
    pose = make_board_pose(T_cam_board, CFG, INTR)
    depth = 1.02 * plane_depth(T_cam_board) + 0.004
    rng = np.random.default_rng(3)
    depth[rng.random(depth.shape) < 0.3] = 0.0  # scattered holes
    u, v = np.round(pose.centres_px[5]).astype(int)
    depth[v - 4 : v + 5, u - 4 : u + 5] = 0.0  # no valid depth at tag 5's centre
    res = depth_check(depth, pose, INTR)
    assert res["fit"] == "scale_and_bias" and res["n"] == 11
    assert res["scale"] == pytest.approx(1.02, abs=2e-3)
    assert res["bias_m"] == pytest.approx(0.004, abs=1.5e-3)
    assert res["residual_rms_m"] < 2e-4


def test_depth_check_fits_bias_only_on_a_fronto_parallel_board():
    T_cam_board = np.linalg.inv(camera_pose(0.7, 0.0, 0.0))
    pose = make_board_pose(T_cam_board, CFG, INTR)
    depth = plane_depth(T_cam_board) - 0.003
    res = depth_check(depth, pose, INTR)
    assert res["fit"] == "bias_only" and "bias only" in res["note"]
    assert res["scale"] == 1.0 and res["n"] == 12
    assert res["bias_m"] == pytest.approx(-0.003, abs=1e-4)
    empty = depth_check(np.zeros_like(depth), pose, INTR)
    assert empty["n"] == 0 and empty["fit"] == "none"


def test_board_yaml_loads_and_unknown_key_names_file(tmp_path):
    assert load_board(BOARD_YAML) == BoardConfig()
    bad = tmp_path / "bad_board.yaml"
    bad.write_text(BOARD_YAML.read_text() + "tag_sise_m: 0.04\n")
    with pytest.raises(ConfigError, match=r"bad_board\.yaml.*unknown key 'tag_sise_m'"):
        load_board(bad)
    wrong = tmp_path / "wrong_dict.yaml"
    wrong.write_text("dictionary: DICT_NOPE\n")
    with pytest.raises(ConfigError, match=r"wrong_dict\.yaml.*DICT_NOPE"):
        load_board(wrong)


def test_write_board_png_and_pdf_at_physical_scale(tmp_path):
    dpi = 100.0
    ppm = dpi / INCH_M
    png = write_board(CFG, tmp_path / "board.png", dpi=dpi)
    with Image.open(png) as im:
        w, h = im.size
        assert im.info["dpi"] == pytest.approx((dpi, dpi), abs=0.01)
        page = np.asarray(im.convert("L"))
    width_m = CFG.size_m[0] + 2 * PAGE_MARGIN_M
    height_m = CFG.size_m[1] + 2 * PAGE_MARGIN_M + CAPTION_STRIP_M
    assert abs(w - width_m * ppm) <= 1.5 and abs(h - height_m * ppm) <= 1.5
    # The printed tags are where the board frame says: tag 0's outer corner at the margin.
    quads, ids = detect_tags(page, CFG)
    assert list(ids) == list(range(12))
    m = round(PAGE_MARGIN_M * ppm)
    np.testing.assert_allclose(quads[0][0], [m - 0.5, m - 0.5], atol=0.2)
    side = np.linalg.norm(quads[0][1] - quads[0][0])
    assert side == pytest.approx(CFG.tag_size_m * ppm, abs=1.0)

    pdf = write_board(CFG, tmp_path / "board.pdf", dpi=dpi)
    data = pdf.read_bytes()
    assert data.startswith(b"%PDF")
    box = re.search(rb"/MediaBox \[ *0 0 ([\d.]+) ([\d.]+) *\]", data)
    assert box is not None
    pts_per_m = 72 / INCH_M
    assert float(box.group(1)) == pytest.approx(width_m * pts_per_m, abs=1.5)
    assert float(box.group(2)) == pytest.approx(height_m * pts_per_m, abs=1.5)
    with pytest.raises(ValueError, match="svg"):
        write_board(CFG, tmp_path / "board.svg")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="realdata")
    add_parsers(p.add_subparsers(dest="command", required=True))
    return p


def _write_camera(folder: Path, image: np.ndarray, depth_units: np.ndarray | None) -> None:
    folder.mkdir(parents=True)
    cv2.imwrite(str(folder / "rgb.png"), cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
    meta = {**INTR.to_dict(), "depth_scale": 0.001}
    (folder / "intrinsics.json").write_text(json.dumps(meta))
    if depth_units is not None:
        cv2.imwrite(str(folder / "depth.png"), depth_units)


def test_cli_calibrate_writes_rig_json(rig, tmp_path, capsys):
    capture = tmp_path / "capture"
    for name, (T_true, img) in rig.items():
        depth = None
        if name in ("cam1", "cam3"):  # a sensor reading 3 mm too deep, in mm units, with holes
            z = plane_depth(np.linalg.inv(T_true)) + 0.003
            z[np.random.default_rng(1).random(z.shape) < 0.2] = 0.0
            depth = np.round(z / 0.001).astype(np.uint16)
        if name == "cam0":  # a depth image with no valid pixel
            depth = np.zeros((480, 640), np.uint16)
        _write_camera(capture / "scene_a" / name, img, depth)
    # A later scene where one camera does not see the board: not used unless asked for.
    _write_camera(capture / "scene_b" / "cam0", rig["cam0"][1], None)
    _write_camera(capture / "scene_b" / "cam9", np.full((480, 640), 128, np.uint8), None)

    out = tmp_path / "rig.json"
    argv = ["calibrate", str(capture), "--board", str(BOARD_YAML), "--out", str(out)]
    args = _parser().parse_args(argv)
    assert args.func(args) == 0
    assert "scene_a: 4 cameras" in capsys.readouterr().out
    result = json.loads(out.read_text())
    assert sorted(result) == sorted(rig)
    for name, (T_true, _) in rig.items():
        entry = result[name]
        dt, dr = pose_error(np.array(entry["T_world_cam"]), T_true)
        assert dt < 2.0 and dr < 0.2
        assert entry["tags_seen"] == list(range(12)) and entry["reprojection_rms_px"] < 0.3
        assert ("depth_check" in entry) == (name != "cam2")
    assert result["cam0"]["depth_check"]["fit"] == "none"
    assert result["cam0"]["depth_check"]["bias_m"] is None  # NaN is written as null
    for name in ("cam1", "cam3"):
        dc = result[name]["depth_check"]
        assert dc["fit"] == "scale_and_bias" and dc["n"] == 12
        # At the board's mean depth the fitted line reads the 3 mm offset back.
        z_mean = np.mean(make_board_pose(np.linalg.inv(rig[name][0]), CFG, INTR).centres_cam[:, 2])
        offset = dc["scale"] * z_mean + dc["bias_m"] - z_mean
        assert offset == pytest.approx(0.003, abs=1e-3)

    args = _parser().parse_args(argv + ["--scene", "scene_b"])
    assert args.func(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("realdata calibrate: ") and "cam9" in err

    (capture / "scene_a" / "cam2" / "intrinsics.json").unlink()
    args = _parser().parse_args(argv)
    assert args.func(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("realdata calibrate: ") and "cam2/intrinsics.json" in err


def test_cli_board_writes_png(tmp_path, capsys):
    out = tmp_path / "b.png"
    args = _parser().parse_args(["board", "--board", str(BOARD_YAML), "--out", str(out)])
    assert args.dpi == 300
    args.dpi = 50.0
    assert args.func(args) == 0
    assert out.is_file() and "4x3 DICT_APRILTAG_36h11" in capsys.readouterr().out
    args = _parser().parse_args(["board", "--board", str(tmp_path / "nope.yaml"), "--out", "x.png"])
    assert args.func(args) == 2
    assert "realdata board: " in capsys.readouterr().err


def test_capture_chain_calibrate_import_fuse_train_evaluate(rig, tmp_path, capsys):
    """One capture through every stage a user runs, by the command line; a broken input at
    each stage is reported with the stage's name and the file."""
    from model.cli import main as model_main
    from realdata.cli import main as realdata_main

    capture = tmp_path / "capture"
    cams = ("cam0", "cam1", "cam2")
    for s, scene in enumerate(("scene_a", "scene_b")):
        for k, name in enumerate(cams):
            T_true, img = rig[name]
            z = plane_depth(np.linalg.inv(T_true))
            rng = np.random.default_rng(10 * s + k)
            blob = cv2.GaussianBlur(rng.random(z.shape), (0, 0), 6) > 0.52  # sensor holes
            z[blob] = 0.0
            _write_camera(capture / scene / name, img, np.round(z / 0.001).astype(np.uint16))
    rig_json = capture / "rig.json"
    stages = {
        "calibrate": (realdata_main, ["calibrate", str(capture), "--board", str(BOARD_YAML),
                                      "--out", str(rig_json)]),
        "import": (realdata_main, ["import", str(capture), "--layout", "capture", "--out",
                                   str(tmp_path / "ds"), "--val-fraction", "0.5"]),
        "fuse": (realdata_main, ["fuse", str(tmp_path / "ds"), "--out", str(tmp_path / "fused")]),
        "train": (model_main, ["train", "--config", "configs/train/tiny.yaml", "--data",
                               str(tmp_path / "fused"), "--out", str(tmp_path / "run"), "--set",
                               "model.width=0.25", "optim.steps=2", "data.augment.crop_hw=[64,64]",
                               "--device", "cpu"]),
        "evaluate": (model_main, ["evaluate", "--checkpoint",
                                  str(tmp_path / "run/checkpoints/last.pt"), "--data",
                                  str(tmp_path / "fused"), "--out", str(tmp_path / "eval"),
                                  "--figures", "0", "--device", "cpu"]),
    }  # fmt: skip
    for stage, (main, argv) in stages.items():
        assert main(argv) == 0, f"stage {stage} failed: {capsys.readouterr().err[-2000:]}"
    capsys.readouterr()
    fused = list(iter_frames(tmp_path / "fused"))
    assert len(fused) == 6
    for f in fused:  # the fused plane fills each view's holes, within 3 mm
        filled = (f.depth_raw == 0) & (f.depth_gt > 0)
        T = np.linalg.inv(f.camera.T_world_cam)
        assert filled.sum() > 1000
        assert np.median(np.abs(f.depth_gt[filled] - plane_depth(T)[filled])) < 0.003
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert metrics["frames"] == 3 and "network" in metrics["methods"]

    # Each stage, given a broken input, names itself and the file (then the input is mended).
    broken = {
        "calibrate": (capture / "scene_a/cam1/intrinsics.json", b"{"),
        "import": (capture / "scene_b/cam2/depth.png", b"garbage"),
        "fuse": (tmp_path / "ds/dataset.json", b"[]"),
        "evaluate": (tmp_path / "run/checkpoints/last.pt", b"x"),
    }
    for stage, (path, junk) in broken.items():
        good = path.read_bytes()
        path.write_bytes(junk)
        main, argv = stages[stage]
        assert main(argv) != 0
        err = capsys.readouterr().err
        assert f" {stage}: " in err and path.name in err, (stage, err)
        path.write_bytes(good)
