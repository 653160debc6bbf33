"""The layouts: the project's capture layout, RealSense PNG dumps, ClearGrasp, RealSense bags."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import yaml

from realdata.camera import Intrinsics
from realdata.frames import (
    SYNTHETIC_DEPTH_SCALE,
    FrameError,
)
from realdata.importers.readers import (
    RawView,
    check_depth_units,
    depth_scale_of,
    intrinsics_from,
    pose_of,
    read_depth_png,
    read_exr_depth,
    read_json,
    read_rgb,
)


def iter_capture(src: Path) -> Iterator[RawView]:
    """The views of a capture-layout folder (see the module docstring)."""
    rig_path = src / "rig.json"
    rig = read_json(rig_path) if rig_path.exists() else {}
    scenes = sorted(p for p in src.iterdir() if p.is_dir())
    if not scenes:
        raise FrameError(src, "no scene folders (expected CAPTURE/<scene>/<camera>/...)")
    for scene in scenes:
        for cam in sorted(p for p in scene.iterdir() if p.is_dir()):
            ipath = cam / "intrinsics.json"
            if not ipath.exists():
                raise FrameError(ipath, "missing: every camera folder needs intrinsics.json")
            meta = read_json(ipath)
            if not isinstance(meta, dict) or "depth_scale" not in meta:
                raise FrameError(ipath, "no depth_scale (metres per uint16 unit, e.g. 0.001)")
            scale = depth_scale_of(meta, ipath)
            rgb = read_rgb(cam / "rgb.png")
            depth = read_depth_png(cam / "depth.png", scale)
            intr = intrinsics_from(meta, ipath, rgb.shape[1], rgb.shape[0])
            if depth.shape != rgb.shape[:2]:
                raise FrameError(
                    cam / "depth.png",
                    f"depth {depth.shape} and colour "
                    f"{rgb.shape[:2]} differ: register depth to colour first",
                )
            pose_path = cam / "pose.json"
            pose = read_json(pose_path) if pose_path.exists() else rig.get(cam.name)
            yield RawView(
                scene.name,
                cam.name,
                rgb,
                depth,
                None,
                intr,
                pose_of(pose, pose_path if pose_path.exists() else rig_path),
                scale,
                str(cam),
                extras=_material_mask(cam / "material.png", depth.shape),
            )


def _material_mask(path: Path, shape: tuple[int, int]) -> dict[str, np.ndarray] | None:
    """``{"material": ids}`` from an optional mask PNG (8/16-bit ids, 0 = unknown)."""
    if not path.exists():
        return None
    ids = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if ids is None or ids.ndim != 2 or ids.dtype not in (np.uint8, np.uint16):
        raise FrameError(path, "material mask must be a single-channel 8- or 16-bit PNG of ids")
    if ids.shape != shape:
        raise FrameError(path, f"material mask {ids.shape} does not match the depth {shape}")
    return {"material": ids.astype(np.uint16)}


_RS_PAIRS = (
    (re.compile(r"^color_(.+)\.png$"), "depth_{}.png"),
    (re.compile(r"^(.+)_Color\.png$"), "{}_Depth.png"),
)


def iter_realsense(src: Path) -> Iterator[RawView]:
    """The views of RealSense PNG dumps (see the module docstring)."""
    folders = (
        [src]
        if (src / "intrinsics.json").exists()
        else sorted(p for p in src.iterdir() if p.is_dir() and (p / "intrinsics.json").exists())
    )
    if not folders:
        raise FrameError(
            src / "intrinsics.json",
            "missing: a RealSense dump needs its "
            "intrinsics.json (rs2_intrinsics fields and depth_scale)",
        )
    for folder in folders:
        ipath = folder / "intrinsics.json"
        meta = read_json(ipath)
        if not isinstance(meta, dict) or "depth_scale" not in meta:
            raise FrameError(ipath, "no depth_scale (librealsense: depth_sensor.get_depth_scale())")
        colour_meta = meta.get("color", meta)
        scale = depth_scale_of(meta, ipath)
        pairs = []
        for p in sorted(folder.iterdir()):
            for pattern, depth_name in _RS_PAIRS:
                m = pattern.match(p.name)
                if m:
                    pairs.append((m.group(1), p, folder / depth_name.format(m.group(1))))
        if not pairs:
            raise FrameError(
                folder, "no color_<n>.png / depth_<n>.png (or *_Color.png / *_Depth.png) pairs"
            )
        for k, (_key, cpath, dpath) in enumerate(sorted(pairs, key=lambda t: _natural(t[0]))):
            rgb = read_rgb(cpath)
            depth = read_depth_png(dpath, scale)
            if depth.shape != rgb.shape[:2]:
                raise FrameError(
                    dpath,
                    f"depth {depth.shape} and colour {rgb.shape[:2]} "
                    "differ: export depth aligned to colour (rs.align)",
                )
            intr = intrinsics_from(colour_meta, ipath, rgb.shape[1], rgb.shape[0])
            yield RawView(
                folder.name, f"view_{k:04d}", rgb, depth, None, intr, np.eye(4), scale, str(cpath)
            )


def _natural(s: str) -> list:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s)]


def iter_cleargrasp(src: Path) -> Iterator[RawView]:
    """The views of ClearGrasp real test/val folders (see the module docstring)."""
    folders = sorted({p.parent for p in src.rglob("camera_intrinsics.yaml")})
    if not folders:
        raise FrameError(src, "no camera_intrinsics.yaml below it: not a ClearGrasp real set")
    for folder in folders:
        ipath = folder / "camera_intrinsics.yaml"
        meta = yaml.safe_load(ipath.read_text()) or {}
        scene = "_".join(folder.relative_to(src).parts) or folder.name
        for cpath in sorted(
            folder.glob("*-transparent-rgb-img.jpg"), key=lambda p: _natural(p.name)
        ):
            stem = cpath.name[: -len("-transparent-rgb-img.jpg")]
            rgb = read_rgb(cpath)
            raw = read_exr_depth(folder / f"{stem}-transparent-depth-img.exr")
            gt = read_exr_depth(folder / f"{stem}-opaque-depth-img.exr")
            for d, name in ((raw, "transparent"), (gt, "opaque")):
                check_depth_units(d, folder / f"{stem}-{name}-depth-img.exr")
                if d.shape != rgb.shape[:2]:
                    raise FrameError(
                        folder / f"{stem}-{name}-depth-img.exr",
                        f"depth {d.shape} and colour {rgb.shape[:2]} differ",
                    )
            intr = intrinsics_from(meta, ipath, rgb.shape[1], rgb.shape[0])
            yield RawView(
                scene,
                f"view_{stem}",
                rgb,
                raw,
                gt,
                intr,
                np.eye(4),
                SYNTHETIC_DEPTH_SCALE,
                str(cpath),
            )


def iter_bag(src: Path, every: int = 30) -> Iterator[RawView]:
    """Views of a RealSense ``.bag`` (needs ``pyrealsense2``: ``pip install '.[bag]'``)."""
    try:
        import pyrealsense2 as rs
    except ImportError as err:
        raise FrameError(
            src,
            "reading .bag needs pyrealsense2: pip install -e '.[bag]' "
            f"(not available on every platform): {err}",
        ) from err
    if not src.is_file():
        raise FrameError(src, "bag file missing")
    pipe, cfg = rs.pipeline(), rs.config()
    cfg.enable_device_from_file(str(src), repeat_playback=False)
    profile = pipe.start(cfg)
    profile.get_device().as_playback().set_real_time(False)
    # librealsense holds the scale as float32 (0.001 comes back as 0.0010000000475).
    scale = float(f"{profile.get_device().first_depth_sensor().get_depth_scale():.7g}")
    align = rs.align(rs.stream.color)
    k = 0
    try:
        while True:
            ok, frames = pipe.try_wait_for_frames(5000)
            if not ok:
                break
            if k % every == 0:
                frames = align.process(frames)
                c, d = frames.get_color_frame(), frames.get_depth_frame()
                if c and d:
                    ci = c.profile.as_video_stream_profile().intrinsics
                    rgb = np.asanyarray(c.get_data()).copy()
                    if rgb.ndim == 3 and str(c.profile.format()).endswith("bgr8"):
                        rgb = rgb[..., ::-1].copy()
                    depth = np.asanyarray(d.get_data()).astype(np.float32) * np.float32(scale)
                    check_depth_units(depth, src)
                    intr = Intrinsics(ci.fx, ci.fy, ci.ppx, ci.ppy, ci.width, ci.height)
                    yield RawView(
                        src.stem,
                        f"view_{k:06d}",
                        rgb,
                        depth,
                        None,
                        intr,
                        np.eye(4),
                        float(scale),
                        f"{src}#{k}",
                    )
            k += 1
    finally:
        pipe.stop()
