"""Depth and normals as stored in PNGs, and the check that depth is in metres."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from realdata.camera import CameraInfo
from realdata.frames.io import FrameError

UINT16_MAX = 65535
"""The largest depth unit a uint16 PNG holds."""

BEYOND_FORMAT_KEY = "depth_dropped_beyond_format_px"
"""``camera.json`` ``sensor`` key: pixels a producer made holes because their depth was beyond
what the frame's ``depth_scale`` holds (:func:`drop_beyond_format`)."""


def max_depth_m(depth_scale: float) -> float:
    """The most depth, metres, that uint16 units of ``depth_scale`` metres hold (0.1 mm units:
    6.5535 m)."""
    return UINT16_MAX * depth_scale


def drop_beyond_format(depth_m: np.ndarray, depth_scale: float) -> tuple[np.ndarray, int]:
    """``depth_m`` (H, W) float metres with every pixel beyond :func:`max_depth_m` set to 0 (a
    hole), and the number of such pixels, which producers record under
    :data:`BEYOND_FORMAT_KEY`. :func:`encode_depth` refuses such depth instead."""
    d = np.asarray(depth_m, dtype=np.float32)
    far = d > max_depth_m(depth_scale)
    return np.where(far, np.float32(0.0), d), int(far.sum())


def encode_depth(depth_m: np.ndarray, depth_scale: float, name: str = "depth") -> np.ndarray:
    """(H, W) float metres (0 = invalid) -> (H, W) uint16 units of ``depth_scale`` metres.

    Raises ValueError for negative or non-finite values and for depth beyond what the scale
    can hold (65535 units), rather than wrapping or clipping.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"{name}: expected (H, W) depth, got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise ValueError(f"{name}: non-finite depth (store invalid depth as 0, never NaN)")
    if np.any(d < 0):
        raise ValueError(f"{name}: negative depth {d.min():.4f} m")
    units = np.rint(d / depth_scale)
    if units.max(initial=0) > UINT16_MAX:
        raise ValueError(
            f"{name}: depth {d.max():.4f} m exceeds {max_depth_m(depth_scale):.4f} m, the most "
            f"that depth_scale {depth_scale} m/unit can hold"
        )
    return units.astype(np.uint16)


WORKING_RANGE_M = (0.1, 20.0)
"""Where the median of a view's valid depth must lie, metres: any RGB-D camera on a robot cell
or in a room (a D415 measures from ~0.3 m, a Kinect to ~10 m). A view whose median is outside
is refused as a unit mistake; a camera.json whose ``sensor`` has ``working_range_m: [lo, hi]``
sets another range for unusual scenes."""


def working_range(camera: CameraInfo | None) -> tuple[float, float]:
    """The working range of a view: its ``sensor.working_range_m``, else the default."""
    rng = (camera.sensor.get("working_range_m") if camera is not None else None) or None
    if rng is None:
        return WORKING_RANGE_M
    lo, hi = (float(x) for x in rng)
    if not 0 < lo < hi:
        raise ValueError(f"sensor.working_range_m must be [lo, hi] with 0 < lo < hi, got {rng}")
    return lo, hi


def _likely_mistake(med: float, lo: float, hi: float) -> str:
    for factor, what in (
        (1e-3, "millimetres read as metres (a depth_scale of 1 where 0.001 was meant)"),
        (1e-1, "a depth_scale 10x too large (0.001 m/unit for a 0.0001 m/unit PNG?)"),
        (1e3, "metres stored as uint16 integers (values 0-20), or a depth_scale 1000x too small"),
        (10.0, "a depth_scale 10x too small (0.0001 m/unit for a millimetre PNG?)"),
    ):
        if lo <= med * factor <= hi:
            return what
    return "wrong units or the wrong file"


def check_depth_units(
    depth_m: np.ndarray,
    path: str | Path,
    working_range_m: tuple[float, float] = WORKING_RANGE_M,
    what: str = "depth",
) -> None:
    """Refuse depth whose valid median lies outside ``working_range_m`` (metres), with a
    :class:`FrameError` naming ``path`` and the likely unit mistake. Depth with no valid pixel
    passes (an empty truth is the caller's to judge)."""
    d = np.asarray(depth_m)
    valid = d[np.isfinite(d) & (d > 0)]
    if valid.size == 0:
        return
    med = float(np.median(valid))
    lo, hi = working_range_m
    if lo <= med <= hi:
        return
    raise FrameError(
        path,
        f"{what}: median depth {med:.4g} m is outside the working range {lo:g}-{hi:g} m: looks "
        f"like {_likely_mistake(med, lo, hi)}; if the scene really is there, set "
        f"sensor.working_range_m in camera.json",
    )


def decode_depth(units: np.ndarray, depth_scale: float) -> np.ndarray:
    """(H, W) uint16 -> (H, W) float32 metres; 0 stays 0 (invalid)."""
    return (units.astype(np.float64) * depth_scale).astype(np.float32)


def quantize_depth(depth_m: np.ndarray, depth_scale: float) -> np.ndarray:
    """Depth as it will read back after a write: float32 metres on the ``depth_scale`` grid."""
    return decode_depth(encode_depth(depth_m, depth_scale), depth_scale)


def encode_normals(n: np.ndarray) -> np.ndarray:
    """(H, W, 3) unit normals in [-1, 1] (0 vector = no surface) -> (H, W, 3) uint16."""
    n = np.clip(np.asarray(n, np.float64), -1.0, 1.0)
    return np.rint((n + 1.0) * 0.5 * 65535.0).astype(np.uint16)


def decode_normals(u: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint16 -> (H, W, 3) float32 in [-1, 1]."""
    return (u.astype(np.float64) / 65535.0 * 2.0 - 1.0).astype(np.float32)
