"""Sparsifiers: make a measured-looking, holey depth map from a dense one (NYU Depth v2).

Every sparsifier is a function ``(depth, rgb, cfg, rng) -> sparse``:

- ``depth``: (H, W) float32 metres, 0 = invalid; ``rgb``: (H, W, 3) uint8 sRGB;
- ``cfg``: a :class:`SparsifyConfig`; ``rng``: the ``np.random.Generator`` of this frame, the
  only source of randomness (DESIGN.md: a frame's generator comes from ``(seed, index)``);
- returns (H, W) float32 metres: the input depth where kept, 0 in the holes. A pixel that was
  invalid in the input stays invalid.

Kinds (:func:`sparsify` dispatches on ``cfg.kind``):

- ``uniform``: keep each valid pixel with probability ``keep_prob``, or exactly
  ``num_samples`` valid pixels drawn without replacement.
- ``low_texture``: holes where the grey image has little texture (local standard deviation
  in a ``texture_window_px`` window below ``texture_std_min`` grey levels), as a passive stereo
  matcher fails on textureless surfaces, grown by ``dilate_px``.
- ``high_gradient``: holes where the relative depth gradient ``|grad d| / d`` exceeds
  ``rel_gradient_max`` per pixel, i.e. at occlusion boundaries where a structured-light or
  stereo camera loses depth (shadowed or mixed pixels), grown by ``dilate_px``.
- ``combined``: the union of the ``low_texture`` and ``high_gradient`` holes, then the
  ``uniform`` dropout on the pixels that are left.

Relation to Ma & Karaman's sparse-to-dense code (fangchangma/sparse-to-dense.pytorch,
``dataloaders/dense_to_sparse.py``): their ``UniformSampling`` keeps each valid pixel with
probability ``num_samples / n_valid`` drawn from NumPy's global generator, so the number of
samples varies and runs do not reproduce; here ``num_samples`` is an exact count and the
frame's generator is passed in. Their ``SimulatedStereo`` keeps the pixels with the strongest
RGB gradient (a percentile chosen so that about ``num_samples`` pixels survive) and then calls
``cv2.dilate`` on that keep mask without assigning the result, so the dilation it describes
("Dilatate") never happens. Here the texture measure is an absolute threshold (grey levels) and
the dilation is applied and acts on the holes; a negative ``dilate_px`` instead grows the kept
region, which is what their intended dilation of the keep mask would have done.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from realdata.registry import Registry

KINDS = ("uniform", "low_texture", "high_gradient", "combined")


@dataclass(frozen=True)
class SparsifyConfig:
    """How a dense depth map is made sparse; see the module docstring for the kinds."""

    kind: Literal["uniform", "low_texture", "high_gradient", "combined"] = "combined"
    """Which sparsifier :func:`sparsify` runs."""
    keep_prob: float = 0.9
    """Uniform dropout: probability (0-1) that a valid pixel is kept (used when
    ``num_samples`` is 0)."""
    num_samples: int = 0
    """Uniform dropout: if > 0, keep exactly this many valid pixels (all of them when fewer
    are valid) instead of using ``keep_prob``; a count of pixels."""
    texture_window_px: int = 7
    """Low texture: side of the square window, in pixels (odd, >= 3), over which the local
    standard deviation of the grey image is taken (like a stereo matching window)."""
    texture_std_min: float = 1.5
    """Low texture: a pixel whose local grey standard deviation is below this, in grey levels
    of the 0-255 sRGB grey image (0.299 R + 0.587 G + 0.114 B), becomes a hole. With the
    defaults, 3-17% of the valid pixels of three NYU frames (Metric3D's demo) become holes
    before the dilation, 9-20% after it."""
    rel_gradient_max: float = 0.05
    """High gradient: a pixel whose relative depth gradient ``|grad d| / d`` (central
    differences, metres per metre per pixel, i.e. 1/px) exceeds this becomes a hole. A depth
    step from 1.0 to 1.2 m gives 0.08-0.1 on the two pixels beside it; a plane at 1 m tilted
    80 degrees from frontal under NYU's 519 px focal length gives about 0.011."""
    dilate_px: int = 2
    """Low texture and high gradient: holes are grown by this many pixels (a square
    ``2 r + 1`` structuring element, i.e. Chebyshev distance ``r``); negative values shrink
    the holes by ``|r|`` pixels instead (grow the kept region); 0 leaves them as found."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r} is not one of {KINDS}")
        if not 0.0 <= self.keep_prob <= 1.0:
            raise ValueError(f"keep_prob must be in [0, 1], got {self.keep_prob}")
        if self.num_samples < 0:
            raise ValueError(f"num_samples must be >= 0, got {self.num_samples}")
        if self.texture_window_px < 3 or self.texture_window_px % 2 == 0:
            raise ValueError(
                f"texture_window_px must be odd and >= 3, got {self.texture_window_px}"
            )
        if self.texture_std_min < 0:
            raise ValueError(f"texture_std_min must be >= 0, got {self.texture_std_min}")
        if self.rel_gradient_max <= 0:
            raise ValueError(f"rel_gradient_max must be > 0, got {self.rel_gradient_max}")


# ----------------------------------------------------------------------------- helpers


def _check(depth: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    depth = np.asarray(depth, dtype=np.float32)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {depth.shape}")
    if rgb.shape != (*depth.shape, 3) or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be {(*depth.shape, 3)} uint8, got {rgb.shape} {rgb.dtype}")
    return depth


def _apply(depth: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """(H, W) float32 metres: ``depth`` where ``keep`` and valid, else 0."""
    return np.where(keep & (depth > 0), depth, 0.0).astype(np.float32)


def grey_image(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 sRGB -> (H, W) float32 grey levels 0-255 (Rec. 601 luma weights)."""
    rgb = rgb.astype(np.float32)
    return 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]


