"""Evaluation: the network and every classical completer on one split, one report.

Writes ``metrics.json`` (every method, group and region, pooled and frame-averaged),
``report.md`` (tables with the metric definitions) and one figure per sample frame (RGB |
measured depth | prediction | ground truth | error).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import cv2
import numpy as np

from model.completers import Completer, get_completer
from model.inference import NetworkCompleter
from model.metrics import (
    METRIC_DEFINITIONS,
    EvalItem,
    definitions_markdown,
    markdown_table,
    score_items,
)
from model.plots import line_plot, save_rgb
from realdata.colormap import colorize
from realdata.frames import (
    FrameError,
    atomic_write_json,
    frame_labels,
    load_frame,
    material_names,
    read_manifest,
    report_broken_frame,
)

# The classical completers scored beside the network, in report order.
BASELINES = ("input", "nearest", "telea", "ip_basic", "joint_bilateral", "colorization")


def colorize_depth(depth: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 RGB, turbo colour map over [lo, hi], black = no depth."""
    return colorize(depth, lo, hi)


def colorize_error(err: np.ndarray, valid: np.ndarray, max_m: float) -> np.ndarray:
    """(H, W) absolute error, metres -> (H, W, 3) uint8 RGB (inferno over [0, max_m])."""
    return colorize(err, 0.0, max_m, valid, cmap="inferno")


def sample_figure(
    rgb: np.ndarray, depth_raw: np.ndarray, pred: np.ndarray, depth_gt: np.ndarray, err_max_m: float
) -> np.ndarray:
    """(H, 5W + 4*gap, 3) uint8 panel: RGB | measured | prediction | ground truth | |error|."""
    valid = depth_gt > 0
    lo, hi = np.percentile(depth_gt[valid], [1, 99]) if valid.any() else (0.0, 1.0)
    panels = [
        rgb,
        colorize_depth(depth_raw, lo, hi),
        colorize_depth(pred, lo, hi),
        colorize_depth(depth_gt, lo, hi),
        colorize_error(np.abs(pred - depth_gt), valid, err_max_m),
    ]
    labels = [
        "RGB",
        "measured",
        "prediction",
        "ground truth",
        f"|error| 0-{err_max_m * 1000:.0f} mm",
    ]
    out = []
    for img, label in zip(panels, labels, strict=True):
        img = np.ascontiguousarray(img)
        cv2.putText(
            img, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA
        )
        out.append(img)
        out.append(np.full((img.shape[0], 4, 3), 255, np.uint8))
    return np.concatenate(out[:-1], axis=1)


def _iter_eval_frames(data: Path, split: str, on_error):
    """Frames of ``split`` with their material image when the frame has one."""
    for rec in read_manifest(data):
        if rec.split != split:
            continue
        extras = tuple(k for k in ("material", "instance") if k in rec.paths)
        try:
            yield load_frame(data, rec, extras)
        except FrameError as err:
            on_error(rec, err)


def _progress(done: int, total: int, seconds: float, end: bool = False) -> None:
    """``evaluate: n/N frames ... ETA`` on stderr, one line every 8 frames and at the end."""
    if not (end or (done and done % 8 == 0)):
        return
    eta = int(seconds / done * (total - done)) if done else 0
    line = f"evaluate: {done}/{total} frames, {seconds:.0f} s, ETA {eta // 60}m{eta % 60:02d}s"
    print(line, file=sys.stderr, flush=True)


