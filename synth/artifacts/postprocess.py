"""RealSense host-side post-processing: the spatial filter and the hole-filling filter.

Turns simulated raw depth into the "post-processed depth" a librealsense user gets, by
reproducing two of librealsense's processing blocks (``src/proc/spatial-filter.cpp`` and
``src/proc/hole-filling-filter.h``) in numpy, in librealsense's recommended order: depth to
disparity, spatial filter, disparity to depth, then hole filling.

Spatial edge-preserving filter (a 1-D domain-transform filter after Gastal and Oliveira):
each iteration runs a recursive exponential filter along every row left to right, then right
to left, then along every column top to bottom, then bottom to top, in place, on disparity
``1 / z``. At each step ``y[i] = alpha * x[i] + (1 - alpha) * y[i-1]`` when ``x[i]`` and
``x[i-1]`` are both valid and ``|x[i] - x[i-1]| < delta``; otherwise ``y[i] = x[i]`` and the
recursion restarts there. ``x`` is the input of the current pass (the output of the previous
one) and ``y`` its output. Invalid pixels (0) stay invalid and break the recursion.

Hole filling, librealsense's three modes; pixels are visited in raster order and filled in
place, so a filled pixel feeds the holes to its right and below:

* ``fill_from_left``: a hole takes the value on its left, so a run of holes takes the nearest
  valid value to its left in the row. Holes with nothing valid to their left stay holes.
* ``farthest_from_around``: a hole takes the largest depth among five neighbours: up,
  up-left, left, down-left and down (librealsense reads no right-hand neighbours). Up,
  up-left and left are already filled where they were holes; down and down-left are not.
* ``nearest_from_around``: the smallest valid depth among the same five, starting from the up
  neighbour; as in librealsense, a hole whose up neighbour is still a hole stays a hole.

In both ``*_from_around`` modes the first and last rows and the first column are never
filled (librealsense's loops skip them).

Where this differs from librealsense:

* Disparity is ``1 / z`` in 1/m, not librealsense's ``32 * fx * B / z`` (1/32 px at the
  filtered stream's focal length), so the edge threshold is given as a depth step at 1 m
  (``delta_m``) rather than in disparity units; :func:`delta_m_from_realsense` converts.
* Disparity is float32 as in librealsense, but depth comes back as float32 metres: no
  rounding to the 1 mm depth unit on the way back from disparity.
* Only the disparity-domain spatial filter (librealsense's float path, the one the RealSense
  Viewer and the post-processing examples use) is reproduced, not its Z16 depth-domain path
  (which compares with the filtered previous value and rounds to depth units), and not the
  spatial filter's own in-pass hole filling (off by default in librealsense).
* Decimation, threshold and temporal filters are not part of this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

HoleFillingMode = Literal["none", "fill_from_left", "farthest_from_around", "nearest_from_around"]
HOLE_FILLING_MODES: tuple[str, ...] = get_args(HoleFillingMode)

_Z_REF_M = 1.0
"""Depth at which ``delta_m`` is the edge threshold's depth step, metres."""

_REALSENSE_SUBPIXEL = 32
"""librealsense's disparity frames count in 1/32 px (5 fractional bits)."""


def delta_m_from_realsense(delta: float, fx_px: float, baseline_m: float) -> float:
    """The ``delta_m`` equivalent to librealsense's spatial ``delta`` (1/32 px disparity).

    librealsense's disparity is ``32 * fx * B / z``, so a threshold of ``delta`` is
    ``delta / (32 * fx * B)`` in ``1 / z``: the depth step of that size at 1 m.

    Args:
        delta: librealsense's "Smooth Delta", 1/32 px of disparity.
        fx_px: focal length of the filtered stream (after any decimation), pixels.
        baseline_m: stereo baseline, metres.
    """
    return float(delta) * _Z_REF_M**2 / (_REALSENSE_SUBPIXEL * fx_px * baseline_m)


