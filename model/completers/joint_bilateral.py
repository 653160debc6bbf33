"""RGB-guided cross bilateral average of the valid depth, coarse to fine."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from model.completers.base import as_depth, as_rgb
from model.completers.simple import nearest_fill
from realdata.camera import CameraInfo

# Range weights are exp(-min(x, cap)): never exactly 0, so a hole pixel with any valid sample in
# its window is filled (by its spatial neighbours) even when no sample has a similar colour.
_RANGE_EXPONENT_CAP = 60.0


def _jbf_pass(
    guide: np.ndarray,
    depth: np.ndarray,
    valid: np.ndarray,
    targets: np.ndarray,
    radius_px: int,
    sigma_space_px: float,
    sigma_color: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Cross bilateral mean of ``depth[valid]`` at the ``targets`` pixels.

    Returns the (T,) float32 means and (T,) float32 total weights (0 where no valid sample
    lies in the (2r+1)^2 window), targets in ``np.nonzero`` order.
    """
    h, w = depth.shape
    r = radius_px
    wp = w + 2 * r
    chans = [np.pad(guide[..., c], r, mode="edge").ravel() for c in range(3)]
    dv = np.pad(np.where(valid, depth, 0.0).astype(np.float32), r).ravel()
    vv = np.pad(valid.astype(np.float32), r).ravel()
    ys, xs = np.nonzero(targets)
    centre = (ys + r) * wp + (xs + r)
    centre_colour = [ch[centre] for ch in chans]
    num = np.zeros(len(centre), np.float32)
    den = np.zeros(len(centre), np.float32)
    expo = np.empty(len(centre), np.float32)
    tmp = np.empty(len(centre), np.float32)
    inv_2s2 = 1.0 / (2.0 * sigma_space_px**2)
    inv_2c2 = np.float32(1.0 / (2.0 * sigma_color**2))
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            idx = centre + (dy * wp + dx)
            expo.fill(0.0)
            for ch, cc in zip(chans, centre_colour, strict=True):
                np.subtract(ch[idx], cc, out=tmp)
                tmp *= tmp
                expo += tmp
            expo *= inv_2c2
            np.minimum(expo, _RANGE_EXPONENT_CAP, out=expo)
            np.negative(expo, out=expo)
            np.exp(expo, out=expo)
            expo *= vv[idx] * np.float32(math.exp(-(dy * dy + dx * dx) * inv_2s2))
            num += expo * dv[idx]
            den += expo
    out = np.zeros(len(centre), np.float32)
    ok = den > 0
    out[ok] = num[ok] / den[ok]
    return out, den


def _downsample(guide: np.ndarray, depth: np.ndarray, valid: np.ndarray):
    """2x2 block means: guide over all pixels, depth over valid pixels only."""
    h, w = depth.shape
    ph, pw = h % 2, w % 2
    g = np.pad(guide, ((0, ph), (0, pw), (0, 0)), mode="edge")
    d = np.pad(np.where(valid, depth, 0.0), ((0, ph), (0, pw)))
    v = np.pad(valid, ((0, ph), (0, pw))).astype(np.float32)
    h2, w2 = (h + ph) // 2, (w + pw) // 2
    g2 = g.reshape(h2, 2, w2, 2, 3).mean(axis=(1, 3), dtype=np.float32)
    count = v.reshape(h2, 2, w2, 2).sum(axis=(1, 3))
    total = d.reshape(h2, 2, w2, 2).sum(axis=(1, 3))
    v2 = count > 0
    d2 = np.where(v2, total / np.maximum(count, 1), 0.0).astype(np.float32)
    return g2, d2, v2


def _jbf_pyramid(guide, depth, valid, level, params) -> tuple[np.ndarray, np.ndarray]:
    """Fill ``depth``'s holes at this scale, the rest from the next coarser scale.

    Returns the filled depth and the mask of pixels that have a value.
    """
    radius_px, sigma_space_px, sigma_color, levels, min_weight = params
    h, w = depth.shape
    coarsest = level >= levels or min(h, w) < 2 * (2 * radius_px + 1)
    out = np.where(valid, depth, 0.0).astype(np.float32)
    holes = ~valid
    vals, den = _jbf_pass(guide, depth, valid, holes, radius_px, sigma_space_px, sigma_color)
    # Below the coarsest scale a pixel is left to the coarser scales unless some sample of
    # similar colour is near: samples of another colour would carry depth across an edge.
    ok = den > 0 if coarsest else den >= min_weight
    ys, xs = np.nonzero(holes)
    out[ys[ok], xs[ok]] = vals[ok]
    done = valid.copy()
    done[ys[ok], xs[ok]] = True
    if done.all() or coarsest:
        return out, done
    coarse, coarse_done = _jbf_pyramid(*_downsample(guide, depth, valid), level + 1, params)
    # Joint bilateral upsampling: the coarse estimates, seen at full resolution, are the samples
    # for the pixels this scale could not reach; the full-resolution colours weight them.
    up = np.repeat(np.repeat(coarse, 2, 0), 2, 1)[:h, :w]
    up_ok = np.repeat(np.repeat(coarse_done, 2, 0), 2, 1)[:h, :w]
    rest = ~done
    vals, den = _jbf_pass(guide, up, up_ok, rest, radius_px, sigma_space_px, sigma_color)
    ok = den > 0
    ys, xs = np.nonzero(rest)
    out[ys[ok], xs[ok]] = vals[ok]
    done[ys[ok], xs[ok]] = True
    return out, done


