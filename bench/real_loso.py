"""Per-sensor networks: each real sensor scored by its own checkpoint (left out, or tuned on it).

    .venv/bin/python bench/real_loso.py --sets DATA/real \
        --checkpoints sevenscenes=A.pt d435=B.pt ... [--out docs/experiments/real_loso]

Each ``NAME=CHECKPOINT`` names a dataset of ``bench/real_set.py``'s ``imported/`` folder and
the checkpoint of the run whose real training frames left that dataset out
(``docs/experiments/real_loso.sh`` makes them: every other sensor's frames, by hole
transfer). The frames of the scored sets (``bench/real.py``'s, hole transfer and 7-Scenes
fused truth) whose depth comes from NAME's sensor are completed by that checkpoint as
``bench/real.py``'s ``network`` (``model predict``'s default path) and by every classical
completer at the frame's own resolution; holes MAE in mm pooled per set and sensor as in
``bench/real.py``. A sensor without a checkpoint is left out, and said so. The checkpoint of
an own-frame tuning (``docs/experiments/real_own.sh``) saw NAME's frames with every scored
pixel removed, so the report's title claims neither. Writes
``real_loso.json`` (rows ``{"set", "sensor", "held_out", "checkpoint", "method", "mae_mm",
"pixels"}``) and ``real_loso.md`` (per row the best classical, the network and their ratio).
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


def run(
    sets: Path,
    checkpoints: dict[str, Path],
    device: str,
    by_frame: list[dict] | None = None,
    native_fill: bool | str = False,
    working_width: int | None = None,
) -> list[dict]:
    """One row per (set, sensor, method) of the sensors with a checkpoint: pooled MAE; with
    ``by_frame`` a list, one row per frame and method is appended to it too (``frame``: the
    frame's id). ``native_fill``: the networks' correction and choice resized back onto their
    fills made at the frame's size (:class:`model.inference.NetworkCompleter`);
    ``working_width``: the width in pixels the networks run at instead of their checkpoint's
    pixel scale (``model predict --working-width``; 0 = each frame's own)."""
    by_sensor = held_out_sensors(sets / "imported", list(checkpoints))
    completers = {m: get_completer(m) for m in CLASSICAL}
    nets = {
        name: NetworkCompleter(
            c, device, keep_valid=True, native_fill=native_fill, working_width=working_width
        )
        for name, c in checkpoints.items()
    }
    acc: dict[tuple, list[float]] = defaultdict(lambda: [0.0, 0])
    left_out: set[str] = set()
    for set_name, f, mask, sensor in scored_frames(sets):
        held = by_sensor.get(sensor)
        if held is None:
            left_out.add(sensor)
            continue
        gt = f.depth_gt[mask]
        for method, c in [*completers.items(), (NETWORK, nets[held])]:
            err = np.abs(c.complete(f.rgb, f.depth_raw, f.camera)[mask] - gt)
            a = acc[(set_name, sensor, held, method)]
            a[0] += float(err.sum())
            a[1] += int(err.size)
            if by_frame is not None:
                by_frame.append({"set": set_name, "sensor": sensor, "frame": f.record.id,
                                 "method": method, "mae_mm": float(err.mean()) * 1000,
                                 "pixels": int(err.size)})  # fmt: skip
        print(f"{set_name}/{f.record.id}: done ({held} held out)", file=sys.stderr, flush=True)
    for sensor in sorted(left_out):
        print(f"{sensor}: no checkpoint holds it out; left out", file=sys.stderr)
    return [
        {
            "set": s,
            "sensor": n,
            "held_out": h,
            "checkpoint": str(checkpoints[h]),
            "method": m,
            "mae_mm": t / k * 1000,
            "pixels": k,
        }
        for (s, n, h, m), (t, k) in acc.items()
    ]


def markdown(rows: list[dict], meta: dict, by_frame: list[dict] = ()) -> str:
    mae = {(r["set"], r["sensor"], r["method"]): r["mae_mm"] for r in rows}
    held = {(r["set"], r["sensor"]): r["held_out"] for r in rows}
    lines = [
        "# Per-sensor networks: each real sensor scored by its own checkpoint",
        "",
        "A left-out run (`docs/experiments/real_loso.sh`) never saw its sensor; an own-frame "
        "tuning (`real_own.sh`) saw its frames with every scored pixel removed.",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores, torch {meta['torch']}. Holes MAE in mm, pooled "
        "per sensor (as `bench/real.py`); `*`: the network at or below the best classical.",
        "",
        "| set | sensor | held out | best classical | network | network / best |",
        "|---|---|---|---:|---:|---:|",
    ]
    wins = 0
    keys = sorted(held)
    for s, n in keys:
        classical = {m: mae[(s, n, m)] for m in CLASSICAL if (s, n, m) in mae}
        best = min(classical, key=classical.get)
        net = mae[(s, n, NETWORK)]
        win = net <= classical[best]
        wins += win
        lines.append(
            f"| {s} | {n} | {held[(s, n)]} | {classical[best]:.2f} ({best}) | "
            f"{net:.2f}{'*' if win else ''} | {net / classical[best]:.3f} |"
        )
    lines += ["", f"Network at or below the best classical on {wins} of {len(keys)} rows."]
    if by_frame:
        lines += per_frame_lines(rows, by_frame)
    return "\n".join(lines) + "\n"


def per_frame_lines(rows: list[dict], by_frame: list[dict]) -> list[str]:
    """Per (set, sensor): on how many of its frames the network is at or below the row's best
    classical completer (the pooled one), and the range of network / that completer."""
    mae = {(r["set"], r["sensor"], r["method"]): r["mae_mm"] for r in rows}
    frame = {(r["set"], r["sensor"], r["frame"], r["method"]): r["mae_mm"] for r in by_frame}
    lines = [
        "",
        "## Per frame",
        "",
        "Each scored frame against the completer that is the row's best classical, pooled "
        "(with `bench/real_placements.py`'s sets: one frame per placement of a mask).",
        "",
        "| set | sensor | best classical | frames | network at or below it "
        "| network / it, min-median-max |",
        "|---|---|---|---:|---:|---|",
    ]
    for s, n in sorted({(r["set"], r["sensor"]) for r in rows}):
        classical = {m: mae[(s, n, m)] for m in CLASSICAL if (s, n, m) in mae}
        best = min(classical, key=classical.get)
        ids = sorted({k[2] for k in frame if k[:2] == (s, n)})
        ratio = np.array([frame[(s, n, i, NETWORK)] / frame[(s, n, i, best)] for i in ids])
        won = int((ratio <= 1).sum())
        lines.append(f"| {s} | {n} | {best} | {len(ids)} | {won} | {ratio.min():.3f} - "
                     f"{np.median(ratio):.3f} - {ratio.max():.3f} |")  # fmt: skip
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=Path, required=True, help="bench/real_set.py's --out")
    ap.add_argument("--checkpoints", nargs="+", required=True, metavar="NAME=CHECKPOINT")
    ap.add_argument("--out", type=Path, default=Path("docs/experiments/real_loso"))
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument(
        "--native-fill", nargs="?", const=True, default=False, metavar="FILLS",
        help="the networks' correction and choice resized back onto full-size fills (with "
        "FILLS, e.g. nearest: those fills at full size, the others from the network's scale)",
    )  # fmt: skip
    ap.add_argument(
        "--working-width", type=int, default=None, metavar="PX",
        help="the networks run at this width (0: each frame's own) instead of their pixel scale",
    )  # fmt: skip
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    by_frame: list[dict] = []
    ckpts = parse_checkpoints(args.checkpoints)
    rows = run(args.sets, ckpts, args.device, by_frame, args.native_fill, args.working_width)
    if not rows:
        print(f"{args.sets}: nothing scored (build it with bench/real_set.py)", file=sys.stderr)
        return 2
    meta = run_meta("bench/real_loso.py", argv)
    body = {"meta": meta, "rows": rows, "by_frame": by_frame}
    write_results(args.out, "real_loso", body, markdown(rows, meta, by_frame))
    return 0


if __name__ == "__main__":
    sys.exit(main())
