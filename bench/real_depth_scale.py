"""Diagnostic: does the network lose on real frames because their depth is outside its
training range? Scores it on ``bench/real_set.py``'s sets as it is and with each frame's
depth scaled so that its median valid depth is ``--target-m`` (a pinhole image of a scene
scaled by k is the same image with depth times k; the prediction is divided by k again),
beside its own joint-bilateral fill.

    .venv/bin/python bench/real_depth_scale.py --sets DATA/real --checkpoint CKPT [--target-m 0.5]

Prints MAE in mm over the scored hole pixels, pooled per (set, sensor), and the mean of the
frames' median depths.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.real import SETS, scored, sensor_of  # noqa: E402
from model.completers import get_completer  # noqa: E402
from model.inference import NetworkCompleter  # noqa: E402
from realdata.frames import iter_frames, report_broken_frame  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=Path, required=True)
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--target-m", type=float, default=0.5)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    net = NetworkCompleter(args.checkpoint, "cpu", keep_valid=True)
    jb = get_completer("joint_bilateral")
    acc: dict = defaultdict(lambda: defaultdict(lambda: [0.0, 0]))
    for set_name in SETS:
        root = args.sets / set_name
        if not (root / "frames.jsonl").is_file():
            continue
        for f in iter_frames(root, on_error=report_broken_frame):
            m = scored(f)
            if not m.any():
                continue
            key = f"{set_name} / {sensor_of(f, set_name)}"
            med = float(np.median(f.depth_raw[f.depth_raw > 0]))
            k = args.target_m / med
            preds = {
                "joint_bilateral": jb.complete(f.rgb, f.depth_raw, f.camera),
                "network": net.complete(f.rgb, f.depth_raw, f.camera),
                "network, depth scaled": net.complete(f.rgb, f.depth_raw * k, f.camera) / k,
            }
            for name, p in preds.items():
                a = acc[key][name]
                a[0] += float(np.abs(p[m] - f.depth_gt[m]).sum() * 1000)
                a[1] += int(m.sum())
            acc[key]["median depth (m)"][0] += med
            acc[key]["median depth (m)"][1] += 1
    names = ["joint_bilateral", "network", "network, depth scaled", "median depth (m)"]
    print("| set / sensor | " + " | ".join(names) + " |")
    print("|---|" + "---:|" * len(names))
    for key, d in acc.items():
        print(f"| {key} | " + " | ".join(f"{d[n][0] / d[n][1]:.2f}" for n in names) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