def evaluate(
    checkpoint: str | Path,
    data: str | Path,
    out: str | Path,
    split: str = "val",
    device: str = "auto",
    figures: int = 4,
    baselines: tuple[str, ...] = BASELINES,
    flip: bool = True,
) -> dict:
    """Score the network of ``checkpoint`` and the classical ``baselines`` on ``split``
    (``flip``: the network's prediction averaged with its mirror image's, as ``model
    predict`` runs it).

    Returns and writes ``{"split", "frames", "definitions", "methods": {name:
    MetricsAccumulator.result()}, "seconds_per_frame": {name: s}, ...}``.
    """
    data, out = Path(data), Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    completers: list[Completer] = [get_completer(b) for b in baselines]
    completers.append(NetworkCompleter(checkpoint, device, flip=flip))
    seconds = {c.name: 0.0 for c in completers}
    fig_paths: list[str] = []
    skipped = []
    labels: dict[str, dict] = {}  # scene -> labels, for datasets without them in the manifest
    by_depth = {c.name: ErrorByDepth() for c in completers}

    def skip(rec, err):
        report_broken_frame(rec, err)
        skipped.append({"frame": rec.id, "error": str(err)})

    def items():
        for frame in _iter_eval_frames(data, split, skip):
            material = frame.extras.get("material")
            names = None
            if material is not None:
                names = material_names(frame_labels(data, frame.record, labels))
            yield EvalItem(
                frame.depth_raw,
                frame.depth_gt,
                frame.record.domain,
                frame,
                instance=frame.extras.get("instance"),
                material=material,
                material_names=names,
            )

    def timed(c: Completer):
        def predict(item: EvalItem) -> np.ndarray:
            t0 = time.perf_counter()
            f = item.source
            pred = c.complete(f.rgb, f.depth_raw, f.camera)
            seconds[c.name] += time.perf_counter() - t0
            return pred

        return predict

    def after(item: EvalItem, preds: dict[str, np.ndarray]) -> None:
        nonlocal n
        for name, pred in preds.items():
            by_depth[name].add(pred, item.depth_raw, item.depth_gt)
        if n < figures:
            f = item.source
            fig = sample_figure(f.rgb, f.depth_raw, preds["network"], f.depth_gt, 0.02)
            p = out / "figures" / f"{f.record.id.replace('/', '__')}.png"
            cv2.imwrite(str(p), fig[..., ::-1])
            fig_paths.append(p.relative_to(out).as_posix())
        n += 1
        _progress(n, total, time.perf_counter() - t_start)

    n = 0
    total = sum(1 for r in read_manifest(data) if r.split == split)
    t_start = time.perf_counter()
    metrics = score_items(items(), {c.name: timed(c) for c in completers}, after)
    _progress(n, total, time.perf_counter() - t_start, end=True)
    if n == 0:
        raise ValueError(f"{data / 'frames.jsonl'}: no frames in split {split!r}")
    result = {
        "split": split,
        "frames": n,
        "data": str(data),
        "checkpoint": str(checkpoint),
        "fill": completers[-1].fill,
        "definitions": METRIC_DEFINITIONS,
        "methods": {name: m.result() for name, m in metrics.items()},
        "seconds_per_frame": {name: s / n for name, s in seconds.items()},
        "error_by_depth": {name: e.result() for name, e in by_depth.items()},
        "figures": fig_paths,
        "skipped": skipped,
    }
    for region in ("holes", "all"):
        series = {
            name: (r["depth_m"], [v * 1000 for v in r[f"{region}_MAE"]])
            for name, r in result["error_by_depth"].items()
            if name != "input"
        }
        img = line_plot(series, f"MAE on {region} against true depth", "depth (m)", "MAE (mm)")
        save_rgb(out / "figures" / f"error_by_depth_{region}.png", img)
    atomic_write_json(out / "metrics.json", result)  # a region without pixels is null
    (out / "report.md").write_text(render_report(result))
    return result


