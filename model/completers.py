"""Depth completers behind one call: ``complete(rgb, depth_raw, camera) -> depth``.

The network and every classical baseline are used alike by evaluation. Arrays: ``rgb``
(H, W, 3) uint8, ``depth_raw`` (H, W) float32 metres with 0 = invalid, result (H, W) float32
metres, never negative, never NaN, all zeros when no pixel is valid.

Classical completers (each a plain function and a class with ``name`` and ``complete``):

- ``input``: the raw depth as it is; ``nearest``: nearest valid pixel (:func:`nearest_fill`);
- ``telea``: OpenCV Telea inpainting in uint16 millimetres (:func:`telea_fill`);
- ``ip_basic``: IP-Basic ``fill_in_fast`` of Ku et al. 2018 (:func:`ip_basic_fill`);
- ``colorization``: Levin et al. colorization fill of the NYU Depth v2 toolbox
  (:func:`colorization_fill`);
- ``joint_bilateral``: RGB-guided cross bilateral average, coarse to fine
  (:func:`joint_bilateral_fill`).

Choose one by name with :func:`get_completer`; :func:`fill_depth` is the call the training
data pipeline uses to make the network's input fill.
"""

from __future__ import annotations

import math
from typing import Protocol

import cv2
import numpy as np
import scipy.sparse
import scipy.sparse.linalg
from scipy import ndimage

from realdata.camera import CameraInfo


class Completer(Protocol):
    name: str

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        """(H, W, 3) uint8, (H, W) float32 m (0 = invalid) -> (H, W) float32 m."""
        ...


# --------------------------------------------------------------------------- validation


def as_depth(depth: np.ndarray, what: str = "depth") -> np.ndarray:
    """A float32 copy of an (H, W) floating depth map in metres with invalid pixels set to 0.

    Invalid = not finite or <= 0. Integer arrays are refused: they are usually millimetres.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f"{what}: expected an (H, W) array in metres, got shape {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(
            f"{what}: expected a floating (H, W) array in metres (float32), got dtype "
            f"{depth.dtype}; convert integer millimetres with depth_mm * 1e-3"
        )
    out = depth.astype(np.float32, copy=True)
    out[~(np.isfinite(out) & (out > 0))] = 0.0
    return out


def _as_rgb(rgb: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Check an (H, W, 3) uint8 image of the depth map's size."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[:2] != tuple(shape):
        raise ValueError(
            f"rgb: expected shape ({shape[0]}, {shape[1]}, 3) to match the depth, got {rgb.shape}"
        )
    if rgb.dtype != np.uint8:
        raise ValueError(f"rgb: expected dtype uint8, got {rgb.dtype}")
    return rgb


# --------------------------------------------------------------------------- nearest


def nearest_fill(depth: np.ndarray) -> np.ndarray:
    """(H, W) float metres, 0 = invalid -> every invalid pixel takes its nearest valid value.

    Nearest in the image, Euclidean distance; valid pixels keep their value. Returns float32;
    all zeros if no pixel is valid.

    >>> nearest_fill(np.array([[0, 2.0, 0, 0, 5.0]], np.float32)).tolist()
    [[2.0, 2.0, 2.0, 5.0, 5.0]]
    """
    depth = as_depth(depth)
    valid = depth > 0
    if valid.all() or not valid.any():
        return depth
    idx = ndimage.distance_transform_edt(~valid, return_distances=False, return_indices=True)
    return depth[idx[0], idx[1]]


class RawInput:
    """The measured depth as it is (holes stay 0): the acquisition error of the paper's row 1."""

    name = "input"

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return as_depth(depth_raw, "depth_raw")


class NearestFill:
    """Each hole takes the depth of the nearest valid pixel (Euclidean, in the image)."""

    name = "nearest"

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return nearest_fill(depth_raw)


# --------------------------------------------------------------------------- Telea


def telea_fill(depth: np.ndarray, radius_px: int = 5) -> np.ndarray:
    """Fill holes by OpenCV's Telea inpainting (fast marching), computed in uint16 millimetres.

    Args:
        depth: (H, W) float metres, 0 = invalid.
        radius_px: inpainting neighbourhood radius in pixels (``cv2.inpaint``'s
            ``inpaintRadius``), default 5.

    Returns:
        (H, W) float32 metres. Valid pixels keep their exact input value; holes are filled to
        1 mm resolution. All zeros if no pixel is valid.

    ``cv2.inpaint`` on float32 *metres* is badly wrong, not merely imprecise: on the real D415
    frame of ``bench/completer_traps.py`` its hole values spanned -2.0 to +9.4 m (mean abs
    error 0.92 m, 43% negative) where uint16 mm was off by 1.26 mm. Hence the round trip
    through millimetres. (float32 *mm* is as accurate, 1.27 mm, with per-pixel jitter of about
    +-1.4 mm on a flat plane; uint16 quantises to 1 mm and there biased the holes by +0.5 mm.)
    Depths above 65.535 m saturate in the holes' estimates only.
    """
    depth = as_depth(depth)
    if radius_px < 1:
        raise ValueError(f"radius_px must be >= 1, got {radius_px}")
    valid = depth > 0
    if valid.all() or not valid.any():
        return depth
    mm = np.clip(np.rint(depth * 1000.0), 0, 65535).astype(np.uint16)
    holes = (~valid).astype(np.uint8)
    filled = cv2.inpaint(mm, holes, float(radius_px), cv2.INPAINT_TELEA)
    out = filled.astype(np.float32) / np.float32(1000.0)
    out[valid] = depth[valid]
    return out


