"""The colorization fill's time in its two factorization orders, on every real frame.

    .venv/bin/python bench/colorization_order.py --sets DATA/real \
        [--checkpoint CKPT] [--rounds 3] [--network-rounds 7] [--out bench/results]

:func:`model.completers.colorization_fill` solves a sparse system over the holes and a band
of measured pixels round them; SuperLU factors it. ``ordering`` names the order it eliminates
the unknowns in: ``minimum_degree`` (SuperLU's on A^T + A, the default until 2026-12-25) or
``dissection`` (:func:`model.completers.colorization.dissection_order`, the default now).
Both solve the same system; this measures their time on each scored frame of
``bench/real.py``'s sets at the scale a three-fill network makes it (``--checkpoint``: that
network's training pixel scale, as ``model predict`` resizes the frame; without one, the
frame's own size), and at full size on the 1280x720 D435 frame (the classical
colorization of ``bench/real.py``). Per frame the two orders take turns for ``--rounds``
rounds, each order's time the median of its rounds; the ratio is the baseline's (minimum
degree) in the same process. The largest difference between their fills is reported too.
With ``--checkpoint``, ``model predict``'s whole path on the 1280x720 frame is timed too,
with every colorization made in each order, in rounds with the joint bilateral fill
(``--network-rounds``, torch at ``--threads``): the issue's goal (0.5x joint bilateral) for
the code before and after, in one process.

Run it alone. Writes ``colorization_order.json`` (rows ``{"sensor", "frame", "size", "holes",
"ordering", "seconds"}``, ``holes`` the share of hole pixels; the run's meta; the largest
difference in metres; ``predict_seconds``) and ``colorization_order.md``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import run_meta  # noqa: E402
from bench.real import TIMED_SIZE, scored_frames, seconds, write_results  # noqa: E402
from model.completers import colorization, get_completer  # noqa: E402
from model.completers.base import resize_frame  # noqa: E402
from model.completers.colorization import ORDERINGS, colorization_fill  # noqa: E402

BASELINE = "minimum_degree"


def timed(rgb: np.ndarray, depth: np.ndarray, rounds: int) -> tuple[dict[str, float], float]:
    """Each order's median seconds over ``rounds`` turns, and the largest difference (m)."""
    times: dict[str, list[float]] = defaultdict(list)
    fills = {}
    for _ in range(rounds):
        for ordering in ORDERINGS:
            t0 = time.perf_counter()
            fills[ordering] = colorization_fill(rgb, depth, ordering=ordering)
            times[ordering].append(time.perf_counter() - t0)
    diff = float(np.abs(fills["dissection"] - fills[BASELINE]).max())
    return {k: float(np.median(v)) for k, v in times.items()}, diff


class _InOrder:
    """``net`` with every colorization fill it makes in ``ordering`` (whatever it asks)."""

    def __init__(self, net, ordering: str):
        self.net, self.ordering = net, ordering

    def complete(self, rgb, depth_raw, camera):
        orig = colorization.colorization_fill

        def fill(rgb, depth, *args, **kw):
            return orig(rgb, depth, *args, **{**kw, "ordering": self.ordering})

        colorization.colorization_fill = fill
        try:
            return self.net.complete(rgb, depth_raw, camera)
        finally:
            colorization.colorization_fill = orig


def network_times(net, f, rounds: int) -> dict[str, float]:
    """Median seconds of ``net.complete`` on frame ``f`` with the colorization in each order,
    and of the joint bilateral fill, over ``rounds`` rounds of one call each (after one
    warm-up call of each)."""
    methods = {"joint_bilateral": get_completer("joint_bilateral")}
    methods |= {f"network, {o}": _InOrder(net, o) for o in ORDERINGS}
    times: dict[str, list[float]] = defaultdict(list)
    for k in range(rounds + 1):
        for name, c in methods.items():
            dt = seconds(c, f)
            if k:
                times[name].append(dt)
    return {k: float(np.median(v)) for k, v in times.items()}