@dataclass(frozen=True)
class PostprocessConfig:
    """Parameters of the RealSense post-processing chain, each with its unit."""

    spatial: bool = False
    """Apply the spatial edge-preserving filter: recursive exponential smoothing of disparity
    along rows and columns that stops at disparity jumps larger than ``spatial_delta_m``."""
    spatial_alpha: float = 0.5
    """Weight of the current pixel in the exponential moving average, dimensionless in
    (0, 1]; 1 = no smoothing (librealsense: range 0.25 to 1, default 0.5)."""
    spatial_delta_m: float = 0.0257
    """Edge-preserving threshold, metres: the depth step at 1 m whose disparity jump is the
    threshold; at depth ``z`` the threshold step is about ``spatial_delta_m * z^2 / (1 m)``.
    The default is librealsense's default delta of 20 (1/32 px) on a D415 stream at 640x360
    (fx 443.9 px, baseline 54.78 mm; also 1280x720 decimated by 2, the Viewer's default):
    ``20 / (32 * 443.9 * 0.05478) = 0.0257``. See :func:`delta_m_from_realsense`."""
    spatial_iterations: int = 2
    """Number of (horizontal, vertical) filter iterations, count (librealsense: 1 to 5,
    default 2)."""
    hole_filling: HoleFillingMode = "none"
    """Hole-filling mode applied after the spatial filter: ``none``, ``fill_from_left``,
    ``farthest_from_around`` or ``nearest_from_around`` (librealsense's default when the
    filter is enabled: ``farthest_from_around``)."""

    def __post_init__(self) -> None:
        if self.hole_filling not in HOLE_FILLING_MODES:
            raise ValueError(
                f"hole_filling {self.hole_filling!r} not one of {', '.join(HOLE_FILLING_MODES)}"
            )
        if not 0.0 < self.spatial_alpha <= 1.0:
            raise ValueError(f"spatial_alpha {self.spatial_alpha} not in (0, 1]")
        if not self.spatial_delta_m > 0.0:
            raise ValueError(f"spatial_delta_m {self.spatial_delta_m} must be > 0")
        if self.spatial_iterations < 1:
            raise ValueError(f"spatial_iterations {self.spatial_iterations} must be >= 1")


def _clean(depth: np.ndarray) -> np.ndarray:
    """(H, W) float32 copy with non-finite and non-positive values set to 0 (invalid)."""
    d = np.asarray(depth, dtype=np.float32)
    if d.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {d.shape}")
    return np.where((d > 0) & (d < np.inf), d, np.float32(0.0))  # NaN compares False


def _recursive_pass(a: np.ndarray, alpha: float, threshold: float) -> None:
    """One edge-preserving exponential pass along axis 0 of ``a``, in place.

    ``a`` holds disparity, invalid pixels a negative sentinel at least ``threshold`` below 0
    (so no valid pixel passes the edge test against one); every row of ``a`` is one step of
    the recursion, so the loop is over axis 0 and numpy works across axis 1. As a linear
    recurrence: ``y[i] = c[i] * y[i-1] + (1 - c[i]) * x[i]``, with ``c[i] = 1 - alpha`` where
    the edge test on the pass input passes and 0 where it does not (restart).
    """
    c = np.empty_like(a)
    b = np.empty_like(a)
    jump = np.subtract(a[1:], a[:-1], out=b[1:])
    np.abs(jump, out=jump)
    np.less(jump, threshold, out=jump)  # 1.0 where smoothed, 0.0 at edges
    c[0] = 0.0
    np.multiply(jump, 1.0 - alpha, out=c[1:])
    np.subtract(1.0, c, out=b)
    b *= a
    mul, add = np.multiply, np.add
    ys, cs, bs = list(a), list(c), list(b)
    prev = ys[0]
    for i in range(1, len(ys)):
        y = ys[i]
        mul(cs[i], prev, out=y)
        add(y, bs[i], out=y)
        prev = y


def spatial_filter(
    depth: np.ndarray, alpha: float = 0.5, delta_m: float = 0.0257, iterations: int = 2
) -> np.ndarray:
    """librealsense's spatial edge-preserving filter, run in the disparity domain.

    Args:
        depth: (H, W) metres, 0 (or non-finite) = invalid.
        alpha: weight of the current pixel, in (0, 1]; 1 leaves the depth unchanged.
        delta_m: edge threshold as the depth step at 1 m, metres; the filter stops at
            neighbouring pixels whose ``1 / z`` differ by ``delta_m / (1 m)^2`` or more.
        iterations: number of (left-right, right-left, top-bottom, bottom-top) rounds.

    Returns:
        (H, W) float32 metres, 0 exactly where the input was invalid.
    """
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha {alpha} not in (0, 1]")
    if not delta_m > 0.0:
        raise ValueError(f"delta_m {delta_m} must be > 0")
    d = _clean(depth)
    valid = d > 0
    if iterations < 1 or alpha == 1.0 or not valid.any():
        return d  # alpha 1 is librealsense's "no filter"
    threshold = np.float32(delta_m / _Z_REF_M**2)
    # float32 disparity, as librealsense's; invalid = a sentinel far below any valid value
    disp = np.full(d.shape, -(threshold + 1.0), np.float32)
    np.divide(np.float32(_Z_REF_M), d, out=disp, where=valid)
    for _ in range(int(iterations)):
        rows = np.ascontiguousarray(disp.T)  # (W, H): one column of the image per step
        _recursive_pass(rows, alpha, threshold)  # left to right
        _recursive_pass(rows[::-1], alpha, threshold)  # right to left
        disp = np.ascontiguousarray(rows.T)
        _recursive_pass(disp, alpha, threshold)  # top to bottom
        _recursive_pass(disp[::-1], alpha, threshold)  # bottom to top
    out = np.zeros(d.shape, np.float32)
    np.divide(np.float32(_Z_REF_M), disp, out=out, where=valid)
    return out