class TeleaFill:
    """Telea inpainting of the holes in uint16 mm (:func:`telea_fill`).

    Args:
        radius_px: inpainting radius in pixels, default 5.
    """

    name = "telea"

    def __init__(self, radius_px: int = 5):
        self.radius_px = radius_px

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return telea_fill(depth_raw, radius_px=self.radius_px)


# --------------------------------------------------------------------------- IP-Basic

# Kernels of kujason/ip_basic ip_basic/depth_map_utils.py.
FULL_KERNEL_5 = np.ones((5, 5), np.uint8)
FULL_KERNEL_7 = np.ones((7, 7), np.uint8)
FULL_KERNEL_31 = np.ones((31, 31), np.uint8)
DIAMOND_KERNEL_5 = np.array(
    [
        [0, 0, 1, 0, 0],
        [0, 1, 1, 1, 0],
        [1, 1, 1, 1, 1],
        [0, 1, 1, 1, 0],
        [0, 0, 1, 0, 0],
    ],
    dtype=np.uint8,
)


def ip_basic_fill(
    depth: np.ndarray,
    max_depth: float = 100.0,
    custom_kernel: np.ndarray = DIAMOND_KERNEL_5,
    extrapolate: bool = False,
    blur_type: str = "bilateral",
    scale: float = 1.0,
) -> np.ndarray:
    """IP-Basic ``fill_in_fast`` (Ku et al. 2018, "In Defense of Classical Image Processing").

    A port of ``fill_in_fast`` in kujason/ip_basic ``ip_basic/depth_map_utils.py`` with its
    constants, which are tuned for KITTI lidar in metres: invert valid depths (> 0.1) as
    ``max_depth - d``, dilate with ``custom_kernel``, close with a 5x5 full kernel, fill empty
    pixels (< 0.1) by a 7x7 full dilation, optionally extend the top pixel of every column to
    the top of the image and dilate 31x31, median blur 5, then bilateral (d=5,
    sigmaColor=1.5, sigmaSpace=2.0) or masked 5x5 Gaussian blur, and invert back.

    Args:
        depth: (H, W) float metres, 0 = invalid.
        max_depth: inversion offset in the units of ``depth * scale`` (default 100.0, the
            original's KITTI value). Depths >= ``max_depth - 0.1`` are lost.
        custom_kernel: (k, k) uint8 kernel of the first dilation (default 5x5 diamond).
        extrapolate: the original's KITTI option to extend each column's top pixel upwards.
        blur_type: ``"bilateral"`` (default, the original's recommendation) or ``"gaussian"``.
        scale: an addition to the original: depth is multiplied by it before the pipeline
            and divided after (e.g. 10 puts a 0.4 m bench scene in KITTI-like numbers).

    Returns:
        (H, W) float32 metres. Valid pixels are *not* kept: the dilation and the blurs change
        them too. Holes wider than the dilations reach (about 7 px) stay 0 unless
        ``extrapolate``. Unlike the original, pixels the pipeline leaves below its 0.1
        threshold come back as 0 (the original returns their inverted-domain value) and
        nothing is negative.

    The trap: ``sigmaColor=1.5`` is in inverted-depth units. With ``max_depth=100`` valid
    pixels sit near 99.6 and empty ones at 0, so the bilateral never mixes them; with a small
    ``max_depth`` (e.g. 1.0 for a 0.4 m scene: valid ~0.6, empty 0) the empty pixels get
    weight and are averaged in, dragging the inverted value towards 0, i.e. the depth towards
    ``max_depth``, near every remaining hole. Keep the default or scale the input instead.
    """
    depth = as_depth(depth)
    if blur_type not in ("bilateral", "gaussian"):
        raise ValueError(f"blur_type must be 'bilateral' or 'gaussian', got {blur_type!r}")
    if not scale > 0:
        raise ValueError(f"scale must be positive, got {scale}")
    depth_map = depth * np.float32(scale)

    # Invert
    valid_pixels = depth_map > 0.1
    depth_map[valid_pixels] = max_depth - depth_map[valid_pixels]

    # Dilate
    depth_map = cv2.dilate(depth_map, custom_kernel)

    # Hole closing
    depth_map = cv2.morphologyEx(depth_map, cv2.MORPH_CLOSE, FULL_KERNEL_5)

    # Fill empty spaces with dilated values
    empty_pixels = depth_map < 0.1
    dilated = cv2.dilate(depth_map, FULL_KERNEL_7)
    depth_map[empty_pixels] = dilated[empty_pixels]

    if extrapolate:
        top_row_pixels = np.argmax(depth_map > 0.1, axis=0)
        top_pixel_values = depth_map[top_row_pixels, np.arange(depth_map.shape[1])]
        rows = np.arange(depth_map.shape[0])[:, None]
        above = rows < top_row_pixels[None, :]
        depth_map = np.where(above, top_pixel_values[None, :], depth_map).astype(np.float32)
        empty_pixels = depth_map < 0.1
        dilated = cv2.dilate(depth_map, FULL_KERNEL_31)
        depth_map[empty_pixels] = dilated[empty_pixels]

    # Median blur
    depth_map = cv2.medianBlur(depth_map, 5)

    # Bilateral or Gaussian blur
    if blur_type == "bilateral":
        depth_map = cv2.bilateralFilter(depth_map, 5, 1.5, 2.0)
    else:
        valid_pixels = depth_map > 0.1
        blurred = cv2.GaussianBlur(depth_map, (5, 5), 0)
        depth_map[valid_pixels] = blurred[valid_pixels]

    # Invert
    valid_pixels = depth_map > 0.1
    out = np.zeros_like(depth_map)
    out[valid_pixels] = (max_depth - depth_map[valid_pixels]) / scale
    return np.maximum(out, 0.0).astype(np.float32)


