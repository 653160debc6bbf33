"""The Levin et al. colorization fill of the NYU Depth v2 toolbox."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import ClassVar

import cv2
import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from model.completers.base import as_depth, as_rgb, resize_frame
from realdata.camera import CameraInfo

ORDERINGS = ("dissection", "minimum_degree")
"""Orders :func:`colorization_fill`'s factorization can eliminate its unknowns in."""

_OFFSETS_3X3 = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy, dx) != (0, 0)]


def _gray(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W) float64 in [0, 1] with MATLAB ``rgb2gray`` weights."""
    return rgb.astype(np.float64) @ np.array([0.2989, 0.5870, 0.1140]) / 255.0


def _colorization_weights(gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Affinities of ``fill_depth_colorization.m`` to the 8 neighbours of every pixel.

    Returns (8, H, W) weights (each pixel's weights sum to 1; 0 outside the image) and the
    (8, H, W) bool mask of neighbours inside the image.
    """
    h, w = gray.shape
    padded = np.pad(gray, 1, constant_values=np.nan)
    nb = np.stack([padded[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] for dy, dx in _OFFSETS_3X3])
    inside = np.isfinite(nb)
    window = np.concatenate([nb, gray[None]], axis=0)
    # Variance of the window including the centre (MATLAB: mean((gvals - mean(gvals)).^2)).
    c_var = np.nanvar(window, axis=0)
    diff2 = np.where(inside, (nb - gray[None]) ** 2, np.inf)
    mgv = diff2.min(axis=0)
    csig = np.maximum(c_var * 0.6, -mgv / np.log(0.01))
    csig = np.maximum(csig, 2e-6)
    weights = np.where(inside, np.exp(-np.where(inside, diff2, 0.0) / csig[None]), 0.0)
    weights /= weights.sum(axis=0, keepdims=True)
    return weights, inside


