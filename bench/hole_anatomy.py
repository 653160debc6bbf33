"""Where the error in the holes is: by distance into the hole, on parts and table, near edges.

    .venv/bin/python bench/hole_anatomy.py --checkpoint RUN/checkpoints/last.pt --data DATA
        [--out bench/results] [--name hole_anatomy]

Scores a trained network and the classical completer it is a residual over (the
checkpoint's ``model.fill``, e.g. joint bilateral) on the ``val`` frames of ``--data`` (a
frame-format dataset with an instance pass), and splits the hole pixels (no measured depth,
ground truth present) into:

- parts (instance id > 0) and table;
- distance into the hole: the Euclidean distance in pixels to the nearest measured pixel
  (OpenCV's 3x3 distance transform; 1 = next to a measured pixel), binned 1, 2, 3-4, 5-8, >8;
- next to a depth edge of the ground truth or not: within 2 pixels of a pixel where the
  ground truth steps by more than ``--edge-m`` (default 0.01 m) between neighbours (the
  3x3 Sobel responses in x and y, summed, over 4).

For each bin: its share of the region's pixels, the network's and the fill's MAE (mm) and
the bin's share of the network's error. Writes ``NAME.json`` and ``NAME.md``. CPU-light (one
forward pass per frame); it trains nothing.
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

from bench.hole_distance import hole_distance  # noqa: E402
from bench.learning import load_split, network_predictor  # noqa: E402
from bench.machine import cpu_model  # noqa: E402
from model.checkpoint import load_network  # noqa: E402

DIST_BINS = ((0.0, 1.5, "1"), (1.5, 2.5, "2"), (2.5, 4.5, "3-4"), (4.5, 8.5, "5-8"))
DIST_BINS += ((8.5, float("inf"), ">8"),)


def anatomy(frames, predict, fill: str, edge_m: float) -> dict:
    """Sums per (region, bin) of pixel count and absolute errors (mm) of network and fill."""
    sums: dict[str, dict[str, list[float]]] = {}

    def add(region: str, name: str, sel, e_net, e_fill) -> None:
        s = sums.setdefault(region, {}).setdefault(name, [0, 0.0, 0.0])
        s[0] += int(sel.sum())
        s[1] += float(e_net[sel].sum())
        s[2] += float(e_fill[sel].sum())

    for f in frames:
        if f.instance is None:
            raise SystemExit("hole_anatomy: the val frames need an instance pass")
        pred = predict(f)
        base = f.fills[fill]  # computed once by the predictor
        hole = (f.raw <= 0) & (f.gt > 0)
        dist = hole_distance(f.raw)
        grad = np.abs(cv2.Sobel(f.gt, cv2.CV_32F, 1, 0, ksize=3)) + np.abs(
            cv2.Sobel(f.gt, cv2.CV_32F, 0, 1, ksize=3)
        )
        edge = cv2.dilate((grad > 4 * edge_m).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        e_net = np.abs(pred - f.gt) * 1000
        e_fill = np.abs(base - f.gt) * 1000
        for region, sel in (
            ("parts", hole & (f.instance > 0)),
            ("table", hole & (f.instance <= 0)),
        ):
            add(region, "all", sel, e_net, e_fill)
            for lo, hi, name in DIST_BINS:
                add(region, f"distance {name}", sel & (dist >= lo) & (dist < hi), e_net, e_fill)
            add(region, "next to a depth edge", sel & edge, e_net, e_fill)
            add(region, "away from depth edges", sel & ~edge, e_net, e_fill)
    out = {}
    for region, bins in sums.items():
        n_all, err_all = bins["all"][0], bins["all"][1]
        out[region] = {
            name: {
                "pixels": n,
                "share_of_pixels": n / n_all if n_all else float("nan"),
                "network_mae_mm": en / n if n else float("nan"),
                "fill_mae_mm": ef / n if n else float("nan"),
                "share_of_network_error": en / err_all if err_all else float("nan"),
            }
            for name, (n, en, ef) in bins.items()
        }
    return out


def markdown(result: dict, meta: dict) -> str:
    lines = [
        "# Where the error in the holes is",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores. Checkpoint `{meta['checkpoint']}` (residual over "
        f"`{meta['fill']}`), {meta['frames']} val frames of `{meta['data']}`. Hole pixels (no "
        "measured depth, ground truth present); distance: pixels to the nearest measured one; "
        f"depth edge: within 2 px of a ground-truth step above {meta['edge_m']} m.",
        "",
    ]
    for region, bins in result.items():
        lines += [
            f"## {region}",
            "",
            "| pixels | share of pixels | network MAE mm | fill MAE mm | share of network error |",
            "|---|---:|---:|---:|---:|",
        ]
        for name, b in bins.items():
            lines.append(
                f"| {name} | {b['share_of_pixels']:.1%} | {b['network_mae_mm']:.2f} | "
                f"{b['fill_mae_mm']:.2f} | {b['share_of_network_error']:.1%} |"
            )
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True, type=Path)
    ap.add_argument("--data", required=True, type=Path)
    ap.add_argument("--edge-m", type=float, default=0.01)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--name", default="hole_anatomy")
    args = ap.parse_args(argv)
    dev = torch.device(args.device)
    net = load_network(args.checkpoint, dev).eval()
    fill = net.cfg.fill
    frames = load_split(args.data)
    result = anatomy(frames, network_predictor(net, fill, dev), fill, args.edge_m)
    meta = {
        "command": "python bench/hole_anatomy.py " + " ".join(argv or sys.argv[1:]),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "checkpoint": str(args.checkpoint),
        "data": str(args.data),
        "fill": fill,
        "frames": len(frames),
        "edge_m": args.edge_m,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{args.name}.json").write_text(json.dumps({**meta, "regions": result}, indent=1))
    (args.out / f"{args.name}.md").write_text(markdown(result, meta))
    print((args.out / f"{args.name}.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
