"""Stereo matching of a rectified IR pair, disparity to depth, and depth-to-colour registration.

The matcher is OpenCV's semi-global matcher (``cv2.StereoSGBM``) with the checks a RealSense
D400 applies after matching, each a parameter of :class:`MatchConfig`:

- left-right consistency (``lr_max_diff_px``) and uniqueness (``uniqueness_pct``, the D400
  "second peak threshold") inside SGBM;
- a texture threshold: pixels whose block has too little intensity variation in the left
  image are invalid (the D400 "texture difference threshold"; SGBM has none of its own);
- OpenCV's speckle filter (small islands of disparity are removed);
- subpixel refinement: SGBM's parabola fit (1/16 px) is biased towards whole pixels ("pixel
  locking", up to 0.15 px); a few Gauss-Newton steps that minimise the block's squared
  intensity difference remove the bias, then disparity is quantised to ``subpixel_px``
  (D400: 1/32 px).

The left image is padded with ``num_disparities`` columns before matching, so that the band
on the left where the right imager sees nothing is invalid for the physical reason (its match
lies outside the right image) and not because of OpenCV's fixed-width border.

Depth is ``z = f * B / d`` in the left IR camera (OpenCV axes, metres). Registration into the
colour camera follows librealsense's ``align``: each depth pixel is a square whose corners are
projected into the colour image at the pixel's depth, and the colour pixels inside are filled
with a z-buffer (the nearest surface wins), so alignment leaves holes where the colour camera
sees surfaces the depth camera did not.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cv2
import numpy as np

from realdata.camera import Intrinsics


@dataclass(frozen=True)
class MatchConfig:
    """Semi-global matching and its post-checks; pixel units are those of the IR images."""

    min_disparity_px: int = 0
    """Smallest disparity searched, pixels (the D400 "disparity shift")."""
    num_disparities: int = 128
    """Number of disparities searched, a multiple of 16 (D400: 126 at any resolution)."""
    block_px: int = 9
    """Matching block edge, pixels (odd)."""
    p1: float = 8.0
    """SGBM smoothness penalty for a 1-px disparity change, per block pixel (x block_px^2)."""
    p2: float = 32.0
    """SGBM penalty for larger disparity changes, per block pixel (x block_px^2)."""
    uniqueness_pct: int = 10
    """Best cost must beat the second best by this percentage, else invalid."""
    lr_max_diff_px: int = 1
    """Largest left-right disparity disagreement kept, pixels (< 0: no check)."""
    texture_threshold: float = 4.0
    """Minimum standard deviation of the left image over a block, grey levels of 8 bits."""
    speckle_window_px: int = 100
    """Disparity islands smaller than this many pixels are removed (0: no filter)."""
    speckle_range_px: int = 2
    """Largest disparity step inside one island, pixels."""
    refine_iterations: int = 1
    """Gauss-Newton steps of block-wise subpixel refinement after SGBM (0: SGBM's parabola
    fit only, which pulls disparities towards whole pixels by up to 0.15 px). One step
    removes most of that bias; more steps converge to the block's own noisy optimum and
    lose the smoothing of SGBM (on a rendered wall: RMS 1.4x Intel's figure after one step,
    2x after two)."""
    subpixel_px: float = 1.0 / 32.0
    """Disparity quantisation step, pixels (D400: 1/32)."""
    mode: str = "sgbm_3way"
    """OpenCV mode: ``sgbm`` (5 paths), ``hh`` (8 paths), ``sgbm_3way`` (fast), ``hh4``."""

    def __post_init__(self) -> None:
        if self.num_disparities <= 0 or self.num_disparities % 16:
            raise ValueError(
                f"num_disparities must be a positive multiple of 16, got {self.num_disparities}"
            )
        if self.block_px < 1 or self.block_px % 2 == 0:
            raise ValueError(f"block_px must be odd and >= 1, got {self.block_px}")
        if self.mode not in _MODES:
            raise ValueError(f"mode {self.mode!r} is not one of {sorted(_MODES)}")
        if self.subpixel_px <= 0:
            raise ValueError(f"subpixel_px must be > 0, got {self.subpixel_px}")


_MODES = {
    "sgbm": cv2.STEREO_SGBM_MODE_SGBM,
    "hh": cv2.STEREO_SGBM_MODE_HH,
    "sgbm_3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    "hh4": cv2.STEREO_SGBM_MODE_HH4,
}


def to_uint8(img: np.ndarray) -> np.ndarray:
    """An IR image as 8-bit grey levels: uint8 unchanged, uint16 (10 bits or more) scaled down
    by its bit depth (the smallest power of two above its maximum, at least 10 bits)."""
    img = np.asarray(img)
    if img.ndim == 3:
        img = img[..., 0]
    if img.dtype == np.uint8:
        return img
    if img.dtype == np.uint16:
        bits = max(10, int(np.ceil(np.log2(int(img.max()) + 1))))
        return (img.astype(np.float32) * (255.0 / (2**bits - 1))).round().astype(np.uint8)
    raise ValueError(f"IR image must be uint8 or uint16, got {img.dtype}")


def match_disparity(left: np.ndarray, right: np.ndarray, cfg: MatchConfig) -> np.ndarray:
    """Disparity of the left image of a rectified pair.

    Args:
        left, right: (H, W) uint8 or uint16 IR images (or (H, W, 3) identical channels).
        cfg: matcher parameters.

    Returns:
        (H, W) float32 disparity, pixels (left u minus right u); 0 where invalid.
    """
    lo, ro = to_uint8(left), to_uint8(right)
    if lo.shape != ro.shape:
        raise ValueError(f"left {lo.shape} and right {ro.shape} IR images differ in size")
    pad = cfg.num_disparities + max(cfg.min_disparity_px, 0)
    lp = cv2.copyMakeBorder(lo, 0, 0, pad, 0, cv2.BORDER_CONSTANT, value=0)
    rp = cv2.copyMakeBorder(ro, 0, 0, pad, 0, cv2.BORDER_CONSTANT, value=0)
    area = cfg.block_px * cfg.block_px
    sgbm = cv2.StereoSGBM_create(
        minDisparity=cfg.min_disparity_px,
        numDisparities=cfg.num_disparities,
        blockSize=cfg.block_px,
        P1=int(cfg.p1 * area),
        P2=int(cfg.p2 * area),
        disp12MaxDiff=cfg.lr_max_diff_px,
        preFilterCap=63,
        uniquenessRatio=cfg.uniqueness_pct,
        speckleWindowSize=cfg.speckle_window_px,
        speckleRange=cfg.speckle_range_px,
        mode=_MODES[cfg.mode],
    )
    raw = sgbm.compute(lp, rp)[:, pad:]
    disp = raw.astype(np.float32) / 16.0
    valid = raw > (cfg.min_disparity_px - 1) * 16
    valid &= disp > 0
    if cfg.texture_threshold > 0:
        valid &= block_std(lo, cfg.block_px) >= cfg.texture_threshold
    disp = np.where(valid, disp, 0.0)
    if cfg.refine_iterations > 0:
        disp = refine_subpixel(lo, ro, disp, cfg.block_px, cfg.refine_iterations)
        valid &= disp > 0
    disp = np.round(disp / cfg.subpixel_px) * cfg.subpixel_px
    return np.where(valid, disp, 0.0).astype(np.float32)


def refine_subpixel(
    left: np.ndarray, right: np.ndarray, disparity: np.ndarray, block_px: int, iterations: int
) -> np.ndarray:
    """Refine a disparity map to subpixel precision by block-wise Gauss-Newton.

    At each valid pixel, ``d`` moves by ``sum(g * r) / sum(g * g)`` over the block, with
    ``r = L(u) - R(u - d)`` and ``g`` the mean of the left image's slope at ``u`` and the right
    image's at ``u - d`` (the right image and its slope over one pixel sampled bilinearly at
    each pixel's own disparity). A step is limited to 1 px; a pixel that would leave its SGBM
    disparity by more than 1 px becomes invalid.

    Args:
        left, right: (H, W) uint8 images.
        disparity: (H, W) float32 disparity, pixels, 0 = invalid.

    Returns:
        (H, W) float32 refined disparity, 0 = invalid.
    """
    L = left.astype(np.float32)
    R = right.astype(np.float32)
    h, w = L.shape
    u = np.tile(np.arange(w, dtype=np.float32), (h, 1))
    v = np.tile(np.arange(h, dtype=np.float32)[:, None], (1, w))
    # Slope of the left image over one pixel (fixed): averaged with the right image's slope at
    # the current match, as in efficient second-order minimisation, the steps converge
    # instead of overshooting on the steep flanks of the dots.
    gL = 0.5 * (np.roll(L, -1, axis=1) - np.roll(L, 1, axis=1))
    valid = disparity > 0
    d = disparity.astype(np.float32).copy()
    k = (block_px, block_px)
    for _ in range(iterations):
        x = u - d
        Rs = cv2.remap(R, x, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        # Slope of the interpolated right image over one pixel around u - d.
        gs = cv2.remap(R, x + 0.5, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        gs -= cv2.remap(R, x - 0.5, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        r = np.where(valid, L - Rs, 0.0).astype(np.float32)
        g = np.where(valid, 0.5 * (gs + gL), 0.0).astype(np.float32)
        num = cv2.boxFilter(g * r, -1, k, normalize=False, borderType=cv2.BORDER_REFLECT)
        den = cv2.boxFilter(g * g, -1, k, normalize=False, borderType=cv2.BORDER_REFLECT)
        # R(u - d - delta) ~ R(u - d) - g * delta, so r - g * delta = 0 gives delta = -gr/gg.
        step = np.where(den > 1e-6, -num / np.maximum(den, 1e-6), 0.0)
        d = np.where(valid, d + np.clip(step, -1.0, 1.0), 0.0).astype(np.float32)
    valid &= np.abs(d - disparity) <= 1.0
    return np.where(valid, d, 0.0).astype(np.float32)


def block_std(img: np.ndarray, block_px: int) -> np.ndarray:
    """(H, W) float32 standard deviation of ``img`` over the ``block_px`` square around each
    pixel, grey levels."""
    x = img.astype(np.float32)
    k = (block_px, block_px)
    mean = cv2.blur(x, k, borderType=cv2.BORDER_REFLECT)
    sq = cv2.blur(x * x, k, borderType=cv2.BORDER_REFLECT)
    return np.sqrt(np.maximum(sq - mean * mean, 0.0))


def disparity_to_depth(
    disparity: np.ndarray,
    fx: float,
    baseline_m: float,
    min_depth_m: float = 0.0,
    max_depth_m: float = np.inf,
    depth_unit_m: float = 0.0,
) -> np.ndarray:
    """(H, W) disparity (pixels, 0 = invalid) -> (H, W) float32 z-depth, metres (0 = invalid).

    ``z = fx * baseline / d``; depths outside [min_depth_m, max_depth_m] are invalid, and
    with ``depth_unit_m`` > 0 depth is rounded to the device's depth unit (D400: 1 mm).
    """
    d = np.asarray(disparity, np.float64)
    z = np.where(d > 0, fx * baseline_m / np.maximum(d, 1e-12), 0.0)
    z[(z < min_depth_m) | (z > max_depth_m)] = 0.0
    if depth_unit_m > 0:
        z = np.round(z / depth_unit_m) * depth_unit_m
    return z.astype(np.float32)


def register_depth(
    depth: np.ndarray,
    src: Intrinsics,
    dst: Intrinsics,
    T_dst_src: np.ndarray,
    max_footprint_px: int = 8,
) -> np.ndarray:
    """Re-project a depth image into another camera with a z-buffer (librealsense ``align``).

    See :func:`zbuffer_register`. When the source pixels are ``k >= 2`` times finer than the
    destination's, a z-buffer over the ``k x k`` source pixels inside a destination pixel
    would keep the nearest of them and pull slanted surfaces towards the camera (by half a
    pixel's depth range: 15 mm at 1 m for a 64 px wide colour image); the depth is then
    registered at a ``k``-times finer destination grid and each destination pixel takes the
    median of its valid fine pixels.

    Returns:
        (dst.height, dst.width) float32 z-depth in the destination camera, metres, 0 = hole.
    """
    k = int(min(src.fx / dst.fx, src.fy / dst.fy))
    if k < 2:
        return zbuffer_register(depth, src, dst, T_dst_src, max_footprint_px)
    fine = dst.resized(dst.width * k, dst.height * k)
    z = zbuffer_register(depth, src, fine, T_dst_src, max_footprint_px)
    z = (
        z.reshape(dst.height, k, dst.width, k)
        .transpose(0, 2, 1, 3)
        .reshape(dst.height, dst.width, k * k)
    )
    z = np.where(z > 0, z, np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN blocks are holes
        med = np.nanmedian(z, axis=2)
    return np.nan_to_num(med, nan=0.0).astype(np.float32)


def zbuffer_register(
    depth: np.ndarray,
    src: Intrinsics,
    dst: Intrinsics,
    T_dst_src: np.ndarray,
    max_footprint_px: int = 8,
) -> np.ndarray:
    """Re-project a depth image into another camera with a z-buffer, pixel by pixel.

    Each valid source pixel is taken as a square: its two opposite corners ``(u -+ 0.5,
    v -+ 0.5)`` are lifted to 3D at the pixel's depth, moved into the destination camera and
    projected, and every destination pixel whose centre lies in the box they span gets the
    pixel's destination-frame z unless a nearer one is there already.

    Args:
        depth: (H, W) float32 z-depth in the source camera, metres, 0 = invalid.
        src: intrinsics of ``depth``.
        dst: intrinsics of the output.
        T_dst_src: (4, 4) transform of points from the source to the destination camera.
        max_footprint_px: boxes wider than this (in destination pixels, per axis) are clipped;
            they only arise on near, strongly slanted surfaces.

    Returns:
        (dst.height, dst.width) float32 z-depth in the destination camera, metres, 0 = hole.
    """
    if depth.shape != (src.height, src.width):
        raise ValueError(f"depth shape {depth.shape} != source intrinsics {src.height}x{src.width}")
    v, u = np.nonzero(depth > 0)
    z = depth[v, u].astype(np.float64)
    out = np.full(dst.height * dst.width, np.inf)
    if z.size == 0:
        return np.zeros((dst.height, dst.width), np.float32)
    R, t = np.asarray(T_dst_src, np.float64)[:3, :3], np.asarray(T_dst_src, np.float64)[:3, 3]

    def corner(du: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = (u + du - src.cx) / src.fx * z
        y = (v + du - src.cy) / src.fy * z
        p = np.stack([x, y, z], 1) @ R.T + t
        zc = p[:, 2]
        return dst.fx * p[:, 0] / zc + dst.cx, dst.fy * p[:, 1] / zc + dst.cy, zc

    u0, v0, z0 = corner(-0.5)
    u1, v1, z1 = corner(+0.5)
    zc = 0.5 * (z0 + z1)
    # Destination pixel centres inside the box: ceil of the low corner to floor of the high one.
    x0 = np.ceil(np.minimum(u0, u1)).astype(np.int64)
    x1 = np.floor(np.maximum(u0, u1)).astype(np.int64)
    y0 = np.ceil(np.minimum(v0, v1)).astype(np.int64)
    y1 = np.floor(np.maximum(v0, v1)).astype(np.int64)
    # A box narrower than a pixel still covers the pixel its centre falls in.
    xm = np.round(0.5 * (u0 + u1)).astype(np.int64)
    ym = np.round(0.5 * (v0 + v1)).astype(np.int64)
    x0, x1 = np.where(x1 < x0, xm, x0), np.where(x1 < x0, xm, x1)
    y0, y1 = np.where(y1 < y0, ym, y0), np.where(y1 < y0, ym, y1)
    x1 = np.minimum(x1, x0 + max_footprint_px - 1)
    y1 = np.minimum(y1, y0 + max_footprint_px - 1)
    front = zc > 0
    x0, x1, y0, y1, zc = x0[front], x1[front], y0[front], y1[front], zc[front]
    if zc.size:
        for dy in range(int((y1 - y0).max()) + 1):
            for dx in range(int((x1 - x0).max()) + 1):
                xs, ys = x0 + dx, y0 + dy
                keep = (xs <= x1) & (ys <= y1)
                keep &= (xs >= 0) & (xs < dst.width) & (ys >= 0) & (ys < dst.height)
                np.minimum.at(out, ys[keep] * dst.width + xs[keep], zc[keep])
    out[~np.isfinite(out)] = 0.0
    return out.reshape(dst.height, dst.width).astype(np.float32)
