"""``realdata import``: real RGB-D captures in the forms people have, into the frame format.

Layouts read (``--layout``):

``capture`` (the project's own capture layout, see ``docs/capture-layout.md``)::

    CAPTURE/rig.json                      optional: {camera: {"T_world_cam": 4x4}} from
                                          ``realdata calibrate``
    CAPTURE/<scene>/<camera>/rgb.png      uint8 colour
    CAPTURE/<scene>/<camera>/depth.png    uint16 depth registered to the colour image
    CAPTURE/<scene>/<camera>/intrinsics.json  {fx, fy, cx, cy, width, height, depth_scale}
    CAPTURE/<scene>/<camera>/pose.json    optional: {"T_world_cam": 4x4}, overrides rig.json

``realsense`` (PNG dumps of a RealSense with depth aligned to colour): a folder, or a folder
of folders (one scene each), holding ``intrinsics.json`` (librealsense ``rs2_intrinsics``
fields ``width, height, ppx, ppy, fx, fy``, at the top level or under ``"color"``, and
``depth_scale``) and pairs ``color_<n>.png`` / ``depth_<n>.png`` (or the RealSense Viewer's
``<name>_Color.png`` / ``<name>_Depth.png``); pair ``n`` is view ``n`` of the scene.

``cleargrasp`` (ClearGrasp's real test/val sets): folders with ``camera_intrinsics.yaml``
(``fx, fy, cx, cy``) and ``<n>-transparent-rgb-img.jpg``, ``<n>-transparent-depth-img.exr``
(the measured depth, metres) and ``<n>-opaque-depth-img.exr`` (the same scene with opaque
objects: the truth); one scene per folder.

``files`` (any folder layout and depth encoding, described by a YAML spec: see
:mod:`realdata.import_spec`; ``SRC`` is the spec file).

``bag`` (a RealSense recording: ``.bag``, or ``.db3`` as librealsense >= 2.56 records):
read with ``pyrealsense2`` (the optional ``bag`` extra), depth aligned to colour, every
``--every``-th frame pair.

Every depth image is checked for plausible units before it is written
(:func:`check_depth_units`): metres stored as integers, or millimetres read as metres, are
refused with an error that names the file and says which mistake is suspected. Real captures
have no truth until ``realdata fuse`` makes it: their ``depth_gt`` is empty (all 0).
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from realdata.camera import CameraInfo, Intrinsics
from realdata.frames import (
    SYNTHETIC_DEPTH_SCALE,
    DatasetWriter,
    FrameError,
    atomic_write_json,
    write_frame_files,
)
from realdata.frames import check_depth_units as check_working_range
from realdata.splits import even_split

LAYOUTS = ("capture", "realsense", "cleargrasp", "bag", "files")


@dataclass
class RawView:
    """One imported view before writing: colour, depth (metres), camera."""

    scene: str
    view: str
    rgb: np.ndarray
    depth_raw: np.ndarray
    depth_gt: np.ndarray | None
    intrinsics: Intrinsics
    T_world_cam: np.ndarray
    depth_scale: float
    source: str
    sensor: dict | None = None
    """Free-form sensor description, stored in ``camera.json``'s ``sensor``."""
    extras: dict[str, np.ndarray] | None = None
    """Optional images of the frame format (``material`` ids of a capture's mask)."""


def check_depth_units(depth_m: np.ndarray, path: str | Path) -> None:
    """Refuse an imported depth image with no valid pixel, or whose valid median lies outside
    the working range (:func:`realdata.frames.check_depth_units`, naming the likely unit
    mistake)."""
    d = np.asarray(depth_m)
    if not (np.isfinite(d) & (d > 0)).any():
        raise FrameError(path, "no valid depth at all (every pixel 0): wrong file or channel?")
    check_working_range(d, path)