def dissection_order(ys: np.ndarray, xs: np.ndarray, leaf: int = 8) -> np.ndarray:
    """A nested-dissection order of pixels (``ys``, ``xs``: (N,) integer rows and columns)
    for the sparse factorization of an 8-neighbour system on them: (N,) int64, a permutation
    of ``arange(N)``.

    Their bounding box is halved across its longer side, again and again (all boxes of a
    level at once), until a box covers at most ``leaf`` pixel positions; the pixels on a
    dividing line come after both halves it divides (no 8-neighbour stencil reaches across a
    line one pixel wide, so eliminating the halves first fills in nothing between them).
    On the 466 x 262 D435 frame of ``bench/real.py`` (52k unknowns) the whole fill takes
    0.163 s in this order against 0.217 s with SuperLU's minimum degree on A^T + A, for the
    same solution (``bench/colorization_order.py``, AMD EPYC, 2 cores, alone).
    """
    ys = np.asarray(ys, np.int64)
    xs = np.asarray(xs, np.int64)
    n = len(ys)
    if n == 0:
        return np.zeros(0, np.int64)
    y0, y1 = np.full(n, ys.min()), np.full(n, ys.max() + 1)  # each pixel's box, half-open
    x0, x1 = np.full(n, xs.min()), np.full(n, xs.max() + 1)
    area = int((y1[0] - y0[0]) * (x1[0] - x0[0]))
    levels = max(0, math.ceil(math.log2(max(area / leaf, 1.0))))
    path = np.zeros(n, np.int64)  # the halves taken, one bit a level
    level = np.full(n, levels, np.int64)  # the level of the line a pixel is on (levels: none)
    active = np.ones(n, bool)
    for d in range(levels):
        across_x = (x1 - x0) >= (y1 - y0)
        mid = np.where(across_x, (x0 + x1) // 2, (y0 + y1) // 2)
        coord = np.where(across_x, xs, ys)
        line = active & (coord == mid)
        level[line] = d
        active &= ~line
        right = coord > mid
        path = np.where(active, 2 * path + right, path)
        x0 = np.where(active & across_x & right, mid + 1, x0)
        x1 = np.where(active & across_x & ~right, mid, x1)
        y0 = np.where(active & ~across_x & right, mid + 1, y0)
        y1 = np.where(active & ~across_x & ~right, mid, y1)
    # Post-order of the tree of boxes: by the end of a node's span of leaves, deeper first.
    end = (path + 1) << (levels - level)
    return np.argsort(end * (levels + 1) + (levels - level), kind="stable")


def colorization_fill(
    rgb: np.ndarray,
    depth: np.ndarray,
    alpha: float = 1.0,
    tol: float = 0.05,
    scale: float = 1.0,
    ordering: str = "dissection",
) -> np.ndarray:
    """Levin et al. colorization fill, as ``fill_depth_colorization.m`` of the NYU Depth v2
    toolbox (Silberman et al. 2012).

    Every pixel's depth is the affinity-weighted mean of its 8 neighbours, with affinities
    ``exp(-(g_n - g)^2 / csig)`` from the grey image (csig = 0.6 x window variance, at least
    ``-min((g_n - g)^2) / ln 0.01`` and 2e-6); valid pixels are also pulled to their
    measurement with weight ``alpha``. The toolbox solves this for all H x W pixels and then
    puts the measured values back at valid pixels.

    Speed-up, equivalent to within ``tol``: the deviation of a valid pixel from its
    measurement decays by 1 / (1 + alpha) per pixel away from a hole, so only the holes and
    valid pixels within ``ceil(ln tol / ln(1 / (1 + alpha)))`` px of one (5 px for the
    defaults) are unknowns; valid pixels further out are fixed at their measurement. On the
    D415 frame of ``bench/completer_traps.py`` the result differs from the full toolbox system
    by < 1e-6 m even with tol = 1e-2. Against tol = 1e-3 (10 px, the default until
    2026-12-24) on every frame of ``bench/real_set.py``'s sets, at their resolution and at
    the network's (466 px wide): at most 0.36 mm at a pixel, at most 0.0024 mm in a frame's
    holes on average; the D435 frame at 466 x 262 (22% holes) 0.16 s against 0.25 s (AMD EPYC,
    2 cores, alone; the sparse factorization is most of it). Since 2026-12-25 factored in the
    order of :func:`dissection_order`: the same solution (to 1e-6 m, float32) at 0.72-0.96x
    the time of minimum degree on those frames (median 0.87; the D435 at 466 x 262 0.75x;
    ``bench/colorization_order.py``, alone). Measured on a 2-core CPU (shared, load ~1.5) at
    tol = 1e-3 before that: 640 x 480 with 15% holes in blobs 1.0-1.2 s, the D415 640 x 360
    frame with 24% holes ~1.4 s (the full system with spsolve's defaults: ~9 s at 640 x 480).

    Args:
        rgb: (H, W, 3) uint8 image registered to the depth.
        depth: (H, W) float metres, 0 = invalid.
        alpha: weight of the measurement at valid pixels (> 0), default 1 as in the toolbox.
        tol: relative truncation of the band of valid unknowns (0 < tol < 1), default 0.05.
        scale: solve at this fraction of the resolution (0 < scale <= 1; each side rounded,
            at least 1 px): RGB resized by area, the depth by ``resize_depth_area``, the
            solution resized back bilinearly into the holes. 1 (default) = the toolbox's fill;
            0.5 solves a quarter of the unknowns, ~3-4x faster (a different fill, not an
            approximation within ``tol``: a network given it must be trained with it).
        ordering: the order the sparse factorization eliminates the unknowns in, one of
            :data:`ORDERINGS`: ``dissection`` (default, :func:`dissection_order`) or
            ``minimum_degree`` (SuperLU's on A^T + A, the default until 2026-12-25): the same
            solution, in different time (``bench/colorization_order.py``).

    Returns:
        (H, W) float32 metres; valid pixels keep their exact input value, holes are filled.
        All zeros if no pixel is valid.
    """
    depth = as_depth(depth)
    rgb = as_rgb(rgb, depth.shape)
    if not alpha > 0:
        raise ValueError(f"alpha must be positive (the system is singular at 0), got {alpha}")
    if not 0 < tol < 1:
        raise ValueError(f"tol must be in (0, 1), got {tol}")
    if not 0 < scale <= 1:
        raise ValueError(f"scale must be in (0, 1], got {scale}")
    if ordering not in ORDERINGS:
        raise ValueError(f"ordering must be one of {ORDERINGS}, got {ordering!r}")
    valid = depth > 0
    if valid.all() or not valid.any():
        return depth
    h, w = depth.shape
    if scale != 1:
        coarse = colorization_fill(*resize_frame(rgb, depth, scale), alpha, tol, 1.0, ordering)
        out = depth.copy()
        up = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR)
        out[~valid] = np.maximum(up[~valid], 0.0)
        return out
    band = math.ceil(math.log(tol) / math.log(1.0 / (1.0 + alpha)))
    holes = ~valid
    unknown = cv2.dilate(holes.astype(np.uint8), np.ones((2 * band + 1,) * 2, np.uint8)) > 0
    ys, xs = np.nonzero(unknown)
    if ordering == "dissection":
        order = dissection_order(ys, xs)
        ys, xs = ys[order], xs[order]  # unknowns numbered in the factorization's order
    n = len(ys)
    index = np.full((h, w), -1, np.int64)
    index[ys, xs] = np.arange(n)

    weights, inside = _colorization_weights(_gray(rgb))
    d64 = depth.astype(np.float64)
    rows, cols, vals = [], [], []
    rhs = np.where(valid, alpha * d64, 0.0)[ys, xs]
    diag = np.where(valid, 1.0 + alpha, 1.0)[ys, xs]
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    vals.append(diag)
    for k, (dy, dx) in enumerate(_OFFSETS_3X3):
        ny, nx = ys + dy, xs + dx
        ok = inside[k][ys, xs]
        ny, nx, src = ny[ok], nx[ok], np.nonzero(ok)[0]
        wk = weights[k][ys[ok], xs[ok]]
        j = index[ny, nx]
        free = j >= 0
        rows.append(src[free])
        cols.append(j[free])
        vals.append(-wk[free])
        # Neighbours outside the band are valid pixels fixed at their measurement.
        rhs += np.bincount(src[~free], wk[~free] * d64[ny[~free], nx[~free]], minlength=n)
    a = scipy.sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    # The pattern is symmetric and A is diagonally dominant: no pivoting is stable, in the
    # nested-dissection order the unknowns were numbered in (``dissection_order``; SuperLU's
    # minimum degree on A^T + A: ~1.5x the time, COLAMD with partial pivoting, spsolve's
    # default: ~2.5x).
    lu = scipy.sparse.linalg.splu(
        a.tocsc(),
        permc_spec="NATURAL" if ordering == "dissection" else "MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )
    x = lu.solve(rhs)
    out = depth.copy()
    out[holes] = np.maximum(x[index[holes]], 0.0)
    return out


@dataclass(frozen=True)
class ColorizationFill:
    """Levin et al. colorization fill of the NYU toolbox (:func:`colorization_fill`).

    Args:
        alpha: weight of the measurement at valid pixels, default 1.0.
        tol: truncation of the solved band, default 0.05 (:func:`colorization_fill`).
        scale: fraction of the resolution it is solved at, default 1 (the toolbox's).
        ordering: the factorization's order of the unknowns, default ``dissection``.
    """

    name: ClassVar[str] = "colorization"
    alpha: float = 1.0
    tol: float = 0.05
    scale: float = 1.0
    ordering: str = "dissection"

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return colorization_fill(rgb, depth_raw, **asdict(self))


@dataclass(frozen=True)
class HalfScaleColorizationFill(ColorizationFill):
    """The colorization fill solved at half the resolution and resized back
    (:func:`colorization_fill` with ``scale`` 0.5): a fill for a network, at about a quarter
    of the colorization's time, not a classical baseline (docs/experiments.md, "On real
    sensors: the colorization at half scale": tried for the per-sensor networks, not kept)."""

    name: ClassVar[str] = "colorization_half"
    scale: float = 0.5
