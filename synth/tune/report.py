"""A tune's figure (target against simulated, frame by frame) and its markdown report."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from synth.artifact_stats import (
    FAMILIES,
)


def _panel(
    series: dict[str, list[float]],
    labels: list[str],
    title: str,
    ymax: float,
    size: tuple[int, int] = (360, 220),
) -> np.ndarray:
    """A line chart: one polyline per series over the bins, y from 0 to ``ymax``."""
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    x0, x1, y0, y1 = 40, w - 10, 30, h - 30
    cv2.rectangle(img, (x0, y0), (x1, y1), (200, 200, 200), 1)
    cv2.putText(img, title, (x0, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, f"{ymax:g}", (2, y0 + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1)
    cv2.putText(img, "0", (20, y1), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1)
    n = max(len(labels), 2)
    for i, lab in enumerate(labels):
        x = int(x0 + (x1 - x0) * i / (n - 1))
        cv2.putText(img, lab, (x - 8, h - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.3, (0, 0, 0), 1)
    colors = {"target": (0, 0, 0), "before": (0, 0, 220), "after": (0, 160, 0)}
    for k, (name, ys) in enumerate(series.items()):
        pts = [
            (int(x0 + (x1 - x0) * i / (n - 1)), int(y1 - (y1 - y0) * min(y / ymax, 1.0)))
            for i, y in enumerate(ys)
            if y == y
        ]
        color = colors.get(name, (120, 120, 120))
        if len(pts) > 1:
            cv2.polylines(img, [np.array(pts, np.int32)], False, color, 2, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, p, 3, color, -1)
        cv2.putText(
            img,
            name,
            (x1 - 60, y0 + 14 + 14 * k),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.4,
            color,
            1,
            cv2.LINE_AA,
        )
    return img


def report_figure(record: dict, path: Path) -> None:
    """Hole rate per bin of each family and the error quantiles: target, before, after."""
    panels = []
    t = record["target"]
    for fam in FAMILIES:
        keys = [k for k, n in t["count"][fam].items() if n >= 50]
        series = {
            name: [record[name]["hole_rate"][fam].get(k, float("nan")) for k in keys]
            for name in ("target", "before", "after")
        }
        panels.append(_panel(series, keys, f"hole rate by {fam} bin", 1.0))
    keys = [k for k, n in t["error_n"].items() if n >= 50]
    for qi, qname in ((2, "median"), (4, "95%")):
        series = {
            name: [record[name]["error_q"].get(k, [np.nan] * 5)[qi] for k in keys]
            for name in ("target", "before", "after")
        }
        top = max([abs(v) for s in series.values() for v in s if v == v] + [1.0])
        series = {k: [abs(v) for v in s] for k, s in series.items()}
        panels.append(_panel(series, keys, f"|error| {qname} by depth bin, mm/m^2", top))
    grid = np.vstack([np.hstack(panels[:3]), np.hstack(panels[3:6])])
    cv2.imwrite(str(path), grid)


def report_markdown(record: dict, target: str, figure: str) -> str:
    b, a = record["distance_before"], record["distance_after"]
    lines = [
        f"# synth tune: {target}",
        "",
        f"{len(record['frames'])} target frames, {record['evaluations']} evaluations, "
        f"{record['seconds']:.0f} s.",
        "",
        "| distance | before | after |",
        "|---|---:|---:|",
        f"| total | {b['total']:.4f} | {a['total']:.4f} |",
        f"| hole rates (mean abs difference) | {b['holes']:.4f} | {a['holes']:.4f} |",
        f"| error quantiles (/ scale) | {b['errors']:.4f} | {a['errors']:.4f} |",
    ]
    for fam in FAMILIES:
        lines.append(
            f"| holes by {fam} | {b['per_family'][fam]:.4f} | {a['per_family'][fam]:.4f} |"
        )
    lines += ["", "| parameter | before | after | bounds |", "|---|---:|---:|---|"]
    for n, p in record["params"].items():
        lines.append(f"| {n} | {p['before']:.4g} | {p['after']:.4g} | {p['bounds']} |")
    if record.get("unidentified"):
        lines += ["", "Not identified on this target, kept at their start values:", ""]
        lines += [
            f"- `{n}` = {u['value']:.4g}: {u['reason']}" for n, u in record["unidentified"].items()
        ]
    lines += [
        "",
        f"![target vs simulated statistics]({figure})",
        "",
        "Distance and statistics: see `synth.artifact_stats`.",
    ]
    return "\n".join(lines) + "\n"
