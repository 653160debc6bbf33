"""What every layout reads with: a view as read (:class:`RawView`), colour and depth files,
intrinsics, poses, and the depth units check, each error naming the file."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from realdata.camera import Intrinsics
from realdata.frames import (
    FrameError,
)
from realdata.frames import check_depth_units as check_working_range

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


def read_depth_png(path: Path, scale: float) -> np.ndarray:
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


def read_json(path: Path) -> object:
    """A JSON file's content; FrameError naming the file when it is not valid JSON."""
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise FrameError(path, f"not valid JSON: {err}") from err


def depth_scale_of(meta: dict, path: Path) -> float:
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


def intrinsics_from(d: dict, path: Path, width: int, height: int) -> Intrinsics:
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


def pose_of(d: dict | None, path: Path) -> np.ndarray:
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