def local_std(grey: np.ndarray, window_px: int) -> np.ndarray:
    """(H, W) float32 standard deviation of ``grey`` over a ``window_px`` square window.

    Borders are mirrored (OpenCV ``BORDER_REFLECT``); the unit is that of ``grey``.
    """
    g = grey.astype(np.float64)
    k = (window_px, window_px)
    mean = cv2.boxFilter(g, -1, k, borderType=cv2.BORDER_REFLECT)
    mean_sq = cv2.boxFilter(g * g, -1, k, borderType=cv2.BORDER_REFLECT)
    return np.sqrt(np.maximum(mean_sq - mean * mean, 0.0)).astype(np.float32)


def relative_depth_gradient(depth: np.ndarray) -> np.ndarray:
    """(H, W) float32 ``|grad d| / d`` in 1/px, by central differences; 0 where undefined.

    Undefined: the pixel or one of its four neighbours is invalid (0), so the edges of
    existing holes do not count as depth steps. Image borders repeat the edge pixel.
    """
    d = np.pad(depth.astype(np.float64), 1, mode="edge")
    v = d > 0
    gx = 0.5 * (d[1:-1, 2:] - d[1:-1, :-2])
    gy = 0.5 * (d[2:, 1:-1] - d[:-2, 1:-1])
    ok = v[1:-1, 1:-1] & v[1:-1, 2:] & v[1:-1, :-2] & v[2:, 1:-1] & v[:-2, 1:-1]
    centre = np.where(ok, d[1:-1, 1:-1], 1.0)
    return np.where(ok, np.hypot(gx, gy) / centre, 0.0).astype(np.float32)


