"""`model predict` on a frame as it comes off a camera: time per 1280x720 frame, network
against the classical fills at the same resolution, in one run.

    .venv/bin/python bench/predict_native.py --checkpoint CKPT [--working-width 320]
        [--size 1280 720] [--repeats 5] [--threads 2] [--out bench/results]

The frame is the real RealSense D415 frame of ``../shared/realdata-samples/d3roma-d415``
(640x360; RGB resized by area, depth by nearest neighbour to ``--size``, so its holes are
the camera's), else a synthetic plane with a box and holes. The network is
:class:`model.inference.NetworkCompleter` as ``model predict`` builds it (measured pixels kept,
the network at the checkpoint's training pixel scale, or at ``--working-width`` for
checkpoints that do not store one), end to end: resize, its own fill at working resolution,
forward, resize back. Against it: joint bilateral and the nearest fill at the full size.
Median of ``--repeats`` calls after one warm-up each. Goals (issue 2/5): network at most 1 s
a frame and at most 0.5x joint bilateral's time. Writes ``predict_native.json`` and
``predict_native.md``. Run it alone.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import cv2
import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.inference import median_ms, test_frame  # noqa: E402
from bench.machine import cpu_model  # noqa: E402
from model.completers import get_completer  # noqa: E402
from model.inference import NetworkCompleter  # noqa: E402


def median_s(fn, repeats: int) -> float:
    """Median seconds of ``repeats`` calls after one warm-up (CPU)."""
    return median_ms(fn, repeats, 1, torch.device("cpu")) / 1000


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True, type=Path)
    ap.add_argument("--working-width", type=int, default=None)
    ap.add_argument("--size", nargs=2, type=int, default=[1280, 720], metavar=("W", "H"))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    cv2.setNumThreads(args.threads)
    w, h = args.size
    rgb, raw, source = test_frame((h, w))
    net = NetworkCompleter(
        args.checkpoint, "cpu", working_width=args.working_width, keep_valid=True
    )
    scale = net.scale(w, None)
    result = {
        "command": "python bench/predict_native.py " + " ".join(argv or sys.argv[1:]),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "threads": args.threads,
        "loadavg_before": [round(x, 2) for x in os.getloadavg()],
        "frame": source,
        "size": [w, h],
        "working_size": [round(w * scale), round(h * scale)],
        "seconds": {},
    }
    out = net.complete(rgb, raw)
    assert out.shape == raw.shape and np.array_equal(out[raw > 0], raw[raw > 0])
    result["seconds"]["network"] = median_s(lambda: net.complete(rgb, raw), args.repeats)
    for name in ("joint_bilateral", "nearest"):
        c = get_completer(name)
        result["seconds"][name] = median_s(lambda c=c: c.complete(rgb, raw, None), args.repeats)
    result["loadavg_after"] = [round(x, 2) for x in os.getloadavg()]
    s = result["seconds"]
    result["goals"] = {
        "network_s_le_1": s["network"] <= 1.0,
        "network_over_joint_bilateral": s["network"] / s["joint_bilateral"],
        "network_over_joint_bilateral_le_0.5": s["network"] / s["joint_bilateral"] <= 0.5,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "predict_native.json").write_text(json.dumps(result, indent=1))
    lines = [
        "# `model predict` on a camera-resolution frame",
        "",
        f"`{result['command']}`",
        "",
        f"{result['cpu']}, {result['cores']} cores, {args.threads} threads (torch and OpenCV); "
        f"load average {result['loadavg_before']} before, {result['loadavg_after']} after. "
        f"Frame: {source} at {w}x{h}; the network ran at {result['working_size'][0]}x"
        f"{result['working_size'][1]} (measured pixels kept exactly). Median of "
        f"{args.repeats} calls after one warm-up.",
        "",
        "| method | s per frame | x joint bilateral |",
        "|---|---:|---:|",
    ]
    for name, t in s.items():
        lines.append(f"| {name} | {t:.3f} | {t / s['joint_bilateral']:.2f} |")
    g = result["goals"]
    lines += [
        "",
        f"Goals: network <= 1 s: {'met' if g['network_s_le_1'] else 'missed'}; network <= 0.5x "
        f"joint bilateral: {g['network_over_joint_bilateral']:.2f}x, "
        f"{'met' if g['network_over_joint_bilateral_le_0.5'] else 'missed'}.",
        "",
    ]
    (args.out / "predict_native.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
