"""Markdown tables of accumulated metrics and the definitions behind them."""

from __future__ import annotations

import math
from collections.abc import Mapping

from model.metrics.regions import (
    AVERAGES,
    DELTA_KEYS,
    DELTA_THRESHOLDS,
    GROUP_DEFINITIONS,
    METRIC_DEFINITIONS,
    METRIC_KEYS,
    PART_REGIONS,
    REGION_DEFINITIONS,
    REGIONS,
)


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