def read_rgb(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise FrameError(path, "colour image missing or not readable")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def _read_depth_png(path: Path, scale: float) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FrameError(path, "depth image missing or not readable")
    if img.ndim != 2 or img.dtype != np.uint16:
        raise FrameError(
            path,
            f"depth must be a single-channel uint16 PNG, got {img.dtype} with shape {img.shape}",
        )
    depth = img.astype(np.float32) * np.float32(scale)
    check_depth_units(depth, path)
    return depth


def read_exr_depth(path: Path) -> np.ndarray:
    """(H, W) float32 metres from a one-channel (or R of RGB) EXR; non-finite -> 0."""
    import OpenEXR

    if not path.is_file():
        raise FrameError(path, "EXR depth missing")
    try:
        with OpenEXR.File(str(path)) as f:
            chans = f.parts[0].channels
            name = next(
                (n for n in ("R", "Y", "Z", "depth", "RGB", "RGBA") if n in chans),
                next(iter(chans)),
            )
            a = np.asarray(chans[name].pixels, dtype=np.float32)
    except (OSError, RuntimeError, StopIteration) as err:
        raise FrameError(path, f"not a readable EXR: {err}") from err
    if a.ndim == 3:
        a = a[..., 0]
    return np.where(np.isfinite(a) & (a > 0), a, 0.0).astype(np.float32)


def _read_json(path: Path) -> object:
    """A JSON file's content; FrameError naming the file when it is not valid JSON."""
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise FrameError(path, f"not valid JSON: {err}") from err


def _depth_scale(meta: dict, path: Path) -> float:
    """``meta["depth_scale"]`` as a positive, finite number of metres per unit."""
    try:
        scale = float(meta["depth_scale"])
    except (TypeError, ValueError) as err:
        raise FrameError(
            path, f"depth_scale must be a number, got {meta['depth_scale']!r}"
        ) from err
    if not (scale > 0 and np.isfinite(scale)):
        raise FrameError(path, f"depth_scale must be positive metres per unit, got {scale}")
    return scale


def _intrinsics_from(d: dict, path: Path, width: int, height: int) -> Intrinsics:
    try:
        cx = d["cx"] if "cx" in d else d["ppx"]
        cy = d["cy"] if "cy" in d else d["ppy"]
        intr = Intrinsics(
            float(d["fx"]),
            float(d["fy"]),
            float(cx),
            float(cy),
            int(d.get("width", width)),
            int(d.get("height", height)),
        )
    except KeyError as err:
        raise FrameError(path, f"intrinsics lack {err}") from err
    except (TypeError, ValueError) as err:
        raise FrameError(path, f"intrinsics are not valid: {err}") from err
    if (intr.width, intr.height) != (width, height):
        raise FrameError(
            path, f"intrinsics are for {intr.width}x{intr.height}, the images are {width}x{height}"
        )
    return intr


def _pose(d: dict | None, path: Path) -> np.ndarray:
    if d is None:
        return np.eye(4)
    try:
        T = np.asarray(d["T_world_cam"] if isinstance(d, dict) else d, np.float64)
    except (KeyError, TypeError, ValueError) as err:
        raise FrameError(path, f"no 4x4 T_world_cam of numbers: {err!r}") from err
    if T.shape != (4, 4):
        raise FrameError(path, f"T_world_cam must be 4x4, got {T.shape}")
    if not np.all(np.isfinite(T)) or not np.allclose(T[3], [0, 0, 0, 1]):
        raise FrameError(path, "T_world_cam must be finite with last row [0, 0, 0, 1]")
    return T


def iter_capture(src: Path) -> Iterator[RawView]:
    """The views of a capture-layout folder (see the module docstring)."""
    rig_path = src / "rig.json"
    rig = _read_json(rig_path) if rig_path.exists() else {}
    scenes = sorted(p for p in src.iterdir() if p.is_dir())
    if not scenes:
        raise FrameError(src, "no scene folders (expected CAPTURE/<scene>/<camera>/...)")
    for scene in scenes:
        for cam in sorted(p for p in scene.iterdir() if p.is_dir()):
            ipath = cam / "intrinsics.json"
            if not ipath.exists():
                raise FrameError(ipath, "missing: every camera folder needs intrinsics.json")
            meta = _read_json(ipath)
            if not isinstance(meta, dict) or "depth_scale" not in meta:
                raise FrameError(ipath, "no depth_scale (metres per uint16 unit, e.g. 0.001)")
            scale = _depth_scale(meta, ipath)
            rgb = read_rgb(cam / "rgb.png")
            depth = _read_depth_png(cam / "depth.png", scale)
            intr = _intrinsics_from(meta, ipath, rgb.shape[1], rgb.shape[0])
            if depth.shape != rgb.shape[:2]:
                raise FrameError(
                    cam / "depth.png",
                    f"depth {depth.shape} and colour "
                    f"{rgb.shape[:2]} differ: register depth to colour first",
                )
            pose_path = cam / "pose.json"
            pose = _read_json(pose_path) if pose_path.exists() else rig.get(cam.name)
            yield RawView(
                scene.name,
                cam.name,
                rgb,
                depth,
                None,
                intr,
                _pose(pose, pose_path if pose_path.exists() else rig_path),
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
        meta = _read_json(ipath)
        if not isinstance(meta, dict) or "depth_scale" not in meta:
            raise FrameError(ipath, "no depth_scale (librealsense: depth_sensor.get_depth_scale())")
        colour_meta = meta.get("color", meta)
        scale = _depth_scale(meta, ipath)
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
            depth = _read_depth_png(dpath, scale)
            if depth.shape != rgb.shape[:2]:
                raise FrameError(
                    dpath,
                    f"depth {depth.shape} and colour {rgb.shape[:2]} "
                    "differ: export depth aligned to colour (rs.align)",
                )
            intr = _intrinsics_from(colour_meta, ipath, rgb.shape[1], rgb.shape[0])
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
            intr = _intrinsics_from(meta, ipath, rgb.shape[1], rgb.shape[0])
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


def import_views(
    views: Iterator[RawView],
    out: str | Path,
    name: str,
    val_fraction: float = 1.0,
    licence: str = "unspecified",
) -> int:
    """Write the views into a frame-format dataset (domain ``real``); returns frames written.

    Scenes are split by ``val_fraction`` (evenly spread over the sorted scene names; 1 = all
    ``val``, real captures being the validation domain). Frames already there are skipped.
    A view that fails to read stops the import with its error (the files written so far are
    complete frames; a rerun resumes after fixing the file).
    """
    views = list(views)  # every file read (and refused) before anything is written
    cameras = {}
    for v in views:
        try:
            cameras[v.scene, v.view] = CameraInfo(
                v.intrinsics,
                v.T_world_cam,
                v.depth_scale,
                {**(v.sensor or {}), "source": v.source, "has_truth": v.depth_gt is not None},
            )
        except ValueError as err:
            raise FrameError(v.source, f"camera of view {v.scene}/{v.view}: {err}") from err
    writer = DatasetWriter(
        out, name=name, domain="real", generator={"importer": "realdata import"}, licence=licence
    )
    scenes = sorted({v.scene for v in views})
    split_of = {s: even_split(i, val_fraction) for i, s in enumerate(scenes)}
    n = 0
    for v in views:
        if writer.has(f"{v.scene}/{v.view}"):
            continue
        # Depth at the device's scale; a float source (EXR) at 0.1 mm.
        gt = v.depth_gt if v.depth_gt is not None else np.zeros_like(v.depth_raw)
        camera = cameras[v.scene, v.view]
        writer.add(
            [
                write_frame_files(
                    out,
                    scene=v.scene,
                    view=v.view,
                    split=split_of[v.scene],
                    domain="real",
                    rgb=v.rgb,
                    depth_raw=v.depth_raw,
                    depth_gt=gt,
                    camera=camera,
                    extras=v.extras,
                )
            ]
        )
        n += 1
    return n


def _iter_spec(src: Path) -> Iterator[RawView]:
    from realdata.import_spec import iter_spec  # it builds on this module's readers

    return iter_spec(src)


def import_capture_layout(
    layout: str,
    src: str | Path,
    out: str | Path,
    name: str = "",
    val_fraction: float = 1.0,
    every: int = 30,
) -> int:
    """Import ``src`` read as ``layout`` (one of :data:`LAYOUTS`) into ``out``."""
    src = Path(src)
    if layout not in LAYOUTS:
        raise ValueError(f"layout {layout!r} is not one of {LAYOUTS}")
    if not src.exists():
        raise FrameError(src, "does not exist")
    it = {
        "capture": lambda: iter_capture(src),
        "realsense": lambda: iter_realsense(src),
        "cleargrasp": lambda: iter_cleargrasp(src),
        "bag": lambda: iter_bag(src, every),
        "files": lambda: _iter_spec(src),
    }[layout]()
    n = import_views(it, out, name or src.stem, val_fraction)
    legend = src / "materials.json" if src.is_dir() else None
    if legend is not None and legend.is_file():  # read by synth tune with the material masks
        try:
            atomic_write_json(Path(out) / "materials.json", json.loads(legend.read_text()))
        except ValueError as err:
            raise FrameError(legend, f"not valid JSON: {err}") from err
    return n
