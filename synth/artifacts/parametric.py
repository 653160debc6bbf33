"""The parametric artifact model: fast, vectorised, every effect a named parameter.

Effects, in the order applied (each a field of :class:`ParametricConfig`, with its unit):

1. range limits: no depth nearer than ``min_depth_m`` or farther than ``max_depth_m``;
2. occlusion: pixels the left or right IR imager or the projector cannot see (the true depth
   reprojected into each with a z-test) are holes; optionally (``stereo_view_bounds``) also
   those whose surface falls outside either imager's image: the unmatched band at the left
   of a RealSense depth image, about ``fx * B / z`` pixels wide;
3. holes along depth discontinuities (the matcher's window straddles an occlusion boundary),
   a band of spatially varying width, and flying pixels just outside it: depths between the
   two sides of the edge;
4. specular dropout on metal near the mirror direction of the projector or a light (the
   imagers saturate), dropout on smooth metal anywhere (the dots are reflected away), and
   grazing-angle dropout; drawn as spatially correlated blobs, not salt and pepper;
5. multipath "dents": on smooth metal, depth pulled toward the mirrored geometry (the
   reflection of a part seen in a metal table reads as a dent in the table);
6. depth noise of a stereo camera in the disparity domain: per-pixel Gaussian noise of
   ``disparity_noise_px`` (so ``sigma_z = z^2 * s / (f * B)``, Intel's RMS formula) plus a
   spatially correlated (blob) error, quantised to ``subpixel_px``;
7. optional camera-side post-processing (:mod:`synth.artifacts.postprocess`): the RealSense
   spatial and hole-filling filters.

Random fields are drawn on a coarse grid and resized (a correlated field costs a fraction of
a full-resolution one), so the model runs at over 30 frames/s at 640x360 on one core
(``bench/artifacts.py``: 34 frames/s by CPU time, 31 by wall clock on a shared 2-core
machine). Randomness only from the generator passed in.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.special import ndtr

from realdata.camera import Intrinsics, pixel_rays
from synth.artifacts import GeometryPasses, SensorView
from synth.artifacts.postprocess import PostprocessConfig, postprocess


@dataclass(frozen=True)
class ParametricConfig:
    """Parameters of the parametric artifact model, each with its unit."""

    min_depth_m: float = 0.3
    """Nearest measurable depth, metres (D415: about 0.3 m at full resolution)."""
    max_depth_m: float = 6.0
    """Farthest reported depth, metres."""
    stereo_occlusion: bool = True
    """Holes where the left or the right IR imager cannot see the surface."""
    stereo_view_bounds: bool = False
    """Holes where a pixel's surface falls outside the left or the right IR imager's image
    (imagers of the output's intrinsics): the band at the left of a RealSense depth image
    that the right imager does not see, ``fx * B / z`` pixels wide in the left imager's
    frame, ``fx * (x_left + B) / z`` in the colour camera's (the D415 at 320 px wide and
    0.5 m: about 32 px). Off by default, so datasets made before re-degrade as they were."""
    projector_occlusion: bool = True
    """Holes where the projector's dots cannot reach the surface (its shadow)."""
    occlusion_tolerance_px: float = 0.5
    """A point is hidden when a nearer surface covers its reprojection by more than this,
    pixels of the output image."""
    edge_threshold_rel: float = 0.04
    """Depth jump between neighbouring pixels, as a fraction of depth, that is a discontinuity."""
    edge_band_px: float = 1.5
    """Mean half-width of the hole band along discontinuities, pixels of the output image."""
    edge_band_jitter: float = 0.8
    """Relative spatial variation of the band width (0 = constant width)."""
    flying_pixel_fraction: float = 0.3
    """Fraction of the pixels just outside the edge band that report a depth between the two
    sides of the edge (uniformly in between)."""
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
    """Angle at which grazing dropout reaches ``grazing_max_dropout``, degrees (never below
    ``grazing_start_deg`` + 1)."""
    grazing_max_dropout: float = 1.0
    """Dropout probability at and beyond ``grazing_full_deg`` (1 = certain)."""
    dropout_blob_px: float = 2.0
    """Correlation length of the dropout field, pixels (0 = independent pixels)."""
    dent_weight: float = 0.5
    """Multipath: fraction of the way from the true depth to the mirrored geometry's depth
    reported on metal of roughness 0 (falls linearly to 0 at ``dent_max_roughness``)."""
    dent_max_roughness: float = 0.3
    """Roughness at and above which metal shows no mirrored geometry."""
    dent_max_distance_m: float = 0.15
    """Longest reflected path searched for mirrored geometry, metres."""
    disparity_noise_px: float = 0.08
    """Standard deviation of the per-pixel disparity error, IR pixels (Intel's subpixel
    figure s)."""
    disparity_offset_px: float = 0.0
    """Constant disparity error, IR pixels (a calibration offset; > 0 reads nearer). The real
    D415 sample's IR pair and depth stream differ by +0.665 px (``bench/real_stereo.py``)."""
    blob_noise_px: float = 0.05
    """Standard deviation of the spatially correlated disparity error, IR pixels."""
    blob_noise_scale_px: float = 16.0
    """Correlation length of that error, pixels of the output image."""
    subpixel_px: float = 1.0 / 32.0
    """Disparity quantisation step, IR pixels (D400: 1/32)."""
    ir_width_px: int = 1280
    """Width of the IR depth stream; disparity noise and quantisation are in its pixels."""
    postprocess: PostprocessConfig = field(default_factory=PostprocessConfig)
    """Camera-side filters applied last (default: none, the raw depth stream)."""