class ErrorByDepth:
    """Pooled MAE in bins of true depth (``bin_m`` wide, from 0), for ``all`` and ``holes``."""

    def __init__(self, bin_m: float = 0.1, max_m: float = 10.0):
        self.bin_m = bin_m
        n = int(np.ceil(max_m / bin_m))
        self.sums = {r: np.zeros(n) for r in ("all", "holes")}
        self.counts = {r: np.zeros(n, np.int64) for r in ("all", "holes")}

    def add(self, pred: np.ndarray, depth_raw: np.ndarray, depth_gt: np.ndarray) -> None:
        valid = depth_gt > 0
        for region, m in (("all", valid), ("holes", valid & ~(depth_raw > 0))):
            b = np.minimum((depth_gt[m] / self.bin_m).astype(np.int64), len(self.sums[region]) - 1)
            err = np.abs(pred[m].astype(np.float64) - depth_gt[m])
            self.sums[region] += np.bincount(b, err, minlength=len(self.sums[region]))
            self.counts[region] += np.bincount(b, minlength=len(self.counts[region]))

    def result(self) -> dict:
        """Bins with pixels: their centre depth_m, and MAE (m) and pixel count per region."""
        used = np.flatnonzero(self.counts["all"])
        out = {"depth_m": [(i + 0.5) * self.bin_m for i in used]}
        for r in ("all", "holes"):
            c = self.counts[r][used]
            out[f"{r}_MAE"] = [
                float(s / k) if k else float("nan")
                for s, k in zip(self.sums[r][used], c, strict=True)
            ]
            out[f"{r}_pixels"] = [int(k) for k in c]
        return out


def verdict_lines(methods: dict, fill: str | None = None) -> list[str]:
    """Sentences comparing the network with the best classical completer (and with the fill it
    corrects, ``fill``) on ``parts_holes`` and ``holes`` (pooled MAE of group ``all``)."""

    def mae(name: str, region: str) -> float:
        return methods[name]["all"][region]["pooled"]["MAE"]

    lines = []
    for region in ("parts_holes", "holes"):
        net = mae("network", region)
        classical = {k: mae(k, region) for k in methods if k not in ("network", "input")}
        classical = {k: v for k, v in classical.items() if np.isfinite(v) and v > 0}
        if not np.isfinite(net) or not classical:
            continue
        best = min(classical, key=classical.get)
        refs = [(f"the best classical completer (`{best}`)", best)]
        if fill and fill in classical and fill != best:
            refs.append((f"its own fill (`{fill}`)", fill))
        for label, name in refs:
            ref = classical[name]
            verdict = "beats" if net < ref else "does not beat"
            lines.append(
                f"On `{region}` the network {verdict} {label}: MAE {net * 1000:.2f} mm against "
                f"{ref * 1000:.2f} mm (ratio {net / ref:.2f})."
            )
    return [" ".join(lines), ""] if lines else []


def render_report(result: dict) -> str:
    """Markdown report of an evaluation result."""
    methods = result["methods"]
    lines = [
        "# Depth completion: evaluation report",
        "",
        f"Split `{result['split']}` of `{result['data']}`: {result['frames']} frames; "
        f"checkpoint `{result['checkpoint']}`.",
        "",
        markdown_table(methods, "all", "pooled"),
    ]
    lines += verdict_lines(methods, result.get("fill"))
    lines += [markdown_table(methods, "all", "frame_mean")]
    groups = [g for g in methods["network"] if g != "all"]
    if groups:
        lines += ["## Per domain and material (pooled)", ""]
        for g in groups:
            lines += [markdown_table(methods, g, "pooled")]
    lines += ["## Time", "", "| method | ms per frame |", "|---|---:|"]
    lines += [f"| {k} | {v * 1000:.1f} |" for k, v in result["seconds_per_frame"].items()]
    lines += ["", "## Definitions", "", definitions_markdown()]
    if result["skipped"]:
        lines += ["", f"{len(result['skipped'])} broken frame(s) skipped:", ""]
        lines += [f"- `{s['frame']}`: {s['error']}" for s in result["skipped"]]
    lines += ["", "## Error against depth", ""]
    lines += [
        "![holes](figures/error_by_depth_holes.png)",
        "![all](figures/error_by_depth_all.png)",
    ]
    lines += ["", "## Samples", "", "RGB | measured depth | prediction | ground truth | error", ""]
    lines += [f"![{p}]({p})" for p in result["figures"]]
    return "\n".join(lines) + "\n"
