"""The parametric artifact model: fast, vectorised, every effect a named parameter.

Effects, in the order applied:

1. range limits: no depth nearer than ``min_depth_m`` or farther than ``max_depth_m``;
2. holes along depth discontinuities (the stereo matcher fails where its window straddles an
   occlusion boundary), a band of spatially varying width;
3. specular dropout on metal near the mirror direction of the projector or a light (the
   imagers saturate), dropout on smooth metal anywhere (the dots are reflected away), and
   grazing-angle dropout; drawn as spatially correlated blobs, not salt and pepper;
4. depth noise of a stereo camera: Gaussian noise of ``disparity_noise_px`` in disparity,
   quantised to ``subpixel_px``, so ``sigma_z = z^2 * s / (f * B)`` (Intel's RMS formula).

Randomness only from the generator passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.special import ndtr

from realdata.camera import backproject
from synth.artifacts import GeometryPasses, SensorView


@dataclass(frozen=True)
class ParametricConfig:
    """Parameters of the parametric artifact model, each with its unit."""

    min_depth_m: float = 0.3
    """Nearest measurable depth, metres (D415: about 0.3 m at full resolution)."""
    max_depth_m: float = 6.0
    """Farthest reported depth, metres."""
    edge_threshold_rel: float = 0.04
    """Depth jump between neighbouring pixels, as a fraction of depth, that is a discontinuity."""
    edge_band_px: float = 1.5
    """Mean half-width of the hole band along discontinuities, pixels of the output image."""
    edge_band_jitter: float = 0.8
    """Relative spatial variation of the band width (0 = constant width)."""
    specular_lobe_deg: float = 8.0
    """Half-width of the saturation lobe around the mirror direction at roughness 0, degrees."""
    specular_lobe_per_roughness_deg: float = 40.0
    """Widening of that lobe per unit roughness, degrees."""
    specular_dropout: float = 0.9
    """Dropout probability at the centre of the lobe on a fully metallic surface."""
    smooth_metal_dropout: float = 0.2
    """Dropout probability on metal at roughness 0 anywhere (dots reflected away); falls
    linearly to 0 at ``smooth_metal_roughness``."""
    smooth_metal_roughness: float = 0.5
    """Roughness at and above which metal scatters enough dots back to be matched."""
    grazing_start_deg: float = 70.0
    """Angle between the view ray and the surface normal where grazing dropout starts, degrees."""
    grazing_full_deg: float = 88.0
    """Angle at which grazing dropout is certain, degrees."""
    dropout_blob_px: float = 2.0
    """Correlation length of the dropout field, pixels (0 = independent pixels)."""
    disparity_noise_px: float = 0.08
    """Standard deviation of the disparity error, IR pixels (Intel's subpixel figure s)."""
    subpixel_px: float = 1.0 / 32.0
    """Disparity quantisation step, IR pixels (D400: 1/32)."""
    ir_width_px: int = 1280
    """Width of the IR depth stream; disparity noise and quantisation are in its pixels."""


def _correlated_uniform(
    shape: tuple[int, int], blob_px: float, rng: np.random.Generator
) -> np.ndarray:
    """(H, W) float64 field, uniform on [0, 1] at each pixel, correlated over ``blob_px``."""
    g = rng.standard_normal(shape)
    if blob_px > 0:
        g = cv2.GaussianBlur(g, (0, 0), sigmaX=blob_px, borderType=cv2.BORDER_REFLECT)
        g /= max(float(g.std()), 1e-12)
    return ndtr(g)


def discontinuities(depth: np.ndarray, threshold_rel: float) -> np.ndarray:
    """(H, W) bool: pixels next to a relative depth jump > ``threshold_rel``, or to no surface."""
    d = depth.astype(np.float64)
    valid = d > 0
    edge = np.zeros(d.shape, bool)
    for axis in (0, 1):
        a = np.moveaxis(d, axis, 0)
        va = np.moveaxis(valid, axis, 0)
        jump = np.abs(a[1:] - a[:-1]) > threshold_rel * np.maximum(a[1:], a[:-1])
        jump |= va[1:] != va[:-1]
        e = np.moveaxis(edge, axis, 0)
        e[1:] |= jump
        e[:-1] |= jump
    return edge & valid


def edge_holes(depth: np.ndarray, cfg: ParametricConfig, rng: np.random.Generator) -> np.ndarray:
    """(H, W) bool: pixels lost along depth discontinuities."""
    edge = discontinuities(depth, cfg.edge_threshold_rel)
    if not edge.any() or cfg.edge_band_px <= 0:
        return edge if cfg.edge_band_px > 0 else np.zeros_like(edge)
    dist = cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, 3)
    u = _correlated_uniform(depth.shape, 3.0, rng)
    band = cfg.edge_band_px * (1.0 + cfg.edge_band_jitter * (2.0 * u - 1.0))
    return dist <= band


