"""Depth metrics, defined once.

Over the N pixels ``i`` of a region where the ground truth is valid (``d_i > 0``):

- RMSE = sqrt(1/N sum (d_i - p_i)^2), metres
- MAE  = 1/N sum |d_i - p_i|, metres
- Rel  = 1/N sum |d_i - p_i| / d_i, unitless

Regions: ``all`` (every valid ground-truth pixel) and ``holes`` (valid ground truth where the
measured input is invalid). A prediction of 0 (no depth) counts with its full error, so the
raw input is scored on holes by how much depth it is missing. Figures are *pooled*: the sums
run over the pixels of all frames together (every pixel weighs the same).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

REGIONS = ("all", "holes")
METRIC_DEFINITIONS = {
    "RMSE": "sqrt(mean((gt - pred)^2)) over valid ground-truth pixels, metres",
    "MAE": "mean(|gt - pred|) over valid ground-truth pixels, metres",
    "Rel": "mean(|gt - pred| / gt) over valid ground-truth pixels",
}


def region_masks(depth_raw: np.ndarray, depth_gt: np.ndarray) -> dict[str, np.ndarray]:
    """(H, W) bool masks of the regions of one frame."""
    gt_valid = depth_gt > 0
    return {"all": gt_valid, "holes": gt_valid & ~(depth_raw > 0)}


@dataclass
class MetricSums:
    """Running sums for pooled metrics over one region."""

    n: int = 0
    abs_err: float = 0.0
    sq_err: float = 0.0
    rel_err: float = 0.0

    def add(self, pred: np.ndarray, gt: np.ndarray, mask: np.ndarray) -> None:
        """Accumulate pixels of ``mask`` ((H, W) bool); ``pred``/``gt`` (H, W) metres."""
        g = gt[mask].astype(np.float64)
        e = pred[mask].astype(np.float64) - g
        self.n += int(g.size)
        self.abs_err += float(np.abs(e).sum())
        self.sq_err += float((e * e).sum())
        self.rel_err += float((np.abs(e) / g).sum())

    def result(self) -> dict[str, float]:
        if self.n == 0:
            return {"RMSE": float("nan"), "MAE": float("nan"), "Rel": float("nan"), "pixels": 0}
        return {
            "RMSE": float(np.sqrt(self.sq_err / self.n)),
            "MAE": self.abs_err / self.n,
            "Rel": self.rel_err / self.n,
            "pixels": self.n,
        }


@dataclass
class RegionMetrics:
    """Pooled metrics of one method over the regions of many frames."""

    sums: dict[str, MetricSums] = field(default_factory=lambda: {r: MetricSums() for r in REGIONS})

    def add(self, pred: np.ndarray, depth_raw: np.ndarray, depth_gt: np.ndarray) -> None:
        for region, mask in region_masks(depth_raw, depth_gt).items():
            self.sums[region].add(pred, depth_gt, mask)

    def result(self) -> dict[str, dict[str, float]]:
        return {r: s.result() for r, s in self.sums.items()}


def compute_metrics(pred: np.ndarray, depth_raw: np.ndarray, depth_gt: np.ndarray) -> dict:
    """Metrics of one frame: ``{region: {RMSE, MAE, Rel, pixels}}``."""
    m = RegionMetrics()
    m.add(pred, depth_raw, depth_gt)
    return m.result()
