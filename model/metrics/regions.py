"""The metric definitions, the regions scored (parts, their holes, all, holes, measured
pixels), and one frame's metrics per region."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

REGIONS = ("parts", "parts_holes", "all", "holes", "valid_input")
PART_REGIONS = ("parts", "parts_holes")
"""The regions that need an instance pass (instance id > 0 = a part)."""
DELTA_THRESHOLDS = (1.05, 1.10, 1.25)
DELTA_KEYS = tuple(f"delta<{t:.2f}" for t in DELTA_THRESHOLDS)
METRIC_KEYS = ("RMSE", "MAE", "Rel", *DELTA_KEYS)
AVERAGES = ("pooled", "frame_mean")
MATERIAL_NONE = 0
"""Material id of pixels without a material (``synth.scenes.MaterialSpec``: 0 = "none")."""

DELTA_DEFINITION = (
    "fraction of valid ground-truth pixels with pred > 0 and max(pred / gt, gt / pred) < {t} "
    "(strict; a prediction <= 0 fails)"
)
METRIC_DEFINITIONS = {
    "RMSE": "sqrt(mean((gt - pred)^2)) over valid ground-truth pixels (gt > 0), metres",
    "MAE": "mean(|gt - pred|) over valid ground-truth pixels (gt > 0), metres",
    "Rel": "mean(|gt - pred| / gt) over valid ground-truth pixels (gt > 0), unitless",
    **{
        k: DELTA_DEFINITION.format(t=f"{t:.2f}")
        for k, t in zip(DELTA_KEYS, DELTA_THRESHOLDS, strict=True)
    },
    "pooled": "sums over the pixels of all frames together: every pixel weighs the same",
    "frame_mean": (
        "the metric of each frame, averaged over the frames with at least one pixel in the "
        "region and group: every frame weighs the same (RMSE: mean of per-frame RMSEs)"
    ),
}
REGION_DEFINITIONS = {
    "parts": "valid ground truth on a part (instance id > 0 in the instance pass)",
    "parts_holes": "valid ground truth on a part where the measured input is missing",
    "all": "every pixel with valid ground truth (gt > 0)",
    "holes": "valid ground truth where the measured input is missing (depth_raw <= 0)",
    "valid_input": "valid ground truth where the measured input has depth (depth_raw > 0)",
}
GROUP_DEFINITIONS = {
    "all": "every frame",
    "domain:<domain>": "frames of that domain (synthetic, real, nyuv2)",
    "material:<name>": (
        "pixels of that material id (synth material presets; id 0 = no material is in no "
        "material group), in frames that have a material image"
    ),
}


def check_frame(pred: np.ndarray, depth_raw: np.ndarray, depth_gt: np.ndarray) -> None:
    """Raise ValueError unless the three arrays are (H, W) alike with finite values."""
    for name, a in (("pred", pred), ("depth_raw", depth_raw), ("depth_gt", depth_gt)):
        if not isinstance(a, np.ndarray) or a.ndim != 2:
            shape = getattr(a, "shape", type(a).__name__)
            raise ValueError(f"{name}: expected an (H, W) array of metres, got shape {shape}")
    if not (pred.shape == depth_raw.shape == depth_gt.shape):
        raise ValueError(
            "pred, depth_raw and depth_gt must have the same (H, W) shape, got "
            f"{pred.shape}, {depth_raw.shape} and {depth_gt.shape}"
        )
    if not np.all(np.isfinite(depth_gt)):
        raise ValueError("depth_gt: non-finite values (invalid ground truth must be 0)")
    bad = int((~np.isfinite(pred[depth_gt > 0])).sum())
    if bad:
        raise ValueError(f"pred: {bad} non-finite value(s) on valid ground-truth pixels")


def check_instance(instance: np.ndarray | None, shape: tuple[int, ...]) -> None:
    if instance is None:
        return
    if not isinstance(instance, np.ndarray) or instance.shape != shape:
        got = getattr(instance, "shape", type(instance).__name__)
        raise ValueError(f"instance: expected (H, W) ids of shape {shape}, got {got}")
    if not (np.issubdtype(instance.dtype, np.integer) or instance.dtype == bool):
        raise ValueError(f"instance: expected integer ids, got dtype {instance.dtype}")


def region_masks(
    depth_raw: np.ndarray, depth_gt: np.ndarray, instance: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """(H, W) bool masks of the :data:`REGIONS` of one frame; ``instance`` (H, W) integer ids
    (> 0 = a part) or None (the parts regions are then empty)."""
    check_instance(instance, depth_gt.shape)
    gt_valid = depth_gt > 0
    has_input = depth_raw > 0
    parts = gt_valid & (instance > 0) if instance is not None else np.zeros_like(gt_valid)
    return {
        "parts": parts,
        "parts_holes": parts & ~has_input,
        "all": gt_valid,
        "holes": gt_valid & ~has_input,
        "valid_input": gt_valid & has_input,
    }


@dataclass
class MetricSums:
    """Running float64 sums of the metrics of one region (one frame, or pooled over many)."""

    n: int = 0
    abs_err: float = 0.0
    sq_err: float = 0.0
    rel_err: float = 0.0
    delta_hits: list[int] = field(default_factory=lambda: [0] * len(DELTA_THRESHOLDS))

    def add(self, pred: np.ndarray, gt: np.ndarray, mask: np.ndarray) -> None:
        """Accumulate the pixels of ``mask`` ((H, W) bool, gt > 0 there); ``pred``/``gt`` (H, W)
        metres."""
        self.merge(error_terms(pred[mask], gt[mask]).sums(slice(None)))

    def merge(self, other: MetricSums) -> None:
        """Add the sums of ``other`` to these."""
        self.n += other.n
        self.abs_err += other.abs_err
        self.sq_err += other.sq_err
        self.rel_err += other.rel_err
        self.delta_hits = [a + b for a, b in zip(self.delta_hits, other.delta_hits, strict=True)]

    def metrics(self) -> dict[str, float]:
        """``{RMSE, MAE, Rel, delta<...}``; NaN when there are no pixels."""
        if self.n == 0:
            return dict.fromkeys(METRIC_KEYS, math.nan)
        out = {
            "RMSE": math.sqrt(self.sq_err / self.n),
            "MAE": self.abs_err / self.n,
            "Rel": self.rel_err / self.n,
        }
        out.update({k: h / self.n for k, h in zip(DELTA_KEYS, self.delta_hits, strict=True)})
        return out

    def result(self) -> dict[str, float]:
        """:meth:`metrics` and ``pixels``."""
        return {**self.metrics(), "pixels": self.n}


@dataclass
class ErrorTerms:
    """Per-pixel float64 error terms of the valid ground-truth pixels of one frame."""

    abs_err: np.ndarray
    sq_err: np.ndarray
    rel_err: np.ndarray
    hits: np.ndarray  # (len(DELTA_THRESHOLDS), N) bool

    def sums(self, sel: np.ndarray | slice) -> MetricSums:
        ae = self.abs_err[sel]
        return MetricSums(
            n=int(ae.size),
            abs_err=float(ae.sum()),
            sq_err=float(self.sq_err[sel].sum()),
            rel_err=float(self.rel_err[sel].sum()),
            delta_hits=[int(h) for h in self.hits[:, sel].sum(axis=1)],
        )


def error_terms(pred: np.ndarray, gt: np.ndarray) -> ErrorTerms:
    """Error terms of 1-D ``pred``/``gt`` (gt > 0), in float64."""
    p = np.asarray(pred, np.float64)
    g = np.asarray(gt, np.float64)
    e = np.abs(p - g)
    positive = p > 0
    p_safe = np.where(positive, p, 1.0)
    ratio = np.where(positive, np.maximum(p_safe / g, g / p_safe), np.inf)
    hits = np.stack([ratio < t for t in DELTA_THRESHOLDS])
    return ErrorTerms(abs_err=e, sq_err=e * e, rel_err=e / g, hits=hits)


@dataclass
class RegionMetrics:
    """Pooled metrics of one method over the regions of many frames (every pixel weighs the
    same). For per-frame averages and groups use :class:`MetricsAccumulator`."""

    sums: dict[str, MetricSums] = field(default_factory=lambda: {r: MetricSums() for r in REGIONS})

    def add(
        self,
        pred: np.ndarray,
        depth_raw: np.ndarray,
        depth_gt: np.ndarray,
        instance: np.ndarray | None = None,
    ) -> None:
        """Add one frame: (H, W) arrays, metres (0 = invalid in ``depth_raw``/``depth_gt``);
        ``instance`` (H, W) integer ids for the parts regions (None: they stay empty)."""
        check_frame(pred, depth_raw, depth_gt)
        for region, mask in region_masks(depth_raw, depth_gt, instance).items():
            self.sums[region].add(pred, depth_gt, mask)

    def result(self) -> dict[str, dict[str, float]]:
        """``{region: {RMSE, MAE, Rel, delta<1.05, delta<1.10, delta<1.25, pixels}}``, pooled;
        NaN metrics where a region has no pixels."""
        return {r: s.result() for r, s in self.sums.items()}


def compute_metrics(
    pred: np.ndarray,
    depth_raw: np.ndarray,
    depth_gt: np.ndarray,
    instance: np.ndarray | None = None,
) -> dict:
    """Metrics of one frame: ``{region: {RMSE, MAE, Rel, delta<1.05, delta<1.10, delta<1.25,
    pixels}}`` (see :meth:`RegionMetrics.result`)."""
    m = RegionMetrics()
    m.add(pred, depth_raw, depth_gt, instance)
    return m.result()
