"""Classical fills and their pixelwise means on the real sets, no network.

    .venv/bin/python bench/real_fill_means.py --sets DATA/real [--out docs/experiments/X]

Each filling completer of ``bench/real.py`` except IP-Basic (it leaves wide holes at 0, 150 to
1500 mm on these rows) and the means the network's fill may be (``model.completers.fill_depth``
with ``a+b``: ``nearest+joint_bilateral``, and with colorization as a third), plus the
pixelwise median of nearest, joint bilateral and colorization, each at the frame's own
resolution on the sets of ``bench/real_set.py``; holes MAE in mm pooled per sensor as in
``bench/real.py``. Tells whether a mean of two fills is a better prior for the network than
either, and raises the bar a network must pass: a mean of classical fills is a classical
fill. Writes ``real_fill_means.json`` (rows ``{"set", "sensor", "method", "mae_mm",
"pixels"}``) and ``real_fill_means.md``.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import run_meta  # noqa: E402
from bench.real import scored_frames, write_results  # noqa: E402
from model.completers import fill_depth  # noqa: E402

SINGLE = ("nearest", "joint_bilateral", "colorization", "telea")
MEANS = ("nearest+joint_bilateral", "nearest+joint_bilateral+colorization")
MEDIAN = "median(nearest, joint_bilateral, colorization)"
METHODS = (*SINGLE, *MEANS, MEDIAN)


def run(sets: Path) -> list[dict]:
    """One row per (set, sensor, method): MAE pooled over the scored holes."""
    acc: dict[tuple, list[float]] = defaultdict(lambda: [0.0, 0])
    for set_name, f, mask, sensor in scored_frames(sets):
        pred = {m: fill_depth(m, f.rgb, f.depth_raw) for m in SINGLE}
        for m in MEANS:  # the same arithmetic as fill_depth(m), from the fills made above
            parts = m.split("+")
            pred[m] = (sum(pred[p] for p in parts) / len(parts)).astype(np.float32)
        pred[MEDIAN] = np.median([pred[p] for p in SINGLE[:3]], axis=0)
        for m in METHODS:
            a = acc[(set_name, sensor, m)]
            a[0] += float(np.abs(pred[m][mask] - f.depth_gt[mask]).sum()) * 1000
            a[1] += int(mask.sum())
        print(f"{set_name}/{f.record.id} ({sensor}): done", file=sys.stderr, flush=True)
    return [
        {"set": s, "sensor": n, "method": m, "mae_mm": t / k, "pixels": k}
        for (s, n, m), (t, k) in acc.items()
    ]


def markdown(rows: list[dict], meta: dict) -> str:
    mae = {(r["set"], r["sensor"], r["method"]): r["mae_mm"] for r in rows}
    lines = [
        "# Classical fills and their means on real sensors",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores. Holes MAE in mm, pooled per sensor (as "
        "`bench/real.py`); `*`: at or below the best single fill of the row.",
        "",
        "| set | sensor | " + " | ".join(METHODS) + " |",
        "|---|---|" + "---:|" * len(METHODS),
    ]
    below: dict[str, int] = defaultdict(int)
    for s, n in sorted({(r["set"], r["sensor"]) for r in rows}):
        best = min(mae[(s, n, m)] for m in SINGLE)
        cells = []
        for m in METHODS:
            v = mae[(s, n, m)]
            star = "*" if v <= best else ""
            below[m] += bool(star)
            cells.append(f"{v:.2f}{star}")
        lines.append(f"| {s} | {n} | " + " | ".join(cells) + " |")
    lines += ["", "Rows at or below the best single fill: "]
    lines[-1] += ", ".join(f"`{m}` {below[m]}" for m in METHODS) + "."
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=Path, required=True, help="bench/real_set.py's --out")
    ap.add_argument("--out", type=Path, default=Path("docs/experiments/real_fill_means"))
    args = ap.parse_args(argv)
    rows = run(args.sets)
    if not rows:
        print(f"{args.sets}: nothing scored (build it with bench/real_set.py)", file=sys.stderr)
        return 2
    meta = run_meta("bench/real_fill_means.py", argv)
    body = {"meta": meta, "rows": rows}
    write_results(args.out, "real_fill_means", body, markdown(rows, meta))
    return 0


if __name__ == "__main__":
    sys.exit(main())
