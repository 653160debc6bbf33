""":class:`MetricsAccumulator`: metrics pooled over frames and averaged per frame, by domain,
material and region."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from model.metrics.regions import (
    MATERIAL_NONE,
    METRIC_KEYS,
    REGIONS,
    MetricSums,
    check_frame,
    check_instance,
    error_terms,
)


@dataclass
class _Cell:
    """Accumulated state of one group and region."""

    pooled: MetricSums = field(default_factory=MetricSums)
    frame_sum: dict[str, float] = field(default_factory=lambda: dict.fromkeys(METRIC_KEYS, 0.0))
    frames: int = 0

    def result(self) -> dict:
        k = self.frames
        frame_mean = {m: (s / k if k else math.nan) for m, s in self.frame_sum.items()}
        return {
            "pooled": self.pooled.metrics(),
            "frame_mean": frame_mean,
            "pixels": self.pooled.n,
            "frames": k,
        }


class MetricsAccumulator:
    """Metrics of one method over many frames, by group and region, pooled and frame-averaged.

    >>> acc = MetricsAccumulator()
    >>> gt = np.array([[1.0, 2.0]])
    >>> acc.add(np.array([[1.0, 2.2]]), np.array([[1.0, 0.0]]), gt, domain="real")
    >>> r = acc.result()
    >>> round(r["domain:real"]["holes"]["pooled"]["MAE"], 6), r["all"]["all"]["pixels"]
    (0.2, 2)
    """

    def __init__(self) -> None:
        self._cells: dict[str, dict[str, _Cell]] = {}
        self._material_order: dict[str, int] = {}
        self.frames = 0
        """Frames added, including those without valid ground truth."""

    def add(
        self,
        pred: np.ndarray,
        depth_raw: np.ndarray,
        depth_gt: np.ndarray,
        domain: str,
        material: np.ndarray | None = None,
        material_names: Mapping[int, str] | None = None,
        instance: np.ndarray | None = None,
    ) -> None:
        """Add one frame.

        Args:
            pred: (H, W) predicted depth, metres.
            depth_raw: (H, W) measured input depth, metres, <= 0 = missing.
            depth_gt: (H, W) ground truth, metres, 0 = invalid (not scored).
            domain: the frame's ``record.domain``; the frame counts in ``domain:<domain>``.
            material: optional (H, W) integer material ids (``Frame.extras["material"]``);
                id 0 is no material and in no material group.
            material_names: id -> name for the ``material:<name>`` labels (ids missing here
                are labelled by number); only with ``material``.
            instance: optional (H, W) integer instance ids (``Frame.extras["instance"]``),
                > 0 = a part: the ``parts`` and ``parts_holes`` regions.
        """
        check_frame(pred, depth_raw, depth_gt)
        check_instance(instance, depth_gt.shape)
        if not isinstance(domain, str) or not domain:
            raise ValueError(f"domain: expected a non-empty string, got {domain!r}")
        if material is not None:
            if not isinstance(material, np.ndarray) or material.shape != depth_gt.shape:
                shape = getattr(material, "shape", type(material).__name__)
                raise ValueError(
                    f"material: expected (H, W) ids of shape {depth_gt.shape}, got {shape}"
                )
            if not np.issubdtype(material.dtype, np.integer):
                raise ValueError(f"material: expected integer ids, got dtype {material.dtype}")
        elif material_names is not None:
            raise ValueError("material_names given without a material image")
        self.frames += 1

        valid = depth_gt > 0
        terms = error_terms(pred[valid], depth_gt[valid])
        has_input = depth_raw[valid] > 0
        on_part = instance[valid] > 0 if instance is not None else np.zeros_like(has_input)
        regions = {
            "parts": on_part,
            "parts_holes": on_part & ~has_input,
            "all": slice(None),
            "holes": ~has_input,
            "valid_input": has_input,
        }
        groups: dict[str, np.ndarray | slice] = {
            "all": slice(None),
            f"domain:{domain}": slice(None),
        }
        if material is not None:
            ids = material[valid].astype(np.int64)
            by_label: dict[str, list[int]] = {}
            for mid in np.unique(ids):
                if mid != MATERIAL_NONE:
                    name = (material_names or {}).get(int(mid), str(int(mid)))
                    by_label.setdefault(f"material:{name}", []).append(int(mid))
            for label, mids in by_label.items():
                groups[label] = np.isin(ids, mids)
                self._material_order.setdefault(label, min(mids))

        for group, gsel in groups.items():
            for region, rsel in regions.items():
                sel = _and(gsel, rsel)
                s = terms.sums(sel)
                if s.n == 0:
                    continue
                cell = self._cells.setdefault(group, {}).setdefault(region, _Cell())
                cell.pooled.merge(s)
                for k, v in s.metrics().items():
                    cell.frame_sum[k] += v
                cell.frames += 1

    def result(self) -> dict[str, dict[str, dict]]:
        """``{group: {region: {"pooled": {metric: value}, "frame_mean": {metric: value},
        "pixels": n, "frames": k}}}``.

        Metrics are :data:`METRIC_KEYS`; ``pixels`` is the number of pixels pooled, ``frames``
        the number of frames averaged by ``frame_mean`` (those with a pixel there). Groups are
        ``all`` (always present), then ``domain:*`` by name, then ``material:*`` by id; a group
        other than ``all`` appears once it has a valid ground-truth pixel. Every group lists
        every region; a region without pixels has NaN metrics, 0 pixels and 0 frames.
        """
        domains = sorted(g for g in self._cells if g.startswith("domain:"))
        materials = sorted(
            (g for g in self._cells if g.startswith("material:")),
            key=lambda g: (self._material_order[g], g),
        )
        out = {}
        for group in ["all", *domains, *materials]:
            cells = self._cells.get(group, {})
            out[group] = {r: cells.get(r, _Cell()).result() for r in REGIONS}
        return out


def _and(a: np.ndarray | slice, b: np.ndarray | slice) -> np.ndarray | slice:
    """Intersection of two selections of the same pixels (a slice selects all)."""
    if isinstance(a, slice):
        return b
    if isinstance(b, slice):
        return a
    return a & b