def joint_bilateral_fill(
    rgb: np.ndarray,
    depth: np.ndarray,
    radius_px: int = 4,
    sigma_space_px: float = 2.0,
    sigma_color: float = 15.0,
    levels: int = 6,
    min_weight: float = 1e-3,
) -> np.ndarray:
    """Fill holes by a joint (cross) bilateral mean of valid depths, guided by the RGB image.

    A hole pixel p gets ``sum_q w(p, q) d(q) / sum_q w(p, q)`` over valid q in the
    (2r+1) x (2r+1) window, ``w = exp(-|p - q|^2 / 2 sigma_space^2) *
    exp(-|rgb(p) - rgb(q)|^2 / 2 sigma_color^2)``, if that total weight is at least
    ``min_weight``. Other holes are filled coarse to fine: the depth (mean of valid pixels)
    and image are halved up to ``levels`` times, each scale fills what it can, and the pixels
    a scale leaves take a joint bilateral upsampling of the coarser scale's result (reach
    ~ r * 2^levels px). At the coarsest scale any valid sample in the window counts, the
    spatial weights deciding when no colour is similar (range exponent capped at 60). What no
    scale reaches (only with a handful of valid pixels) takes :func:`nearest_fill` as the last
    resort. About 0.2 s for 640 x 480 with 15% holes, and for the 640 x 360 D415 frame with
    24% holes, on 2 CPU cores.

    Args:
        rgb: (H, W, 3) uint8 image registered to the depth.
        depth: (H, W) float metres, 0 = invalid.
        radius_px: window radius in pixels (>= 1), default 4.
        sigma_space_px: spatial Gaussian sigma in pixels, default 2.0.
        sigma_color: RGB-distance Gaussian sigma in 0-255 grey levels (Euclidean over the
            three channels), default 15.
        levels: number of coarser scales (>= 0), default 6.
        min_weight: least total weight (one same-coloured sample at the window's corner
            weighs ~0.018 with the defaults) for a hole to be filled at a scale other than
            the coarsest, default 1e-3.

    Returns:
        (H, W) float32 metres; valid pixels keep their exact input value. All zeros if no
        pixel is valid.
    """
    depth = as_depth(depth)
    rgb = as_rgb(rgb, depth.shape)
    if radius_px < 1 or levels < 0:
        raise ValueError(f"need radius_px >= 1 and levels >= 0, got {radius_px}, {levels}")
    if not (sigma_space_px > 0 and sigma_color > 0):
        raise ValueError(f"sigmas must be positive, got {sigma_space_px}, {sigma_color}")
    valid = depth > 0
    if valid.all() or not valid.any():
        return depth
    guide = rgb.astype(np.float32)
    params = (radius_px, sigma_space_px, sigma_color, levels, min_weight)
    out, done = _jbf_pyramid(guide, depth, valid, 0, params)
    if not done.all():
        out = nearest_fill(np.where(done, out, 0.0).astype(np.float32))
    out[valid] = depth[valid]
    return np.maximum(out, 0.0)


@dataclass(frozen=True)
class JointBilateralFill:
    """RGB-guided cross bilateral hole fill, coarse to fine (:func:`joint_bilateral_fill`).

    Args:
        radius_px: window radius in pixels, default 4.
        sigma_space_px: spatial sigma in pixels, default 2.0.
        sigma_color: RGB sigma in grey levels, default 15.
        levels: coarser scales, default 6.
        min_weight: least total weight to fill at a finer scale, default 1e-3.
    """

    name: ClassVar[str] = "joint_bilateral"
    radius_px: int = 4
    sigma_space_px: float = 2.0
    sigma_color: float = 15.0
    levels: int = 6
    min_weight: float = 1e-3

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return joint_bilateral_fill(rgb, depth_raw, **asdict(self))