def run(
    sets: Path, checkpoint: Path | None, rounds: int, net_rounds: int
) -> tuple[list[dict], float, dict[str, float]]:
    net = scale_of = None
    if checkpoint is not None:
        from model.inference import NetworkCompleter

        net = NetworkCompleter(checkpoint, "cpu", keep_valid=True)
        scale_of = net.scale
    rows: list[dict] = []
    worst = 0.0
    predict: dict[str, float] = {}
    for _set_name, f, _mask, sensor in scored_frames(sets):
        h, w = f.depth_raw.shape
        if net is not None and (w, h) == TIMED_SIZE:
            predict = network_times(net, f, net_rounds)
        cases = []
        s = scale_of(w, f.camera) if scale_of else 1.0
        cases.append(resize_frame(f.rgb, f.depth_raw, s) if s != 1.0 else (f.rgb, f.depth_raw))
        if (w, h) == TIMED_SIZE and s != 1.0:
            cases.append((f.rgb, f.depth_raw))
        for rgb, depth in cases:
            seconds, diff = timed(rgb, depth, rounds)
            worst = max(worst, diff)
            for ordering, sec in seconds.items():
                rows.append(
                    {
                        "sensor": sensor,
                        "frame": f.record.id,
                        "size": f"{depth.shape[1]}x{depth.shape[0]}",
                        "holes": round(float((depth <= 0).mean()), 4),
                        "ordering": ordering,
                        "seconds": round(sec, 5),
                    }
                )
    return rows, worst, predict


def markdown(rows: list[dict], meta: dict, worst: float, predict: dict[str, float]) -> str:
    by: dict[tuple, dict[str, float]] = defaultdict(dict)
    for r in rows:
        by[(r["sensor"], r["size"], r["frame"])][r["ordering"]] = r["seconds"]
    groups: dict[tuple[str, str], list[dict[str, float]]] = defaultdict(list)
    for (sensor, size, _), t in by.items():
        groups[(sensor, size)].append(t)
    lines = [
        "# The colorization fill: nested dissection against minimum degree",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores; load average before {meta['load_before']}, "
        f"after {meta['load_after']}. Per frame each order's median of {meta['rounds']} turns; "
        f"the same solution (largest difference between the two fills {worst:.1e} m).",
        "",
        "| sensor | size | frames | minimum degree, s (median) | dissection, s (median) "
        "| dissection / minimum degree (median, range) |",
        "|---|---|---:|---:|---:|---|",
    ]
    all_ratios = []
    for (sensor, size), ts in groups.items():
        ratios = [t["dissection"] / t[BASELINE] for t in ts]
        all_ratios += ratios
        lines.append(
            f"| {sensor} | {size} | {len(ts)} | {np.median([t[BASELINE] for t in ts]):.3f} "
            f"| {np.median([t['dissection'] for t in ts]):.3f} | {np.median(ratios):.2f} "
            f"({min(ratios):.2f}-{max(ratios):.2f}) |"
        )
    lines += [
        "",
        f"All {len(all_ratios)} cases: dissection / minimum degree median "
        f"{np.median(all_ratios):.2f} (range {min(all_ratios):.2f}-{max(all_ratios):.2f}).",
        "",
    ]
    if predict:
        jb = predict["joint_bilateral"]
        lines += [
            f"## `model predict`'s path on the {TIMED_SIZE[0]}x{TIMED_SIZE[1]} frame, "
            "the colorization in each order",
            "",
            f"`--checkpoint` through `NetworkCompleter` (measured pixels kept), the median of "
            f"{meta['network_rounds']} rounds of one call each, in turns with the joint "
            "bilateral fill.",
            "",
            "| method | seconds (median) | / joint bilateral |",
            "|---|---:|---:|",
            *(f"| {k} | {v:.3f} | {v / jb:.2f} |" for k, v in predict.items()),
            "",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sets", type=Path, required=True, help="bench/real_set.py's output")
    p.add_argument("--checkpoint", type=Path, help="a network whose pixel scale to solve at")
    p.add_argument("--rounds", type=int, default=3, help="turns of each order per frame")
    p.add_argument(
        "--network-rounds", type=int, default=7, help="rounds of the timed network calls"
    )
    p.add_argument("--threads", type=int, default=2, help="torch threads for the network")
    p.add_argument("--out", type=Path, default=Path("bench/results"))
    args = p.parse_args(argv)
    if args.rounds < 1 or args.network_rounds < 1:
        p.error("--rounds and --network-rounds must be >= 1")
    import torch

    torch.set_num_threads(args.threads)
    load_before = [round(x, 2) for x in os.getloadavg()]
    rows, worst, predict = run(args.sets, args.checkpoint, args.rounds, args.network_rounds)
    if not rows:
        p.error(f"{args.sets}: no scored frames (bench/real_set.py builds them)")
    meta = run_meta(
        "bench/colorization_order.py",
        argv,
        rounds=args.rounds,
        network_rounds=args.network_rounds,
        threads=args.threads,
        load_before=load_before,
        load_after=[round(x, 2) for x in os.getloadavg()],
    )
    body = {"meta": meta, "max_difference_m": worst, "rows": rows, "predict_seconds": predict}
    write_results(args.out, "colorization_order", body, markdown(rows, meta, worst, predict))


if __name__ == "__main__":
    main()
