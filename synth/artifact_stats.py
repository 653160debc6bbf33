"""Statistics of measured depth against truth, and the distance the tuner minimises.

For a set of (measured, truth) frames, pooled over all their pixels with valid truth:

- hole rate (measured == 0) by truth depth, by incidence angle (between the view ray and the
  surface normal), by material id (also over the pixels of a known material that have no
  truth: ``StatsConfig.count_missing_truth``) and by distance to the nearest depth
  discontinuity of the truth;
- the signed error ``(measured - truth) / z^2`` where both are valid, by truth depth, as
  quantiles (5, 25, 50, 75, 95 %); dividing by ``z^2`` makes a stereo camera's spread the
  same in every bin (``sigma_z = z^2 s / (f B)``), in mm per m^2.

The distance between two such statistics (:func:`distance`) is

``D = mean over the four hole-rate families of (sum_b n_b |r_b - r'_b| / sum_b n_b)
+ error_weight * (sum_b n_b mean_q |Q_bq - Q'_bq| / sum_b n_b) / error_scale``,

with ``n_b`` the target's pixel count in bin ``b`` (bins with fewer than ``min_count`` target
pixels are left out), hole rates in [0, 1] and error quantiles in mm/m^2; a quantile
difference of ``error_scale`` weighs as much as a hole-rate difference of 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from realdata.camera import Intrinsics, pixel_rays
from synth.artifacts.parametric import discontinuities

QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
FAMILIES = ("depth", "angle", "material", "edge")


@dataclass(frozen=True)
class StatsConfig:
    """Bins of the statistics and the weights of the distance."""

    depth_bins_m: tuple[float, ...] = (0.3, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5, 2.0, 3.0)
    """Edges of the truth-depth bins, metres."""
    angle_bins_deg: tuple[float, ...] = (0.0, 20.0, 35.0, 50.0, 60.0, 70.0, 80.0, 90.0)
    """Edges of the incidence-angle bins, degrees."""
    edge_bins_px: tuple[float, ...] = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 10.0, 1e9)
    """Edges of the distance-to-discontinuity bins, pixels."""
    edge_threshold_rel: float = 0.04
    """Relative depth jump between neighbours that is a discontinuity of the truth."""
    min_count: int = 200
    """Bins with fewer target pixels are left out of the distance."""
    error_weight: float = 1.0
    """Weight of the error-quantile term."""
    error_scale_mm_per_m2: float = 20.0
    """Quantile difference, mm/m^2, that weighs as a hole-rate difference of 1. At 5 the
    sampling noise of the tails of a few small frames outweighed hole-rate differences of
    0.01, and a known edge band was recovered 0.5 px off; at 20 it is found within 0.35 px."""
    max_error_rel: float = 0.1
    """Errors beyond this fraction of the depth are outliers: counted in the quantiles as
    clipped to it."""
    count_missing_truth: bool = True
    """Count the pixels of a known material (id > 0) that have no truth in the ``material``
    hole rates too: on real captures the fused truth is missing exactly where every view lost
    the metal, and leaving those pixels out makes metal hole rates come out low. (The model
    reports nothing where there is no truth, so they are holes on the simulated side.)"""


@dataclass(frozen=True)
class FrameBins:
    """The bins of one frame's pixels with valid truth, computed once from the truth.

    Attributes:
        valid: (H, W) bool, truth > 0.
        keys: family -> (N,) int64 bin key of each valid pixel (row-major order); for
            ``material``, of each ``footprint`` pixel.
        truth: (N,) float32 true depth of the valid pixels, metres.
        footprint: (H, W) bool, the pixels of the ``material`` family: ``valid`` plus, with
            ``StatsConfig.count_missing_truth``, the pixels of a known material without truth.
    """

    valid: np.ndarray
    keys: dict[str, np.ndarray]
    truth: np.ndarray
    footprint: np.ndarray | None = None


def frame_bins(
    truth: np.ndarray,
    normals: np.ndarray | None,
    material: np.ndarray | None,
    intr: Intrinsics,
    cfg: StatsConfig,
) -> FrameBins:
    """Bin the pixels of a frame: (H, W) true depth (m, 0 = none), (H, W, 3) camera-frame
    normals (None: estimated from the truth), (H, W) material ids (None: all 0)."""
    valid = truth > 0
    if normals is None:
        normals = normals_from_depth(truth, intr)
    rays = pixel_rays(intr)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    cos = np.clip(-(rays * normals).sum(-1), 0.0, 1.0)
    angle = np.rad2deg(np.arccos(cos))
    edge = discontinuities(truth, cfg.edge_threshold_rel)
    dist = cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, 3)
    mat = material if material is not None else np.zeros(truth.shape, np.int64)
    footprint = valid | (mat > 0) if cfg.count_missing_truth else valid
    keys = {
        "depth": np.digitize(truth[valid], cfg.depth_bins_m) - 1,
        "angle": np.digitize(angle[valid], cfg.angle_bins_deg) - 1,
        "material": mat[footprint].astype(np.int64),
        "edge": np.digitize(dist[valid], cfg.edge_bins_px) - 1,
    }
    return FrameBins(
        valid,
        {k: v.astype(np.int64) for k, v in keys.items()},
        truth[valid].astype(np.float32),
        footprint,
    )


@dataclass
class ArtifactStats:
    """Pooled counts of a set of frames (see the module docstring).

    ``holes[family]`` and ``count[family]`` map a bin key (a bin index, or a material id for
    ``material``) to pixel counts; ``errors[b]`` holds the error samples of depth bin ``b``
    (mm/m^2) until :meth:`summary` turns them into quantiles.
    """

    cfg: StatsConfig
    holes: dict[str, dict[int, int]] = field(default_factory=lambda: {f: {} for f in FAMILIES})
    count: dict[str, dict[int, int]] = field(default_factory=lambda: {f: {} for f in FAMILIES})
    errors: dict[int, list[np.ndarray]] = field(default_factory=dict)

    def add(self, measured: np.ndarray, bins: FrameBins) -> None:
        """Pool one frame's (H, W) measured depth (m, 0 = hole) over its precomputed bins."""
        m = measured[bins.valid]
        hole = m <= 0
        footprint = bins.valid if bins.footprint is None else bins.footprint
        for fam, k in bins.keys.items():
            flags = (measured[footprint] <= 0) if fam == "material" else hole
            for b, n, h in zip(*_bincount_pairs(k, flags), strict=True):
                self.count[fam][b] = self.count[fam].get(b, 0) + n
                self.holes[fam][b] = self.holes[fam].get(b, 0) + h
        ok = ~hole
        z = bins.truth[ok]
        err = (m[ok] - z) / (z * z) * 1000.0
        lim = self.cfg.max_error_rel / z * 1000.0
        err = np.clip(err, -lim, lim)
        db = bins.keys["depth"][ok]
        for b in np.unique(db):
            self.errors.setdefault(int(b), []).append(err[db == b].astype(np.float32))

    def summary(self) -> dict:
        """``{"hole_rate": {family: {bin: rate}}, "count": ..., "error_q": {bin: [q...]},
        "error_n": {bin: n}}`` (JSON-able; bin keys as strings)."""
        out: dict = {"hole_rate": {}, "count": {}, "error_q": {}, "error_n": {}}
        for fam in FAMILIES:
            out["count"][fam] = {str(b): int(n) for b, n in sorted(self.count[fam].items())}
            out["hole_rate"][fam] = {
                str(b): self.holes[fam][b] / n for b, n in sorted(self.count[fam].items()) if n
            }
        for b, chunks in sorted(self.errors.items()):
            e = np.concatenate(chunks)
            if e.size:
                out["error_q"][str(b)] = [float(q) for q in np.quantile(e, QUANTILES)]
                out["error_n"][str(b)] = int(e.size)
        return out