class IPBasicFill:
    """IP-Basic ``fill_in_fast`` (:func:`ip_basic_fill`).

    Args:
        max_depth: inversion offset, default 100.0 (KITTI metres; see the trap documented in
            :func:`ip_basic_fill` before lowering it).
        blur_type: ``"bilateral"`` (default) or ``"gaussian"``.
        extrapolate: extend each column's top pixel upwards, default False.
        scale: multiply depth by this before the pipeline, divide after; default 1.0.
    """

    name = "ip_basic"

    def __init__(
        self,
        max_depth: float = 100.0,
        blur_type: str = "bilateral",
        extrapolate: bool = False,
        scale: float = 1.0,
    ):
        self.max_depth = max_depth
        self.blur_type = blur_type
        self.extrapolate = extrapolate
        self.scale = scale

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return ip_basic_fill(
            depth_raw,
            max_depth=self.max_depth,
            extrapolate=self.extrapolate,
            blur_type=self.blur_type,
            scale=self.scale,
        )


# --------------------------------------------------------------------------- colorization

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


def colorization_fill(
    rgb: np.ndarray, depth: np.ndarray, alpha: float = 1.0, tol: float = 1e-3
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
    valid pixels within ``ceil(ln tol / ln(1 / (1 + alpha)))`` px of one (10 px for the
    defaults) are unknowns; valid pixels further out are fixed at their measurement. On the
    D415 frame of ``bench/completer_traps.py`` the result differs from the full toolbox system
    by < 1e-6 m even with tol = 1e-2. Measured on a 2-core CPU (shared, load ~1.5): 640 x 480
    with 15% holes in blobs 1.0-1.2 s, the D415 640 x 360 frame with 24% holes ~1.4 s (the
    full system with spsolve's defaults: ~9 s at 640 x 480).

    Args:
        rgb: (H, W, 3) uint8 image registered to the depth.
        depth: (H, W) float metres, 0 = invalid.
        alpha: weight of the measurement at valid pixels (> 0), default 1 as in the toolbox.
        tol: relative truncation of the band of valid unknowns (0 < tol < 1), default 1e-3.

    Returns:
        (H, W) float32 metres; valid pixels keep their exact input value, holes are filled.
        All zeros if no pixel is valid.
    """
    depth = as_depth(depth)
    rgb = _as_rgb(rgb, depth.shape)
    if not alpha > 0:
        raise ValueError(f"alpha must be positive (the system is singular at 0), got {alpha}")
    if not 0 < tol < 1:
        raise ValueError(f"tol must be in (0, 1), got {tol}")
    valid = depth > 0
    if valid.all() or not valid.any():
        return depth
    h, w = depth.shape
    band = math.ceil(math.log(tol) / math.log(1.0 / (1.0 + alpha)))
    holes = ~valid
    unknown = cv2.dilate(holes.astype(np.uint8), np.ones((2 * band + 1,) * 2, np.uint8)) > 0
    n = int(unknown.sum())
    index = np.full((h, w), -1, np.int64)
    index[unknown] = np.arange(n)

    weights, inside = _colorization_weights(_gray(rgb))
    d64 = depth.astype(np.float64)
    rows, cols, vals = [], [], []
    rhs = np.where(valid, alpha * d64, 0.0)[unknown]
    diag = np.where(valid, 1.0 + alpha, 1.0)[unknown]
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    vals.append(diag)
    ys, xs = np.nonzero(unknown)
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
        np.add.at(rhs, src[~free], wk[~free] * d64[ny[~free], nx[~free]])
    a = scipy.sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    # The pattern is symmetric and A is diagonally dominant: minimum degree on A^T + A and no
    # pivoting is stable and ~1.6x faster than spsolve's default (COLAMD, partial pivoting).
    lu = scipy.sparse.linalg.splu(
        a.tocsc(),
        permc_spec="MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )
    x = lu.solve(rhs)
    out = depth.copy()
    out[holes] = np.maximum(x[index[holes]], 0.0)
    return out


class ColorizationFill:
    """Levin et al. colorization fill of the NYU toolbox (:func:`colorization_fill`).

    Args:
        alpha: weight of the measurement at valid pixels, default 1.0.
        tol: truncation of the solved band, default 1e-3.
    """

    name = "colorization"

    def __init__(self, alpha: float = 1.0, tol: float = 1e-3):
        self.alpha = alpha
        self.tol = tol

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return colorization_fill(rgb, depth_raw, alpha=self.alpha, tol=self.tol)


# --------------------------------------------------------------------------- joint bilateral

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
    rgb = _as_rgb(rgb, depth.shape)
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


class JointBilateralFill:
    """RGB-guided cross bilateral hole fill, coarse to fine (:func:`joint_bilateral_fill`).

    Args:
        radius_px: window radius in pixels, default 4.
        sigma_space_px: spatial sigma in pixels, default 2.0.
        sigma_color: RGB sigma in grey levels, default 15.
        levels: coarser scales, default 6.
        min_weight: least total weight to fill at a finer scale, default 1e-3.
    """

    name = "joint_bilateral"

    def __init__(
        self,
        radius_px: int = 4,
        sigma_space_px: float = 2.0,
        sigma_color: float = 15.0,
        levels: int = 6,
        min_weight: float = 1e-3,
    ):
        self.radius_px = radius_px
        self.sigma_space_px = sigma_space_px
        self.sigma_color = sigma_color
        self.levels = levels
        self.min_weight = min_weight

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return joint_bilateral_fill(
            rgb,
            depth_raw,
            radius_px=self.radius_px,
            sigma_space_px=self.sigma_space_px,
            sigma_color=self.sigma_color,
            levels=self.levels,
            min_weight=self.min_weight,
        )


# --------------------------------------------------------------------------- registry

COMPLETERS: dict[str, type] = {
    c.name: c
    for c in (RawInput, NearestFill, TeleaFill, IPBasicFill, ColorizationFill, JointBilateralFill)
}


def get_completer(name: str, **params) -> Completer:
    """The completer registered as ``name``, built with ``params`` (its constructor keywords)."""
    try:
        cls = COMPLETERS[name]
    except KeyError:
        raise ValueError(
            f"unknown completer {name!r}; known: {', '.join(sorted(COMPLETERS))}"
        ) from None
    return cls(**params)


FILLS = ("none", "nearest", "telea", "ip_basic", "colorization", "joint_bilateral")
"""Names :func:`fill_depth` accepts: ``none`` (holes stay 0) and the filling completers."""


def fill_depth(name: str, rgb: np.ndarray, depth_raw: np.ndarray) -> np.ndarray:
    """The network's input fill: (H, W, 3) uint8, (H, W) float m -> (H, W) float32 m.

    ``name`` is one of :data:`FILLS`, each completer with its default parameters; ``"none"``
    returns a copy of ``depth_raw`` (invalid pixels as 0). Only the holes are filled: measured
    pixels keep their measured depth even where the completer changes them (IP-Basic's
    dilations and blurs do), so the network corrects the measurement, not a blurred copy.
    """
    if name not in FILLS:
        raise ValueError(f"unknown fill {name!r}; known: {', '.join(FILLS)}")
    depth = as_depth(depth_raw, "depth_raw")
    _as_rgb(rgb, depth.shape)
    if name == "none":
        return depth
    out = get_completer(name).complete(rgb, depth, None)  # type: ignore[arg-type]
    measured = depth > 0
    out[measured] = depth[measured]
    return out