@functools.lru_cache(maxsize=8)
def _rays(intr: Intrinsics) -> np.ndarray:
    """(H, W, 3) float32 rays with z = 1 through the pixel centres (cached per camera)."""
    return pixel_rays(intr).astype(np.float32)


@functools.lru_cache(maxsize=8)
def _unit_rays(intr: Intrinsics) -> np.ndarray:
    """(H, W, 3) float32 unit view directions through the pixel centres (cached)."""
    r = pixel_rays(intr)
    return (r / np.linalg.norm(r, axis=-1, keepdims=True)).astype(np.float32)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (..., 3) arrays, by components (faster than a reduction)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _normal(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """(H, W) float32 standard normal samples by Box-Muller from float32 uniforms (about half
    the cost of ``Generator.standard_normal`` at this size)."""
    n = shape[0] * shape[1]
    m = (n + 1) // 2
    u1 = rng.random(m, dtype=np.float32)
    u2 = rng.random(m, dtype=np.float32)
    r = np.sqrt(-2.0 * np.log1p(-u1))  # 1 - u1 in (0, 1]: no log(0)
    a = np.float32(2 * np.pi) * u2
    out = np.empty(2 * m, np.float32)
    out[:m] = r * np.cos(a)
    out[m:] = r * np.sin(a)
    return out[:n].reshape(shape)


def _coarse_gaussian(
    shape: tuple[int, int], scale_px: float, rng: np.random.Generator
) -> np.ndarray:
    """(H, W) float32 field, about standard normal at each pixel, correlated over
    ``scale_px``: white noise on a grid of that pitch, resized bilinearly (0: white noise)."""
    h, w = shape
    if scale_px <= 1.0:
        return rng.standard_normal(shape, dtype=np.float32)
    gh, gw = max(2, int(np.ceil(h / scale_px)) + 1), max(2, int(np.ceil(w / scale_px)) + 1)
    g = rng.standard_normal((gh, gw), dtype=np.float32)
    g = cv2.resize(g, (w, h), interpolation=cv2.INTER_LINEAR)
    # Bilinear interpolation between independent values has variance 4/9 in the cell
    # middle, 1 on the nodes: rescale to unit standard deviation on average.
    return g * np.float32(1.0 / np.sqrt(0.6))


def discontinuities(depth: np.ndarray, threshold_rel: float) -> np.ndarray:
    """(H, W) bool: pixels next to a relative depth jump > ``threshold_rel``, or to no surface."""
    d = depth.astype(np.float32)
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


def edge_holes(
    depth: np.ndarray, cfg: ParametricConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(holes, flying): (H, W) bool pixels lost along depth discontinuities, and the pixels
    just outside that band that become flying pixels."""
    edge = discontinuities(depth, cfg.edge_threshold_rel)
    none = np.zeros_like(edge)
    if not edge.any():
        return none, none
    if cfg.edge_band_px <= 0:
        return none, none
    dist = cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, 3)
    widest = cfg.edge_band_px * (1.0 + cfg.edge_band_jitter)
    near = dist <= widest + 1.0
    g = _coarse_gaussian(depth.shape, 3.0, rng)
    band = np.zeros(depth.shape, np.float32)
    band[near] = cfg.edge_band_px * (1.0 + cfg.edge_band_jitter * (2.0 * ndtr(g[near]) - 1.0))
    holes = near & (dist <= band)
    flying = none
    if cfg.flying_pixel_fraction > 0:
        ring = near & (dist > band) & (dist <= band + 1.0)
        flying = ring.copy()
        flying[ring] = rng.random(int(ring.sum()), dtype=np.float32) < cfg.flying_pixel_fraction
    return holes, flying


def occluded(depth: np.ndarray, intr: Intrinsics, offset_x_m: float, tol_px: float) -> np.ndarray:
    """(H, W) bool: pixels whose surface a viewer displaced by ``offset_x_m`` along the
    camera's x axis (same orientation) cannot see.

    Such a viewer sees pixel ``u`` at ``u' = u - fx * offset / z``, on the same row. For a
    viewer to the right (offset > 0), pixel ``u`` is hidden when a pixel right of it lands at
    or left of ``u'`` (a nearer surface moved over it): a reversed running minimum of ``u'``
    along each row; mirrored for a viewer to the left. Pixels without depth occlude nothing.
    """
    valid = depth > 0
    if offset_x_m == 0 or not valid.any():
        return np.zeros(depth.shape, bool)
    u = np.arange(depth.shape[1], dtype=np.float32)[None, :]
    shift = np.where(valid, intr.fx * offset_x_m / np.where(valid, depth, 1.0), 0.0)
    up = (u - shift).astype(np.float32)
    if offset_x_m > 0:
        later = np.minimum.accumulate(np.ascontiguousarray(up[:, ::-1]), axis=1)[:, ::-1]
        nxt = np.concatenate([later[:, 1:], np.full((up.shape[0], 1), np.inf, np.float32)], 1)
        hidden = up > nxt + tol_px
    else:
        earlier = np.maximum.accumulate(up, axis=1)
        prv = np.concatenate([np.full((up.shape[0], 1), -np.inf, np.float32), earlier[:, :-1]], 1)
        hidden = up < prv - tol_px
    return hidden & valid


def out_of_view(depth: np.ndarray, intr: Intrinsics, offset_x_m: float) -> np.ndarray:
    """(H, W) bool: pixels whose surface a viewer displaced by ``offset_x_m`` along the
    camera's x axis (same orientation and intrinsics) sees outside its image: its column
    ``u' = u - fx * offset / z`` is left of the first pixel's edge or right of the last's.
    Pixels without depth are never out of view."""
    valid = depth > 0
    if offset_x_m == 0 or not valid.any():
        return np.zeros(depth.shape, bool)
    u = np.arange(depth.shape[1], dtype=np.float32)[None, :]
    up = u - intr.fx * offset_x_m / np.where(valid, depth, np.float32(1.0))
    return valid & ((up < -0.5) | (up > depth.shape[1] - 0.5))


def dropout_probability(
    passes: GeometryPasses, sensor: SensorView, cfg: ParametricConfig, step: int = 1
) -> np.ndarray:
    """(H, W) float32 probability that a pixel is lost to specular or grazing effects.

    Args:
        step: evaluate on every ``step``-th pixel of each axis and repeat the values (the
            lobes are smooth; the dropout field is correlated over ``dropout_blob_px``).
    """
    rays, unit = _rays(sensor.intrinsics), _unit_rays(sensor.intrinsics)
    if step <= 1:
        return _dropout(rays * passes.depth[..., None], passes, unit, sensor, cfg)
    h, w = passes.depth.shape
    sl = (slice(None, None, step), slice(None, None, step))
    sub = GeometryPasses(
        passes.depth[sl],
        passes.normals[sl],
        passes.instance[sl],
        passes.metallic[sl],
        passes.roughness[sl],
    )
    p = _dropout(rays[sl] * sub.depth[..., None], sub, unit[sl], sensor, cfg)
    return np.repeat(np.repeat(p, step, 0), step, 1)[:h, :w]


def _dropout(points, passes, v, sensor, cfg) -> np.ndarray:
    """:func:`dropout_probability` on given (h, w, 3) points and unit rays ``v``."""
    n = passes.normals.astype(np.float32, copy=False)
    cos_view = np.clip(-_dot(v, n), -1.0, 1.0)
    keep = np.ones(points.shape[:2], np.float32)
    metallic = passes.metallic.astype(np.float32, copy=False)
    metal = metallic > 0
    if metal.any():
        # Specular lobes, evaluated on metal pixels only.
        pm, nm, vm, cm = points[metal], n[metal], v[metal], cos_view[metal]
        mirror = vm + 2.0 * cm[:, None] * nm
        rough = passes.roughness[metal].astype(np.float32)
        met = metallic[metal]
        lobe = np.deg2rad(cfg.specular_lobe_deg + cfg.specular_lobe_per_roughness_deg * rough)
        km = np.ones(pm.shape[0], np.float32)
        for source in (sensor.projector_m, *sensor.lights_m):
            to_src = np.asarray(source, np.float32) - pm
            to_src /= np.maximum(np.sqrt(_dot(to_src, to_src)), 1e-12)[:, None]
            # The chord between the unit vectors, sqrt(2 - 2 cos), stands for the angle: within
            # 3% below 50 degrees, where the lobes are (and no arccos).
            angle = np.sqrt(np.maximum(2.0 - 2.0 * _dot(mirror, to_src), 0.0))
            km *= 1.0 - cfg.specular_dropout * met * np.exp(-((angle / lobe) ** 2))
        smooth = np.clip(1.0 - rough / max(cfg.smooth_metal_roughness, 1e-6), 0.0, 1.0)
        km *= 1.0 - cfg.smooth_metal_dropout * met * smooth
        keep[metal] = km
    # Grazing: only pixels beyond the start angle need the angle itself.
    grazing = cos_view < np.cos(np.deg2rad(cfg.grazing_start_deg))
    if grazing.any():
        angle = np.rad2deg(np.arccos(np.clip(cos_view[grazing], 0.0, 1.0)))
        span = max(cfg.grazing_full_deg - cfg.grazing_start_deg, 1.0)
        ramp = np.clip((angle - cfg.grazing_start_deg) / span, 0.0, 1.0)
        keep[grazing] *= 1.0 - cfg.grazing_max_dropout * ramp
    return 1.0 - keep


def dent_depth(
    depth: np.ndarray,
    passes: GeometryPasses,
    intr: Intrinsics,
    cfg: ParametricConfig,
    steps: int = 12,
    coarse: int = 4,
) -> np.ndarray:
    """(H, W) float32 depth with multipath dents on smooth metal, metres.

    On a coarse grid (every ``coarse``-th pixel), the view ray reflected at each smooth metal
    pixel is marched in ``steps`` steps up to ``dent_max_distance_m`` against the depth image
    (screen-space reflection); where it meets another surface after a path ``t``, the mirrored
    geometry lies at ``z * (r + t) / r`` along the view ray (``r`` the distance to the
    surface). The reported depth moves ``dent_weight * (1 - roughness / dent_max_roughness)``
    of the way there; the coarse offsets are resized to full resolution.
    """
    weight = (
        cfg.dent_weight
        * passes.metallic
        * np.clip(1.0 - passes.roughness / max(cfg.dent_max_roughness, 1e-6), 0.0, 1.0)
    )
    if cfg.dent_weight <= 0 or not (weight > 0).any():
        return depth
    h, w = depth.shape
    ys, xs = np.mgrid[coarse // 2 : h : coarse, coarse // 2 : w : coarse]
    sel = (weight[ys, xs] > 0) & (depth[ys, xs] > 0)
    ys, xs = ys[sel], xs[sel]
    p = _rays(intr)[ys, xs] * depth[ys, xs][:, None]
    n = passes.normals[ys, xs].astype(np.float32)
    r = np.sqrt(_dot(p, p))
    v = p / r[:, None]
    refl = v - 2.0 * _dot(v, n)[:, None] * n
    hit_t = np.full(p.shape[0], np.inf, np.float32)
    own = passes.instance[ys, xs]
    live = np.arange(p.shape[0])
    for t in np.linspace(cfg.dent_max_distance_m / steps, cfg.dent_max_distance_m, steps):
        q = p[live] + np.float32(t) * refl[live]
        z = q[:, 2]
        ok = z > 1e-3
        zs = np.where(ok, z, 1.0)
        u = np.rint(intr.fx * q[:, 0] / zs + intr.cx).astype(np.int64)
        vv = np.rint(intr.fy * q[:, 1] / zs + intr.cy).astype(np.int64)
        ok &= (u >= 0) & (u < w) & (vv >= 0) & (vv < h)
        flat = np.where(ok, vv * w + u, 0)
        buf = depth.ravel()[flat]
        other = passes.instance.ravel()[flat] != own[live]
        hit = ok & other & (buf > 0) & (z > buf) & (z < buf + 0.05)
        hit_t[live[hit]] = t
        live = live[~hit & (z > 1e-3)]
        if live.size == 0:
            break
    found = np.isfinite(hit_t)
    offset = np.zeros(depth.shape, np.float32)
    if found.any():
        coarse_off = np.zeros(
            (len(range(coarse // 2, h, coarse)), len(range(coarse // 2, w, coarse))), np.float32
        )
        gy, gx = (ys - coarse // 2) // coarse, (xs - coarse // 2) // coarse
        z0 = depth[ys[found], xs[found]]
        coarse_off[gy[found], gx[found]] = z0 * hit_t[found] / r[found]
        offset = cv2.resize(coarse_off, (w, h), interpolation=cv2.INTER_LINEAR)
    return (depth + weight * offset).astype(np.float32)


def stereo_noise(
    depth: np.ndarray, sensor: SensorView, cfg: ParametricConfig, rng: np.random.Generator
) -> np.ndarray:
    """(H, W) float32 depth with disparity-domain noise and quantisation, metres.

    Per-pixel Gaussian noise of ``disparity_noise_px`` gives ``sigma_z = z^2 * s / (f * B)``
    with ``f`` the IR stream's focal length in pixels; a correlated error of
    ``blob_noise_px`` over ``blob_noise_scale_px`` adds to it.
    """
    intr = sensor.intrinsics
    f_ir = intr.fx * cfg.ir_width_px / intr.width
    fb = np.float32(f_ir * sensor.baseline_m)
    valid = depth > 0
    disp = np.divide(fb, depth, out=np.zeros(depth.shape, np.float32), where=valid)
    noise = _normal(depth.shape, rng)
    noise *= np.float32(cfg.disparity_noise_px)
    disp += noise
    if cfg.disparity_offset_px:
        disp += np.float32(cfg.disparity_offset_px)
    if cfg.blob_noise_px > 0:
        blob = _coarse_gaussian(depth.shape, cfg.blob_noise_scale_px, rng)
        blob *= np.float32(cfg.blob_noise_px)
        disp += blob
    if cfg.subpixel_px > 0:
        step = np.float32(cfg.subpixel_px)
        disp /= step
        np.round(disp, out=disp)
        disp *= step
    ok = valid & (disp > 0)
    return np.divide(fb, disp, out=np.zeros(depth.shape, np.float32), where=ok)


def degrade(
    passes: GeometryPasses, sensor: SensorView, cfg: ParametricConfig, rng: np.random.Generator
) -> np.ndarray:
    """Simulated measured depth of one view.

    Args:
        passes: true depth, normals, ids and material passes, (H, W).
        sensor: imagers, projector and light positions in the camera frame, intrinsics.
        cfg: the model's parameters.
        rng: the only source of randomness.

    Returns:
        (H, W) float32 metres, 0 where the sensor would report no depth.
    """
    depth = passes.depth.astype(np.float32)
    h, w = depth.shape
    intr = sensor.intrinsics
    if (intr.height, intr.width) != (h, w):
        raise ValueError(f"passes {w}x{h} do not match intrinsics {intr}")
    lost = (depth < cfg.min_depth_m) | (depth > cfg.max_depth_m)
    # Of viewers displaced to the same side, the farthest hides a superset of what the
    # nearer ones hide (the shift grows with the offset): test the extreme on each side.
    offsets = []
    if cfg.stereo_occlusion:
        offsets += [sensor.ir_left_m[0], sensor.ir_left_m[0] + sensor.baseline_m]
    if cfg.projector_occlusion:
        offsets.append(sensor.projector_m[0])
    for side in ([o for o in offsets if o > 0], [o for o in offsets if o < 0]):
        if side:
            far = max(side, key=abs)
            lost |= occluded(depth, intr, far, cfg.occlusion_tolerance_px)
    if cfg.stereo_view_bounds:
        for offset in (sensor.ir_left_m[0], sensor.ir_left_m[0] + sensor.baseline_m):
            lost |= out_of_view(depth, intr, offset)
    holes, flying = edge_holes(depth, cfg, rng)
    lost |= holes
    p = dropout_probability(passes, sensor, cfg, step=3 if w >= 480 else 2 if w >= 320 else 1)
    g = _coarse_gaussian((h, w), cfg.dropout_blob_px, rng)
    risky = p > 0
    if risky.mean() > 0.3:  # e.g. a metal table: the whole image at once is cheaper
        lost |= ndtr(g) < p
    elif risky.any():
        lost[risky] |= ndtr(g[risky]) < p[risky]
    measured = dent_depth(depth, passes, intr, cfg)
    if flying.any():
        k = 2 * int(np.ceil(cfg.edge_band_px * (1 + cfg.edge_band_jitter))) + 3
        kernel = np.ones((k, k), np.uint8)
        # The nearest and farthest surface around: no-depth pixels (0) never win the max.
        far = cv2.dilate(depth, kernel)
        near = cv2.erode(np.where(depth > 0, depth, np.float32(1e9)), kernel)
        t = rng.random(int(flying.sum()), dtype=np.float32)
        measured = measured.copy()
        measured[flying] = near[flying] + t * (far[flying] - near[flying])
    out = stereo_noise(measured, sensor, cfg, rng)
    lost |= (out < cfg.min_depth_m) | (out > cfg.max_depth_m)  # also no surface: out = 0
    out[lost] = 0.0
    return postprocess(out, cfg.postprocess)