def _fill_from_left(d: np.ndarray) -> np.ndarray:
    """Each hole takes the nearest valid value to its left in its row (or stays 0)."""
    idx = np.where(d > 0, np.arange(d.shape[1]), 0)
    np.maximum.accumulate(idx, axis=1, out=idx)
    return np.take_along_axis(d, idx, axis=1)


def _fill_from_around(d: np.ndarray, farthest: bool) -> np.ndarray:
    """librealsense's raster-order, in-place ``farest``/``nearest_from_around`` filling.

    Row by row (the up row must be final); within a row, a run of holes is the recurrence
    ``v[i] = max(a[i], v[i-1])`` (``min`` for nearest), ``a`` the best of up, up-left,
    down-left and down, solved as a segmented cumulative max (min): each segment is offset
    by a multiple of a power of two larger than any depth (exact in float64).
    """
    h, w = d.shape
    if h < 3 or w < 2:
        return d.copy()
    out = d.astype(np.float64)
    hole = out[1:-1] == 0  # rows 1 .. h-2
    hole[:, 0] = False  # the first column is never filled
    todo = np.flatnonzero(hole.any(axis=1))
    big = float(2.0 ** np.ceil(np.log2(float(d.max()) + 1.0)))
    down = d[2:].astype(np.float64)  # the row below is not yet visited: original values
    if farthest:
        best, accumulate = np.maximum, np.maximum.accumulate
        below = np.maximum(down[:, :-1], down[:, 1:])
        offsets = np.cumsum(~hole, axis=1) * big
    else:
        best, accumulate = np.minimum, np.minimum.accumulate
        down[down == 0] = np.inf
        below = np.minimum(down[:, :-1], down[:, 1:])
        big = -big
    for k in todo:
        up, row = out[k], out[k + 1]
        if farthest:
            fill = hole[k]
            a = best(best(up[1:], up[:-1]), below[k])
            offset = offsets[k]
        else:
            fill = hole[k].copy()
            fill[1:] &= up[1:] > 0  # librealsense starts from "up": a hole there wins
            upv = np.where(up > 0, up, np.inf)
            a = best(best(upv[1:], upv[:-1]), below[k])
            start = ~fill
            start[1:] |= fill[1:] & ~fill[:-1] & (row[:-1] == 0)  # left is an unfilled hole
            offset = np.cumsum(start) * big
        key = row.copy()
        key[1:] = np.where(fill[1:], a, key[1:])
        key += offset
        accumulate(key, out=key)
        key -= offset
        np.copyto(row, key, where=fill)
    return out.astype(np.float32)


def hole_filling(depth: np.ndarray, mode: HoleFillingMode) -> np.ndarray:
    """librealsense's hole-filling filter.

    Args:
        depth: (H, W) metres, 0 (or non-finite) = hole.
        mode: ``none``, ``fill_from_left``, ``farthest_from_around`` or
            ``nearest_from_around`` (see the module docstring for each mode's neighbours).

    Returns:
        (H, W) float32 metres, 0 where a hole could not be filled.
    """
    if mode not in HOLE_FILLING_MODES:
        raise ValueError(f"hole filling mode {mode!r} not one of {', '.join(HOLE_FILLING_MODES)}")
    d = _clean(depth)
    if mode == "none" or not (d > 0).any():
        return d
    if mode == "fill_from_left":
        return _fill_from_left(d)
    return _fill_from_around(d, farthest=mode == "farthest_from_around")


def postprocess(depth: np.ndarray, cfg: PostprocessConfig) -> np.ndarray:
    """Spatial filter (if enabled), then hole filling, as librealsense's recommended chain.

    Args:
        depth: (H, W) raw depth, metres, 0 = invalid.
        cfg: which filters to run and their parameters.

    Returns:
        (H, W) float32 post-processed depth, metres, 0 = invalid.
    """
    if not cfg.spatial and cfg.hole_filling == "none":
        return np.asarray(depth, np.float32)
    d = _clean(depth)
    if cfg.spatial:
        d = spatial_filter(d, cfg.spatial_alpha, cfg.spatial_delta_m, cfg.spatial_iterations)
    return hole_filling(d, cfg.hole_filling)
