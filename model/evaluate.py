"""Evaluation: every completer on one split, pooled metrics per region, a report.

Writes ``metrics.json``, ``report.md`` (a table with the metric definitions) and one figure
per sample frame (RGB | measured depth | prediction | ground truth | error).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import torch

from model.completers import Completer, NearestFill, RawInput
from model.data import arrays_to_sample
from model.metrics import METRIC_DEFINITIONS, REGIONS, RegionMetrics
from model.train import build_from_checkpoint, load_checkpoint, resolve_device
from realdata.camera import CameraInfo
from realdata.frames import iter_frames, report_broken_frame


class NetworkCompleter:
    """A trained :class:`DepthCompletionNet` behind the completer interface."""

    name = "network"

    def __init__(self, checkpoint: str | Path, device: str = "auto"):
        self.device = resolve_device(device)
        self.net = build_from_checkpoint(load_checkpoint(checkpoint, self.device), self.device)

    @torch.no_grad()
    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        s = arrays_to_sample(rgb, depth_raw)
        b = {k: v[None].to(self.device) for k, v in s.items()}
        return self.net(b["rgb"], b["fill"], b["mask"])[0, 0].cpu().numpy()


def colorize_depth(depth: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 RGB, turbo colour map over [lo, hi], black = no depth."""
    t = np.clip((depth - lo) / max(hi - lo, 1e-6), 0, 1)
    img = cv2.applyColorMap((t * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    img = img.copy()
    img[depth <= 0] = 0
    return img


def colorize_error(err: np.ndarray, valid: np.ndarray, max_m: float) -> np.ndarray:
    """(H, W) absolute error, metres -> (H, W, 3) uint8 RGB (inferno over [0, max_m])."""
    t = np.clip(err / max_m, 0, 1)
    img = cv2.applyColorMap((t * 255).astype(np.uint8), cv2.COLORMAP_INFERNO)[..., ::-1].copy()
    img[~valid] = 0
    return img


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


def evaluate(
    checkpoint: str | Path,
    data: str | Path,
    out: str | Path,
    split: str = "val",
    device: str = "auto",
    figures: int = 4,
) -> dict:
    """Score the network and the classical completers on ``split`` of ``data``.

    Returns and writes ``{"split", "frames", "definitions", "methods": {name: {region:
    {RMSE, MAE, Rel, pixels}}}}``.
    """
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    completers: list[Completer] = [RawInput(), NearestFill(), NetworkCompleter(checkpoint, device)]
    metrics = {c.name: RegionMetrics() for c in completers}
    fig_paths = []
    n = 0
    skipped = []

    def skip(rec, err):
        report_broken_frame(rec, err)
        skipped.append({"frame": rec.id, "error": str(err)})

    for frame in iter_frames(data, split=split, on_error=skip):
        preds = {}
        for c in completers:
            preds[c.name] = c.complete(frame.rgb, frame.depth_raw, frame.camera)
            metrics[c.name].add(preds[c.name], frame.depth_raw, frame.depth_gt)
        if n < figures:
            fig = sample_figure(frame.rgb, frame.depth_raw, preds["network"], frame.depth_gt, 0.02)
            p = out / "figures" / f"{frame.record.id.replace('/', '__')}.png"
            cv2.imwrite(str(p), fig[..., ::-1])
            fig_paths.append(p.relative_to(out).as_posix())
        n += 1
    if n == 0:
        raise ValueError(f"{Path(data) / 'frames.jsonl'}: no frames in split {split!r}")
    result = {
        "split": split,
        "frames": n,
        "data": str(data),
        "checkpoint": str(checkpoint),
        "definitions": METRIC_DEFINITIONS,
        "pooling": "pooled over the pixels of all frames",
        "methods": {name: m.result() for name, m in metrics.items()},
        "figures": fig_paths,
        "skipped": skipped,
    }
    (out / "metrics.json").write_text(json.dumps(result, indent=1))
    (out / "report.md").write_text(render_report(result))
    return result


def render_report(result: dict) -> str:
    """Markdown report of an evaluation result."""
    methods = result["methods"]
    lines = [
        "# Depth completion: evaluation report",
        "",
        f"Split `{result['split']}` of `{result['data']}`: {result['frames']} frames; "
        f"checkpoint `{result['checkpoint']}`.",
        "",
        "| method | region | pixels | RMSE (mm) | MAE (mm) | Rel |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for name, regions in methods.items():
        for region in REGIONS:
            r = regions[region]
            lines.append(
                f"| {name} | {region} | {r['pixels']} | {r['RMSE'] * 1000:.2f} | "
                f"{r['MAE'] * 1000:.2f} | {r['Rel']:.4f} |"
            )
    net, fill = methods["network"]["holes"]["MAE"], methods["nearest_fill"]["holes"]["MAE"]
    if np.isfinite(net) and np.isfinite(fill) and fill > 0:
        verdict = "beats" if net < fill else "does not beat"
        lines += [
            "",
            f"On holes the network {verdict} the nearest fill: MAE {net * 1000:.2f} mm against "
            f"{fill * 1000:.2f} mm ({(fill - net) / fill * 100:+.1f}% of the fill's error "
            "removed).",
        ]
    lines += [
        "",
        "Definitions (" + result["pooling"] + "; regions: `all` = valid ground truth, "
        "`holes` = valid ground truth where the measured depth is missing):",
        "",
    ]
    lines += [f"- {k}: {v}" for k, v in result["definitions"].items()]
    if result["skipped"]:
        lines += ["", f"{len(result['skipped'])} broken frame(s) skipped:", ""]
        lines += [f"- `{s['frame']}`: {s['error']}" for s in result["skipped"]]
    lines += ["", "## Samples", "", "RGB | measured depth | prediction | ground truth | error", ""]
    lines += [f"![{p}]({p})" for p in result["figures"]]
    return "\n".join(lines) + "\n"