def dropout_probability(
    points: np.ndarray, passes: GeometryPasses, sensor: SensorView, cfg: ParametricConfig
) -> np.ndarray:
    """(H, W) float64 probability that a pixel is lost to specular or grazing effects.

    Args:
        points: (H, W, 3) camera-frame points of the true surface, metres.
    """
    n = passes.normals.astype(np.float64)
    v = points / np.maximum(np.linalg.norm(points, axis=-1, keepdims=True), 1e-12)
    cos_view = np.clip(-(v * n).sum(-1), -1.0, 1.0)
    mirror = v + 2.0 * cos_view[..., None] * n  # reflected view ray, leaving the surface
    metallic = passes.metallic.astype(np.float64)
    rough = passes.roughness.astype(np.float64)
    lobe = np.deg2rad(cfg.specular_lobe_deg + cfg.specular_lobe_per_roughness_deg * rough)
    keep = np.ones(points.shape[:2])
    for source in (sensor.projector_m, *sensor.lights_m):
        to_src = np.asarray(source, np.float64) - points
        to_src /= np.maximum(np.linalg.norm(to_src, axis=-1, keepdims=True), 1e-12)
        angle = np.arccos(np.clip((mirror * to_src).sum(-1), -1.0, 1.0))
        keep *= 1.0 - cfg.specular_dropout * metallic * np.exp(-((angle / lobe) ** 2))
    smooth = np.clip(1.0 - rough / max(cfg.smooth_metal_roughness, 1e-6), 0.0, 1.0)
    keep *= 1.0 - cfg.smooth_metal_dropout * metallic * smooth
    view_angle = np.rad2deg(np.arccos(np.clip(cos_view, 0.0, 1.0)))
    span = max(cfg.grazing_full_deg - cfg.grazing_start_deg, 1e-6)
    keep *= 1.0 - np.clip((view_angle - cfg.grazing_start_deg) / span, 0.0, 1.0)
    return 1.0 - keep


def stereo_noise(
    depth: np.ndarray, sensor: SensorView, cfg: ParametricConfig, rng: np.random.Generator
) -> np.ndarray:
    """(H, W) float32 depth with disparity-domain Gaussian noise and quantisation, metres.

    ``sigma_z = z^2 * s / (f * B)`` with ``f`` the IR stream's focal length in pixels.
    """
    intr = sensor.intrinsics
    f_ir = intr.fx * cfg.ir_width_px / intr.width
    fb = f_ir * sensor.baseline_m
    valid = depth > 0
    disp = np.where(valid, fb / np.where(valid, depth, 1.0), 0.0)
    disp = disp + rng.standard_normal(depth.shape) * cfg.disparity_noise_px
    if cfg.subpixel_px > 0:
        disp = np.round(disp / cfg.subpixel_px) * cfg.subpixel_px
    ok = valid & (disp > 0)
    return np.where(ok, fb / np.where(ok, disp, 1.0), 0.0).astype(np.float32)


def degrade(
    passes: GeometryPasses, sensor: SensorView, cfg: ParametricConfig, rng: np.random.Generator
) -> np.ndarray:
    """Simulated measured depth of one view.

    Args:
        passes: true depth, normals, ids and material passes, (H, W).
        sensor: projector and light positions in the camera frame, baseline, intrinsics.
        cfg: the model's parameters.
        rng: the only source of randomness.

    Returns:
        (H, W) float32 metres, 0 where the sensor would report no depth.
    """
    depth = passes.depth.astype(np.float32)
    h, w = depth.shape
    if (sensor.intrinsics.height, sensor.intrinsics.width) != (h, w):
        raise ValueError(f"passes {w}x{h} do not match intrinsics {sensor.intrinsics}")
    points = backproject(depth.astype(np.float64), sensor.intrinsics)
    lost = (depth < cfg.min_depth_m) | (depth > cfg.max_depth_m)
    lost |= edge_holes(depth, cfg, rng)
    p = dropout_probability(points, passes, sensor, cfg)
    lost |= _correlated_uniform((h, w), cfg.dropout_blob_px, rng) < p
    noisy = stereo_noise(depth, sensor, cfg, rng)
    out = np.where(lost | (depth <= 0), 0.0, noisy).astype(np.float32)
    out[(out < cfg.min_depth_m) | (out > cfg.max_depth_m)] = 0.0
    return out
