"""The report of the learning bench (``bench/learning.py``): the mean and spread over seeds,
the goals of issue 1/5, the markdown table and the figure, from the rows of
``learning.json`` (``bench/learning.py --report`` rebuilds them without training)."""

from __future__ import annotations

import math
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model.plots import line_plot, save_rgb  # noqa: E402

REGIONS = ("parts_holes", "parts", "holes", "valid_input")
NETWORK, MK = "network", "ma_karaman"


def summarise(rows: list[dict]) -> dict:
    """Mean (and spread) of the seeds per (split, region, method, minutes)."""
    groups: dict[tuple, list[float]] = {}
    for r in rows:
        groups.setdefault((r["split"], r["region"], r["method"], r["minutes"]), []).append(
            r["mae_mm"]
        )
    return {
        k: (statistics.mean(v), (max(v) - min(v)) / 2 if len(v) > 1 else 0.0, len(v))
        for k, v in groups.items()
    }


def goals(summary: dict, at: float) -> list[dict]:
    """Issue 1/5's goals at ``at`` minutes, per split, on the means over seeds."""
    out = []
    for split in sorted({k[0] for k in summary}):

        def mean(region, method, minutes, split=split):
            return summary.get((split, region, method, minutes), (math.nan,))[0]

        def check(goal, net, ref, met, split=split):
            out.append(
                {
                    "split": split,
                    "goal": goal,
                    "network_mm": net,
                    "reference_mm": ref,
                    "ratio": net / ref if ref else math.nan,
                    "met": bool(met),
                }
            )

        for region, factor in (("parts_holes", 0.7), ("holes", 0.8)):
            classical = {
                m: v[0]
                for (s, r, m, t), v in summary.items()
                if s == split and r == region and t == 0 and m != "input"
            }
            best = min(classical, key=classical.get)
            net = mean(region, NETWORK, at)
            check(f"{region} <= {factor} x best classical (`{best}`)", net, classical[best],
                  net <= factor * classical[best])  # fmt: skip
        mk, net = mean("parts_holes", MK, at), mean("parts_holes", NETWORK, at)
        if math.isfinite(mk):
            check("parts_holes <= 0.5 x Ma & Karaman", net, mk, net <= 0.5 * mk)
        vin, inp = mean("valid_input", NETWORK, at), mean("valid_input", "input", 0)
        check("valid_input <= input + 0.05 mm", vin, inp, vin <= inp + 0.05)
    return out


def markdown(rows: list[dict], meta: dict) -> str:
    summary = summarise(rows)
    minutes = sorted({r["minutes"] for r in rows if r["minutes"] > 0})
    lines = [
        "# Learning curves on the parts",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores, torch {meta['torch']}, threads "
        f"{meta['threads']}; load average before {meta['loadavg_before']}, after "
        f"{meta['loadavg_after']} (run alone). Network: `{meta['config']}`; "
        + (
            f"seconds per step from the probe: {meta['sec_per_step']}. "
            if "sec_per_step" in meta
            else "each budget is training time (the trainer's `optim.time_budget_s`). "
        )
        + (
            "`network`: its prediction averaged with the mirrored frame's, as `model "
            "predict` runs it; `network_1pass`: one pass of the same network. "
            if meta.get("flip")
            else ""
        )
        + f"Pooled MAE in mm, mean over seeds {meta['seeds']} (+- half the range); "
        "classical completers are deterministic.",
        "",
    ]
    spent: dict[tuple[str, float], list[float]] = {}
    for r in rows:
        if r["minutes"] > 0 and "train_minutes" in r and r["region"] == REGIONS[0]:
            spent.setdefault((r["method"], r["minutes"]), []).append(r["train_minutes"])
    if spent:
        lines += [
            "Training minutes actually spent per budget (evaluations excluded; min-max over "
            "runs and splits): "
            + "; ".join(
                f"{m} {t:g}: {min(v):.2f}-{max(v):.2f}" for (m, t), v in sorted(spent.items())
            )
            + ".",
            "",
        ]
    for split in sorted({r["split"] for r in rows}):
        lines += [
            f"## Split `{split}` ({meta['frames'][split]} frames)",
            "",
            "| method | minutes | " + " | ".join(REGIONS) + " |",
            "|---|---:|" + "---:|" * len(REGIONS),
        ]
        methods = sorted(
            {(r["method"], r["minutes"]) for r in rows if r["split"] == split},
            key=lambda m: (m[1] > 0, m[0] != "input", m[0], m[1]),
        )
        for method, t in methods:
            cells = []
            for region in REGIONS:
                m, spread, n = summary.get((split, region, method, t), (math.nan, 0, 0))
                cells.append(f"{m:.2f}" + (f" +- {spread:.2f}" if n > 1 else ""))
            lines.append(f"| {method} | {t:g} | " + " | ".join(cells) + " |")
        lines.append("")
    at = 10.0 if 10.0 in minutes else (minutes[-1] if minutes else 0)
    lines += [
        f"## Goals at {at:g} minutes",
        "",
        "| split | goal | network | reference | ratio | met |",
    ]
    lines.append("|---|---|---:|---:|---:|---|")
    for g in goals(summary, at):
        lines.append(
            f"| {g['split']} | {g['goal']} | {g['network_mm']:.2f} | {g['reference_mm']:.2f} | "
            f"{g['ratio']:.2f} | {'yes' if g['met'] else 'no'} |"
        )
    lines += ["", "![learning curves](learning.png)", ""]
    return "\n".join(lines)


def figure(rows: list[dict], out: Path) -> None:
    series = {}
    for split in sorted({r["split"] for r in rows}):
        summary = summarise([r for r in rows if r["split"] == split])
        for method in (NETWORK, MK):
            pts = sorted(
                (t, m[0])
                for (s, reg, meth, t), m in summary.items()
                if reg == "parts_holes" and meth == method and t > 0
            )
            if pts:
                series[f"{split} {method}"] = ([p[0] for p in pts], [p[1] for p in pts])
        classical = {
            meth: m[0]
            for (s, reg, meth, t), m in summary.items()
            if reg == "parts_holes" and t == 0 and meth != "input"
        }
        if classical:
            best = min(classical, key=classical.get)
            xs = sorted({r["minutes"] for r in rows if r["minutes"] > 0}) or [0]
            series[f"{split} {best}"] = ([0, max(xs)], [classical[best]] * 2)
    img = line_plot(
        series, "MAE on part holes against training minutes", "minutes", "MAE (mm, log)", log_y=True
    )
    save_rgb(out / "learning.png", img)


def write_report(rows: list[dict], meta: dict, out: Path) -> int:
    """``learning.md`` and ``learning.png`` in ``out`` from the rows and the run's meta."""
    (out / "learning.md").write_text(markdown(rows, meta))
    figure(rows, out)
    print((out / "learning.md").read_text())
    return 0
