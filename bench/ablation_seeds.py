"""The network ablation over several seeds: mean and spread of each run's best evaluation.

    .venv/bin/python bench/ablation_seeds.py RUNS [--out docs/experiments/ablation_seeds.md]

``RUNS/seed<S>/<set>/<name>`` (what ``model ablate --out RUNS/seed<S>`` writes) and
``RUNS/seed<S>/<name>`` (extra ``model train`` runs, e.g. ``paper_loss``) are read with
:func:`model.experiments.runs.summarize_run`: part holes and holes MAE (mm) of the evaluation
with the best score, and the fill the run starts from. Writes a markdown table: per run the
mean over seeds +- half the range, the difference to ``full`` per seed (mean, and how many
seeds agree in sign), and each seed's figure.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model.experiments.runs import summarize_run  # noqa: E402


def collect(root: Path) -> dict[str, dict[int, dict]]:
    """name -> seed -> summary of every finished run under ``root/seed<S>``."""
    out: dict[str, dict[int, dict]] = {}
    for seed_dir in sorted(root.glob("seed*")):
        seed = int(seed_dir.name[4:])
        for log in seed_dir.rglob("eval.jsonl"):
            run = log.parent
            out.setdefault(run.name, {})[seed] = summarize_run(run)
    return out


def spread(xs: list[float]) -> str:
    m = statistics.mean(xs)
    return f"{m:.2f} +- {(max(xs) - min(xs)) / 2:.2f}" if len(xs) > 1 else f"{m:.2f}"


def table(runs: dict[str, dict[int, dict]]) -> str:
    if "full" not in runs:
        raise SystemExit(f"no run named 'full' among {sorted(runs)}")
    full = runs["full"]
    seeds = sorted(full)
    lines = [
        f"Seeds {seeds}; pooled MAE in mm of each run's best evaluation (mean +- half the "
        "range over seeds); 'vs full': the per-seed difference to `full` on part holes, its "
        "mean, and the seeds where the run is worse / better.",
        "",
        "| run | part holes | holes | fill (part holes / holes) | vs full, part holes | "
        "per seed (part holes) |",
        "|---|---:|---:|---:|---:|---|",
    ]
    order = ["full"] + sorted(k for k in runs if k != "full")
    for name in order:
        per = runs[name]
        common = [s for s in seeds if s in per]
        ph = [per[s]["regions"]["parts_holes"] * 1000 for s in common]
        ho = [per[s]["regions"]["holes"] * 1000 for s in common]
        fill = per[common[0]]["fill"] if common else {}
        diff = [ph[i] - full[s]["regions"]["parts_holes"] * 1000 for i, s in enumerate(common)]
        worse = sum(d > 0 for d in diff)
        vs = (
            ""
            if name == "full"
            else f"{statistics.mean(diff):+.2f} ({worse} worse / {len(diff) - worse} better)"
        )
        fill_txt = f"{fill['parts_holes'] * 1000:.2f} / {fill['holes'] * 1000:.2f}" if fill else ""
        each = ", ".join(f"{v:.2f}" for v in ph)
        lines.append(f"| {name} | {spread(ph)} | {spread(ho)} | {fill_txt} | {vs} | {each} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    text = table(collect(args.runs))
    if args.out:
        args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
