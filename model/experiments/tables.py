"""Markdown tables and training-curve figures of the experiments (millimetres)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def mm(x: float | None, digits: int = 2) -> str:
    if x is None or not np.isfinite(x):
        return "—"
    return f"{x * 1000:.{digits}f}"


def delta(x: float, base: float) -> str:
    if not (np.isfinite(x) and np.isfinite(base)):
        return "—"
    pct = f" ({100 * (x - base) / base:+.0f} %)" if base else ""
    return f"{(x - base) * 1000:+.2f}{pct}"


def md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "/") for c in cells) + " |"

    return "\n".join([line(header), line(["---"] * len(header)), *map(line, rows)]) + "\n"


def _smooth(y: np.ndarray) -> np.ndarray:
    """Running mean over ~2 % of the points (at least 1), so noisy curves stay readable."""
    k = max(1, len(y) // 50)
    if k == 1:
        return y
    c = np.cumsum(np.insert(y, 0, 0.0))
    head = c[1:k] / np.arange(1, k)
    return np.concatenate([head, (c[k:] - c[:-k]) / k])


def plot_curves(
    curves: dict[str, tuple[np.ndarray, np.ndarray]],
    path: str | Path,
    title: str = "",
    ylabel: str = "train MAE (mm, log)",
    scale: float = 1000.0,
) -> Path:
    """Write a PNG of ``{name: (steps, values)}``, values times ``scale``, one line each, on a
    log y axis (:func:`model.plots.line_plot`); curves are smoothed by a running mean over
    ~2 % of their points."""
    from model.plots import line_plot, save_rgb

    series = {
        k: (np.asarray(x), _smooth(np.asarray(y, np.float64) * scale))
        for k, (x, y) in curves.items()
    }
    path = Path(path)
    save_rgb(path, line_plot(series, title, "step", ylabel, size=(900, 540), log_y=True))
    return path
