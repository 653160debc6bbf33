"""``realdata board`` and ``realdata calibrate``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from realdata.calibration.board import CalibrationError, load_board, write_board
from realdata.calibration.detect import to_gray
from realdata.calibration.rig import depth_check, detect_rig
from realdata.camera import Intrinsics
from realdata.frames import FrameError, atomic_write_json, read_png


def _read_capture_camera(folder: Path) -> tuple[np.ndarray, Intrinsics, np.ndarray | None]:
    """One camera folder -> (gray image, intrinsics, depth in metres or None)."""
    intr_path = folder / "intrinsics.json"
    if not intr_path.is_file():
        raise FrameError(intr_path, "intrinsics file is missing")
    try:
        meta = json.loads(intr_path.read_text())
        intr = Intrinsics.from_dict(meta)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
        raise FrameError(intr_path, f"not valid intrinsics ({err!r})") from err
    rgb = read_png(folder / "rgb.png", "rgb")
    if rgb.shape[:2] != (intr.height, intr.width):
        raise FrameError(
            folder / "rgb.png",
            f"size {rgb.shape[1]}x{rgb.shape[0]} != intrinsics {intr.width}x{intr.height}",
        )
    if rgb.dtype != np.uint8:
        raise FrameError(folder / "rgb.png", f"expected uint8, got {rgb.dtype}")
    depth = None
    depth_path = folder / "depth.png"
    if depth_path.exists():
        units = read_png(depth_path, "depth")
        if units.dtype != np.uint16 or units.shape != (intr.height, intr.width):
            raise FrameError(
                depth_path,
                f"expected uint16 {intr.width}x{intr.height}, got {units.dtype} {units.shape}",
            )
        scale = meta.get("depth_scale")
        if isinstance(scale, bool) or not isinstance(scale, int | float) or not scale > 0:
            raise FrameError(intr_path, f"depth.png given but depth_scale is {scale!r}")
        depth = units.astype(np.float64) * float(scale)
    return to_gray(rgb), intr, depth


def cmd_board(args: argparse.Namespace) -> int:
    """Write a printable AprilTag board (PDF or PNG at true scale)."""
    try:
        cfg = load_board(args.board)
        path = write_board(cfg, args.out, dpi=args.dpi)
    except (ValueError, OSError) as err:
        print(f"realdata board: {err}", file=sys.stderr)
        return 2
    w, h = cfg.size_m
    print(
        f"wrote {path}: {cfg.cols}x{cfg.rows} {cfg.dictionary} tags of "
        f"{cfg.tag_size_m * 1000:g} mm, tag area {w * 1000:g} x {h * 1000:g} mm at {args.dpi:g} "
        "dpi; print at 100% and measure a tag"
    )
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Camera poses of a capture's rig from the board (world = board frame) -> rig.json."""
    prog = "realdata calibrate"
    try:
        cfg = load_board(args.board)
        capture = Path(args.capture)
        if not capture.is_dir():
            raise FrameError(capture, "capture folder not found")
        scenes = sorted(p for p in capture.iterdir() if p.is_dir())
        if args.scene is not None:
            scene = capture / args.scene
            if not scene.is_dir():
                raise FrameError(scene, "scene folder not found")
        elif scenes:
            scene = scenes[0]
        else:
            raise FrameError(capture, "no scene folders in the capture")
        cam_dirs = sorted(p for p in scene.iterdir() if p.is_dir())
        if not cam_dirs:
            raise FrameError(scene, "no camera folders in the scene")
        images, intrinsics, depths = {}, {}, {}
        for d in cam_dirs:
            images[d.name], intrinsics[d.name], depths[d.name] = _read_capture_camera(d)
        poses = detect_rig(images, intrinsics, cfg)
    except (ValueError, OSError, CalibrationError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    rig = {}
    for name, pose in poses.items():
        entry = {
            "T_world_cam": pose.T_board_cam.tolist(),
            "reprojection_rms_px": pose.reprojection_rms_px,
            "tags_seen": list(pose.ids),
        }
        if depths[name] is not None:
            check = depth_check(depths[name], pose, intrinsics[name])
            # JSON has no NaN: a check without any valid depth writes null.
            entry["depth_check"] = {
                k: None if isinstance(v, float) and not np.isfinite(v) else v
                for k, v in check.items()
            }
        rig[name] = entry
    try:
        atomic_write_json(args.out, rig)
    except OSError as err:
        print(f"{prog}: {args.out}: {err}", file=sys.stderr)
        return 2
    print(f"{scene}: {len(rig)} cameras -> {args.out}")
    for name, entry in rig.items():
        pos = np.array(entry["T_world_cam"])[:3, 3]
        line = (
            f"  {name}: {len(entry['tags_seen'])} tags, reprojection "
            f"{entry['reprojection_rms_px']:.2f} px, at ({pos[0]:+.3f}, {pos[1]:+.3f}, "
            f"{pos[2]:+.3f}) m"
        )
        dc = entry.get("depth_check")
        if dc is not None and dc["fit"] == "none":
            line += f", depth check: {dc['note']}"
        elif dc is not None:
            line += (
                f", depth bias {dc['bias_m'] * 1000:+.1f} mm scale {dc['scale']:.4f} "
                f"({dc['fit']}, {dc['n']} tags, rms {dc['residual_rms_m'] * 1000:.1f} mm)"
            )
        print(line)
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add the ``board`` and ``calibrate`` subcommands to a ``realdata`` subparsers object;
    each sets ``func`` (returns 0, or 2 with a message on stderr)."""
    board = sub.add_parser("board", help=cmd_board.__doc__.splitlines()[0])
    board.add_argument("--board", required=True, type=Path, help="board YAML")
    board.add_argument("--out", required=True, type=Path, help="board.pdf or board.png")
    board.add_argument("--dpi", type=float, default=300.0, help="pixels per inch (300)")
    board.set_defaults(func=cmd_board)

    cal = sub.add_parser("calibrate", help=cmd_calibrate.__doc__.splitlines()[0])
    cal.add_argument(
        "capture", type=Path, help="CAPTURE folder: <scene>/<camera>/{rgb.png, intrinsics.json}"
    )
    cal.add_argument("--board", required=True, type=Path, help="board YAML")
    cal.add_argument("--out", required=True, type=Path, help="rig.json to write")
    cal.add_argument("--scene", default=None, help="scene folder to use (default: first sorted)")
    cal.set_defaults(func=cmd_calibrate)