def grow_holes(holes: np.ndarray, dilate_px: int) -> np.ndarray:
    """(H, W) bool holes dilated by ``dilate_px`` pixels (square element of side 2 r + 1).

    Negative ``dilate_px`` erodes the holes by ``|dilate_px|`` pixels instead. Outside the
    image counts as "not a hole" for the dilation and as "a hole" for the erosion, so
    neither step invents or loses holes at the border.
    """
    if dilate_px == 0:
        return holes.copy()
    r = abs(dilate_px)
    kernel = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
    h = holes.astype(np.uint8)
    if dilate_px > 0:
        out = cv2.dilate(h, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    else:
        out = cv2.erode(h, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=1)
    return out.astype(bool)


def low_texture_holes(rgb: np.ndarray, cfg: SparsifyConfig) -> np.ndarray:
    """(H, W) bool: where the grey image is textureless, grown by ``cfg.dilate_px``."""
    std = local_std(grey_image(rgb), cfg.texture_window_px)
    return grow_holes(std < cfg.texture_std_min, cfg.dilate_px)


def high_gradient_holes(depth: np.ndarray, cfg: SparsifyConfig) -> np.ndarray:
    """(H, W) bool: where the relative depth gradient is high, grown by ``cfg.dilate_px``."""
    return grow_holes(relative_depth_gradient(depth) > cfg.rel_gradient_max, cfg.dilate_px)


def uniform_keep(valid: np.ndarray, cfg: SparsifyConfig, rng: np.random.Generator) -> np.ndarray:
    """(H, W) bool subset of ``valid``: ``num_samples`` pixels exactly, or each at ``keep_prob``."""
    if cfg.num_samples > 0:
        idx = np.flatnonzero(valid)
        chosen = rng.choice(idx, size=min(cfg.num_samples, idx.size), replace=False)
        keep = np.zeros(valid.size, dtype=bool)
        keep[chosen] = True
        return keep.reshape(valid.shape)
    return valid & (rng.random(valid.shape) < cfg.keep_prob)


# ----------------------------------------------------------------------------- sparsifiers


def uniform(
    depth: np.ndarray, rgb: np.ndarray, cfg: SparsifyConfig, rng: np.random.Generator
) -> np.ndarray:
    """Keep valid pixels at random (``keep_prob`` or exactly ``num_samples``); (H, W) m."""
    depth = _check(depth, rgb)
    return _apply(depth, uniform_keep(depth > 0, cfg, rng))


def low_texture(
    depth: np.ndarray, rgb: np.ndarray, cfg: SparsifyConfig, rng: np.random.Generator
) -> np.ndarray:
    """Holes where the RGB image is textureless, dilated; deterministic (``rng`` unused)."""
    depth = _check(depth, rgb)
    return _apply(depth, ~low_texture_holes(rgb, cfg))


def high_gradient(
    depth: np.ndarray, rgb: np.ndarray, cfg: SparsifyConfig, rng: np.random.Generator
) -> np.ndarray:
    """Holes along depth steps (high relative gradient), dilated; deterministic (``rng`` unused)."""
    depth = _check(depth, rgb)
    return _apply(depth, ~high_gradient_holes(depth, cfg))


def combined(
    depth: np.ndarray, rgb: np.ndarray, cfg: SparsifyConfig, rng: np.random.Generator
) -> np.ndarray:
    """Low-texture holes | high-gradient holes, then uniform dropout of what is left; (H, W) m."""
    depth = _check(depth, rgb)
    holes = low_texture_holes(rgb, cfg) | high_gradient_holes(depth, cfg)
    left = (depth > 0) & ~holes
    return _apply(depth, uniform_keep(left, cfg, rng))


SPARSIFIERS: Registry[Callable[..., np.ndarray]] = Registry(
    "sparsifier",
    {
        "uniform": uniform,
        "low_texture": low_texture,
        "high_gradient": high_gradient,
        "combined": combined,
    },
)


def sparsify(
    depth: np.ndarray, rgb: np.ndarray, cfg: SparsifyConfig, rng: np.random.Generator
) -> np.ndarray:
    """Run the sparsifier ``cfg.kind``: (H, W) float32 m depth, (H, W, 3) uint8 rgb -> (H, W) m.

    The result is the input depth where kept and 0 in the holes; the same ``cfg``, inputs and
    generator state give the same result.
    """
    return SPARSIFIERS.lookup(cfg.kind)(depth, rgb, cfg, rng)
