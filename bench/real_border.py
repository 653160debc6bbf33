"""Where in a transferred mask the network loses: holes joined to the image border or not.

    .venv/bin/python bench/real_border.py --sets DATA/real \
        --checkpoints sevenscenes=A.pt d435=B.pt [--native-fill] [--out O]

Each scored frame of ``bench/real.py``'s sets (hole transfer, 7-Scenes fused truth) whose
sensor has a checkpoint (``NAME=CHECKPOINT`` as ``bench/real_loso.py``'s: NAME a dataset of
``imported/``, the run that never saw it) is split into its scored pixels in holes joined to
the image border (8-connected to a pixel of the first or last row or column: a stereo
camera's unmatched band at one side, a depth-to-colour registration border) and those in
holes inside the frame; each part is scored for the network and every classical completer at
the frame's own resolution. Holes MAE in mm pooled per (set, sensor, mask, part), the mask
being the frame's view (``holes_<sensor>`` of the sensor that lent it). Writes
``real_border.json`` (rows ``{"set", "sensor", "mask", "region", "method", "mae_mm",
"pixels"}``) and ``real_border.md``.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import run_meta  # noqa: E402
from bench.real import (  # noqa: E402
    CLASSICAL,
    NETWORK,
    held_out_sensors,
    parse_checkpoints,
    scored_frames,
    write_results,
)
from model.completers import get_completer  # noqa: E402
from model.inference import NetworkCompleter  # noqa: E402

REGIONS = ("border", "interior")


def border_holes(depth_raw: np.ndarray) -> np.ndarray:
    """(H, W) bool: the holes (depth <= 0) 8-connected to a pixel of the image's first or last
    row or column."""
    holes = (depth_raw <= 0).astype(np.uint8)
    _, label = cv2.connectedComponents(holes, connectivity=8)
    edge = np.unique(np.concatenate([label[0], label[-1], label[:, 0], label[:, -1]]))
    return np.isin(label, edge[edge > 0])


def run(sets: Path, checkpoints: dict[str, Path], device: str, native_fill: bool) -> list[dict]:
    """One row per (set, sensor, mask, region, method) of the sensors with a checkpoint."""
    by_sensor = held_out_sensors(sets / "imported", list(checkpoints))
    completers = {m: get_completer(m) for m in CLASSICAL}
    nets = {
        n: NetworkCompleter(c, device, keep_valid=True, native_fill=native_fill)
        for n, c in checkpoints.items()
    }
    acc: dict[tuple, list[float]] = defaultdict(lambda: [0.0, 0])
    for set_name, f, mask, sensor in scored_frames(sets):
        held = by_sensor.get(sensor)
        if held is None:
            continue
        border = border_holes(f.depth_raw)
        parts = {"border": mask & border, "interior": mask & ~border}
        for method, c in [*completers.items(), (NETWORK, nets[held])]:
            out = c.complete(f.rgb, f.depth_raw, f.camera)
            for region, sel in parts.items():
                err = np.abs(out[sel] - f.depth_gt[sel])
                a = acc[(set_name, sensor, f.record.view, region, method)]
                a[0] += float(err.sum())
                a[1] += int(err.size)
        print(f"{set_name}/{f.record.id}: done", file=sys.stderr, flush=True)
    return [
        {"set": s, "sensor": n, "mask": k, "region": r, "method": m,
         "mae_mm": t / p * 1000 if p else float("nan"), "pixels": p}
        for (s, n, k, r, m), (t, p) in acc.items()
    ]  # fmt: skip


def markdown(rows: list[dict], meta: dict) -> str:
    mae = {(r["set"], r["sensor"], r["mask"], r["region"], r["method"]): r for r in rows}
    lines = [
        "# Holes joined to the image border, and the others",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores, torch {meta['torch']}. Holes MAE in mm per "
        "transferred mask (the frame's view) and part of its scored pixels; `*`: the network "
        "at or below the best classical of that cell.",
        "",
        "| set | sensor | mask | part | pixels | best classical | network |",
        "|---|---|---|---|---:|---:|---:|",
    ]
    for s, n, k, r in sorted({key[:4] for key in mae}, key=lambda x: (*x[:3], REGIONS.index(x[3]))):
        cells = {m: mae[(s, n, k, r, m)]["mae_mm"] for m in CLASSICAL}
        pixels = mae[(s, n, k, r, NETWORK)]["pixels"]
        if not pixels:
            continue
        best = min(cells, key=cells.get)
        net = mae[(s, n, k, r, NETWORK)]["mae_mm"]
        star = "*" if net <= cells[best] else ""
        lines.append(
            f"| {s} | {n} | {k} | {r} | {pixels} | {cells[best]:.2f} ({best}) | {net:.2f}{star} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=Path, required=True, help="bench/real_set.py's --out")
    ap.add_argument("--checkpoints", nargs="+", required=True, metavar="NAME=CHECKPOINT")
    ap.add_argument("--out", type=Path, default=Path("docs/experiments/real_border"))
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--native-fill", action="store_true", help="as bench/real_loso.py's")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    rows = run(args.sets, parse_checkpoints(args.checkpoints), args.device, args.native_fill)
    if not rows:
        print(f"{args.sets}: nothing scored (build it with bench/real_set.py)", file=sys.stderr)
        return 2
    meta = run_meta("bench/real_border.py", argv)
    write_results(args.out, "real_border", {"meta": meta, "rows": rows}, markdown(rows, meta))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
