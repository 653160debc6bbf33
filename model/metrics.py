"""Depth metrics, defined once: their written definitions, regions, groups and averages.

Over the N pixels ``i`` of a region where the ground truth is valid (``d_i > 0``), with
prediction ``p_i`` (both metres):

- RMSE = sqrt(1/N sum (d_i - p_i)^2), metres
- MAE  = 1/N sum |d_i - p_i|, metres
- Rel  = 1/N sum |d_i - p_i| / d_i, unitless
- delta<t = 1/N #{i : p_i > 0 and max(p_i / d_i, d_i / p_i) < t} for t = 1.05, 1.10, 1.25.
  The comparison is strict: a ratio of exactly ``t`` fails. A prediction <= 0 (no depth)
  fails every threshold. Ratios are computed in float64 from the given values, so a float32
  1.05 (1.04999995) passes ``delta<1.05`` against a ground truth of 1; a float64 1.05 fails.

A prediction of 0 counts with its full error, so the raw input is scored on holes by how much
depth it is missing. Non-finite predictions on valid ground truth are an error, not a NaN.

Regions (:data:`REGIONS`, in report order): ``parts`` (valid ground truth on a part: instance id
> 0 in the frame's instance pass), ``parts_holes`` (those of them where the measured input is
missing), ``all`` (every valid ground-truth pixel), ``holes`` (valid ground truth where the
measured input is invalid, ``depth_raw <= 0``) and ``valid_input`` (valid ground truth where
``depth_raw > 0``); ``holes`` and ``valid_input`` partition ``all``. The parts regions come first
because the parts are what the network is for; frames without an instance pass (real captures,
NYUv2) have no pixels there.

Averages (:data:`AVERAGES`), both reported by :class:`MetricsAccumulator`:

- ``pooled``: the sums run over the pixels of all frames together (every pixel weighs the same).
- ``frame_mean``: each metric is computed per frame, then averaged over the frames with at least
  one pixel in that group and region (every frame weighs the same). ``frame_mean`` RMSE is the
  mean of per-frame RMSEs, not the root of a mean squared error.

Groups: ``all`` (every frame), ``domain:<domain>`` (the frame's ``record.domain``, e.g.
``domain:real``) and ``material:<name>`` for frames with a per-pixel material id image
(``Frame.extras["material"]``, uint16). Material ids follow ``synth.scenes.MaterialSpec``: ids
are > 0 and unique over the part and table presets of :mod:`synth.materials` (``steel`` = 1,
..., table ``white`` = 10, ...); id 0 is reserved for "none" (no surface in the render). Pixels
of id 0 count in ``all`` and their domain group but in no material group. Names come from
the scene's ``scene.json`` (:func:`material_names_from_scene`); an id without a name is
labelled by its number (``material:7``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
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

_DELTA_DEFINITION = (
    "fraction of valid ground-truth pixels with pred > 0 and max(pred / gt, gt / pred) < {t} "
    "(strict; a prediction <= 0 fails)"
)
METRIC_DEFINITIONS = {
    "RMSE": "sqrt(mean((gt - pred)^2)) over valid ground-truth pixels (gt > 0), metres",
    "MAE": "mean(|gt - pred|) over valid ground-truth pixels (gt > 0), metres",
    "Rel": "mean(|gt - pred| / gt) over valid ground-truth pixels (gt > 0), unitless",
    **{
        k: _DELTA_DEFINITION.format(t=f"{t:.2f}")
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


def _check_frame(pred: np.ndarray, depth_raw: np.ndarray, depth_gt: np.ndarray) -> None:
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


def _check_instance(instance: np.ndarray | None, shape: tuple[int, ...]) -> None:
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
    _check_instance(instance, depth_gt.shape)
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
        self.merge(_terms(pred[mask], gt[mask]).sums(slice(None)))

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
class _Terms:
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


def _terms(pred: np.ndarray, gt: np.ndarray) -> _Terms:
    """Error terms of 1-D ``pred``/``gt`` (gt > 0), in float64."""
    p = np.asarray(pred, np.float64)
    g = np.asarray(gt, np.float64)
    e = np.abs(p - g)
    positive = p > 0
    p_safe = np.where(positive, p, 1.0)
    ratio = np.where(positive, np.maximum(p_safe / g, g / p_safe), np.inf)
    hits = np.stack([ratio < t for t in DELTA_THRESHOLDS])
    return _Terms(abs_err=e, sq_err=e * e, rel_err=e / g, hits=hits)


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
        _check_frame(pred, depth_raw, depth_gt)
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


def material_names_from_scene(scene: Mapping) -> dict[int, str]:
    """Material id -> name of a scene description (``scene.json``, a ``SceneSpec.to_dict()``):
    the table's and every object's ``material``. A description without materials (a real
    capture) gives ``{}``. Raises ValueError if one id carries two names."""
    materials = []
    table = scene.get("table")
    if isinstance(table, Mapping) and "material" in table:
        materials.append(table["material"])
    materials += [o["material"] for o in scene.get("objects", ()) if "material" in o]
    names: dict[int, str] = {}
    for m in materials:
        mid, name = int(m["material_id"]), str(m["name"])
        if names.setdefault(mid, name) != name:
            raise ValueError(f"material id {mid} is named both {names[mid]!r} and {name!r}")
    return names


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
        _check_frame(pred, depth_raw, depth_gt)
        _check_instance(instance, depth_gt.shape)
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
        terms = _terms(pred[valid], depth_gt[valid])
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


def _fmt(x: float, scale: float = 1.0, digits: int = 4) -> str:
    return "n/a" if not math.isfinite(x) else f"{x * scale:.{digits}f}"


def markdown_table(
    results_by_method: Mapping[str, Mapping], group: str = "all", average: str = "pooled"
) -> str:
    """A labelled markdown table of one group and average of several methods' results.

    Args:
        results_by_method: method name -> :meth:`MetricsAccumulator.result`.
        group: ``all``, ``domain:<d>`` or ``material:<name>``; a method without that group
            gets ``n/a`` rows.
        average: ``pooled`` or ``frame_mean`` (which adds a ``frames`` column).

    Returns a caption line naming the group and the average, then the table: method | region |
    pixels | RMSE mm | MAE mm | Rel | d<1.05 | d<1.10 | d<1.25. The parts regions are left out
    when no method has a pixel in them (no instance pass).
    """
    if average not in AVERAGES:
        raise ValueError(f"average: expected one of {AVERAGES}, got {average!r}")
    if not any(group in r for r in results_by_method.values()):
        known = sorted({g for r in results_by_method.values() for g in r})
        raise ValueError(f"group {group!r} is in no method's result (groups: {known})")
    frames_col = average == "frame_mean"
    head = ["method", "region", "pixels", *(["frames"] if frames_col else [])]
    head += ["RMSE mm", "MAE mm", "Rel", *(f"d<{t:.2f}" for t in DELTA_THRESHOLDS)]
    lines = [
        f"Group `{group}`, {average}: {METRIC_DEFINITIONS[average]}.",
        "",
        "| " + " | ".join(head) + " |",
        "|---|---|" + "---:|" * (len(head) - 2),
    ]
    empty = {"pixels": 0, "frames": 0, average: dict.fromkeys(METRIC_KEYS, math.nan)}
    # The parts regions need an instance pass: left out when no method has a pixel there.
    shown = [
        r
        for r in REGIONS
        if r not in PART_REGIONS
        or any(res.get(group, {}).get(r, empty)["pixels"] for res in results_by_method.values())
    ]
    for method, result in results_by_method.items():
        regions = result.get(group, {})
        for region in shown:
            cell = regions.get(region, empty)
            m = cell[average]
            row = [method, region, str(cell["pixels"])]
            row += [str(cell["frames"])] if frames_col else []
            row += [_fmt(m["RMSE"], 1000, 2), _fmt(m["MAE"], 1000, 2), _fmt(m["Rel"])]
            row += [_fmt(m[k]) for k in DELTA_KEYS]
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def definitions_markdown() -> str:
    """The written definitions of the metrics, averages, regions and groups, as markdown."""
    averages = [k for k in METRIC_DEFINITIONS if k in AVERAGES]
    sections = [
        ("Metrics", {k: METRIC_DEFINITIONS[k] for k in METRIC_KEYS}),
        ("Averages", {k: METRIC_DEFINITIONS[k] for k in averages}),
        ("Regions", REGION_DEFINITIONS),
        ("Groups", GROUP_DEFINITIONS),
    ]
    lines = []
    for title, defs in sections:
        lines += [f"**{title}**", ""]
        lines += [f"- `{k}`: {v}" for k, v in defs.items()]
        lines.append("")
    return "\n".join(lines)