def _bincount_pairs(keys: np.ndarray, flags: np.ndarray):
    """(unique keys, counts, flagged counts) as Python ints."""
    if keys.size == 0:
        return [], [], []
    uniq, inv = np.unique(keys, return_inverse=True)
    n = np.bincount(inv)
    m = np.bincount(inv, weights=flags.astype(np.float64))
    return [int(u) for u in uniq], [int(x) for x in n], [int(x) for x in m]


def normals_from_depth(depth: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """(H, W, 3) float32 unit normals facing the camera, from depth by central differences of
    the back-projected points (zero where a neighbour has no depth)."""
    p = pixel_rays(intr) * depth[..., None]
    dx = np.zeros_like(p)
    dy = np.zeros_like(p)
    dx[:, 1:-1] = p[:, 2:] - p[:, :-2]
    dy[1:-1] = p[2:] - p[:-2]
    n = np.cross(dx, dy)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(norm > 0, n / np.maximum(norm, 1e-12), 0.0)
    flip = (n * p).sum(-1) > 0  # face the camera: n . p < 0
    n[flip] *= -1
    return n.astype(np.float32)


def distance(sim: dict, target: dict, cfg: StatsConfig) -> dict:
    """The distance of the module docstring between two :meth:`ArtifactStats.summary`
    results; ``{"total", "holes", "errors", "per_family": {...}}``."""
    per_family = {}
    for fam in FAMILIES:
        num = den = 0.0
        for b, n in target["count"][fam].items():
            if n < cfg.min_count:
                continue
            r_t = target["hole_rate"][fam].get(b, 0.0)
            r_s = sim["hole_rate"][fam].get(b, 0.0)
            num += n * abs(r_s - r_t)
            den += n
        per_family[fam] = num / den if den else 0.0
    holes = float(np.mean(list(per_family.values())))
    num = den = 0.0
    for b, n in target["error_n"].items():
        if n < cfg.min_count:
            continue
        q_t = np.asarray(target["error_q"][b])
        # A bin the simulation never fills is as far as the error scale allows.
        q_s = np.asarray(sim["error_q"].get(b, q_t + cfg.error_scale_mm_per_m2))
        num += n * float(np.mean(np.abs(q_s - q_t)))
        den += n
    errors = (num / den if den else 0.0) / cfg.error_scale_mm_per_m2
    return {
        "total": holes + cfg.error_weight * errors,
        "holes": holes,
        "errors": errors,
        "per_family": per_family,
    }
