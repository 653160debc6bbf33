"""How a real frame is brought to the network's scale and back, over several checkpoints.

    .venv/bin/python bench/real_paths.py --sets DATA/real --checkpoints A.pt B.pt ... \
        [--out docs/experiments/real_paths]

The four ways :class:`model.inference.NetworkCompleter` offers (``bench/real.py``'s
:data:`NETWORK_PATHS`: measured depth resized by area or nearest neighbour; whole output
resized back, or the correction added to the fill made at the frame's own resolution), each
checkpoint on the sets of ``bench/real_set.py``, holes MAE in mm pooled per sensor as in
``bench/real.py``, without the classical completers (``bench/real.py`` has them) and
without timings (a path's time is measured there, in one run with the classical fills).
Writes ``real_paths.json`` (rows ``{"checkpoint", "set", "sensor", "method", "mae_mm",
"pixels"}``) and ``real_paths.md`` (per sensor row: each checkpoint's four paths, and for
how many checkpoints each path is the lowest).
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import run_meta  # noqa: E402
from bench.real import NETWORK_PATHS, scored_frames, write_results  # noqa: E402
from model.inference import NetworkCompleter  # noqa: E402


def run(sets: Path, checkpoints: list[Path], device: str) -> list[dict]:
    """One row per (checkpoint, set, sensor, path): MAE pooled over the scored holes."""
    acc: dict[tuple, list[float]] = defaultdict(lambda: [0.0, 0])
    nets = {
        (str(c), name): NetworkCompleter(c, device, keep_valid=True, **kw)
        for c in checkpoints
        for name, kw in NETWORK_PATHS.items()
    }
    for set_name, f, mask, sensor in scored_frames(sets):
        for (ckpt, name), net in nets.items():
            err = np.abs(net.complete(f.rgb, f.depth_raw, f.camera)[mask] - f.depth_gt[mask])
            a = acc[(ckpt, set_name, sensor, name)]
            a[0] += float(err.sum())
            a[1] += int(err.size)
        print(f"{set_name}/{f.record.id}: done", file=sys.stderr, flush=True)
    return [
        {"checkpoint": c, "set": s, "sensor": n, "method": m, "mae_mm": t / k * 1000, "pixels": k}
        for (c, s, n, m), (t, k) in acc.items()
    ]


def markdown(rows: list[dict], meta: dict) -> str:
    ckpts = list(dict.fromkeys(r["checkpoint"] for r in rows))
    paths = list(NETWORK_PATHS)
    mae = {(r["checkpoint"], r["set"], r["sensor"], r["method"]): r["mae_mm"] for r in rows}
    lines = [
        "# Bringing a real frame to the network's scale: four paths, several checkpoints",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores, torch {meta['torch']}. Holes MAE in mm, "
        "pooled per sensor (as `bench/real.py`); **bold**: the lowest of the four paths.",
        "",
        "Checkpoints: " + ", ".join(f"{i + 1} = `{c}`" for i, c in enumerate(ckpts)),
        "",
        "| set | sensor | checkpoint | " + " | ".join(paths) + " |",
        "|---|---|---:|" + "---:|" * len(paths),
    ]
    wins: dict[str, int] = defaultdict(int)
    for s, n in sorted({(r["set"], r["sensor"]) for r in rows}):
        for i, c in enumerate(ckpts):
            vals = {p: mae[(c, s, n, p)] for p in paths if (c, s, n, p) in mae}
            best = min(vals, key=vals.get)
            wins[best] += 1
            cells = [f"**{vals[p]:.2f}**" if p == best else f"{vals[p]:.2f}" for p in vals]
            lines.append(f"| {s} | {n} | {i + 1} | " + " | ".join(cells) + " |")
    lines += ["", "Lowest of the four, counted over the (sensor, checkpoint) rows: "]
    lines[-1] += ", ".join(f"`{p}` {wins[p]}" for p in paths) + "."
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=Path, required=True, help="bench/real_set.py's --out")
    ap.add_argument("--checkpoints", type=Path, nargs="+", required=True)
    ap.add_argument("--out", type=Path, default=Path("docs/experiments/real_paths"))
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    rows = run(args.sets, args.checkpoints, args.device)
    if not rows:
        print(f"{args.sets}: nothing scored (build it with bench/real_set.py)", file=sys.stderr)
        return 2
    meta = run_meta("bench/real_paths.py", argv)
    write_results(args.out, "real_paths", {"meta": meta, "rows": rows}, markdown(rows, meta))
    return 0


if __name__ == "__main__":
    sys.exit(main())
