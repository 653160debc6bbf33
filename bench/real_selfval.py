"""Does a tuning's self-validation choose its checkpoint? Each step against the real rows.

    .venv/bin/python bench/real_selfval.py --sets DATA/real \
        --runs d435=runs/own_selfval_k_s0/d435 d435=runs/own_selfval_k_s1/d435 ... \
        [--out docs/experiments/real_own_pile/selfval]

Each ``NAME=RUN`` is a tuning on dataset NAME's own frames made with ``SELFVAL=1
docs/experiments/real_own.sh`` (``bench/real_selfsup_set.py --val-holes``: each own frame's
holes mirrored top to bottom over what is left of it, validated every 50 steps, those pixels
never trained on) and ``keep_every``: its ``eval.jsonl`` gives each evaluated step's
self-validation (holes MAE of the ``real`` domain, what a user has without truth) and the
pile's part holes; its ``checkpoints/step_N.pt`` are scored on NAME's rows of the scoring sets
(``bench/real_loso.py``'s rows, ``model predict``'s default path) beside the best classical
completer, made once per frame. The self-validation's choice is ``best.pt``'s step (the lowest
self-validation); the report sets it against the last step (what ``real_own.sh`` scores) and
against the step that would have been best on the rows (which no user can know).

Writes ``real_selfval.json`` (rows ``{"run", "sensor_set", "step", "selfval_mm",
"pile_parts_holes_mm", "set", "mae_mm", "pixels"}``, the classical rows ``{"set",
"sensor", "method", "mae_mm", "pixels"}`` and a summary per run and set, with every classical
completer's MAE on the run's own self-validation views beside its chosen step's) and
``real_selfval.md``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import run_meta  # noqa: E402
from bench.real import (  # noqa: E402
    CLASSICAL,
    held_out_sensors,
    scored,
    scored_frames,
    write_results,
)
from model.completers import get_completer  # noqa: E402
from model.inference import NetworkCompleter  # noqa: E402
from realdata.frames import iter_frames, report_broken_frame  # noqa: E402

STEP_FILE = re.compile(r"step_(\d+)\.pt$")


def parse_runs(items: list[str]) -> list[tuple[str, Path]]:
    """``["d435=runs/x/d435", ...]`` -> ``[("d435", Path(...)), ...]`` (a name may repeat: one
    run per seed); a malformed item, or a run folder without ``eval.jsonl`` or step
    checkpoints, raises naming it."""
    out = []
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--runs {item!r}: expected NAME=RUN_FOLDER")
        run = Path(path)
        if not (run / "eval.jsonl").is_file():
            raise FileNotFoundError(f"{run}: no eval.jsonl (a run of real_own.sh with SELFVAL=1)")
        if not step_checkpoints(run):
            raise FileNotFoundError(f"{run}/checkpoints: no step_N.pt (train with keep_every)")
        out.append((name, run))
    return out


def step_checkpoints(run: Path) -> dict[int, Path]:
    """Step -> ``run/checkpoints/step_N.pt``."""
    found = {}
    for p in sorted((run / "checkpoints").glob("step_*.pt")):
        m = STEP_FILE.search(p.name)
        if m:
            found[int(m.group(1))] = p
    return found


def evaluations(run: Path) -> dict[int, dict[str, float]]:
    """Step -> ``{"selfval_mm", "pile_parts_holes_mm"}`` from ``run/eval.jsonl``: the ``real``
    domain's holes MAE (its self-validation views) and the ``synthetic`` domain's part holes.
    A run without a ``real`` domain in its evaluations raises (not made with SELFVAL=1)."""
    out = {}
    for line in (run / "eval.jsonl").read_text().splitlines():
        r = json.loads(line)
        dom = r["domains"]
        if "real" not in dom:
            raise ValueError(f"{run}/eval.jsonl: step {r['step']} has no 'real' domain "
                             "(no self-validation views: SELFVAL=1 real_own.sh)")  # fmt: skip
        pile = dom.get("synthetic", {}).get("parts_holes_MAE")
        out[int(r["step"])] = {
            "selfval_mm": dom["real"]["holes_MAE"] * 1000,
            "pile_parts_holes_mm": None if pile is None else pile * 1000,
        }
    return out


def _add(total: list[float], completer, f, mask: np.ndarray) -> None:
    """Add ``completer``'s absolute error (m) on frame ``f``'s ``mask`` pixels to ``total``
    = [sum, pixel count], for a pooled MAE."""
    err = np.abs(completer.complete(f.rgb, f.depth_raw, f.camera)[mask] - f.depth_gt[mask])
    total[0] += float(err.sum())
    total[1] += int(err.size)


def selfval_classical(run: Path) -> dict[str, float]:
    """Method -> holes MAE (mm) of every classical completer on the self-validation views of
    ``run`` (the ``val`` frames of its ``real`` sources of val weight > 0, read from its
    ``config.yaml``), pooled: what a user compares the tuning's self-validation with."""
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    roots = [Path(s["path"]) for s in cfg["config"]["data"]["sources"]
             if s.get("domain") == "real" and s.get("val_weight", 1.0) > 0]  # fmt: skip
    acc: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])
    completers = {m: get_completer(m) for m in CLASSICAL}
    for root in roots:
        for f in iter_frames(root, on_error=report_broken_frame):
            mask = scored(f)
            if f.record.split != "val" or not mask.any():
                continue
            for method, c in completers.items():
                _add(acc[method], c, f, mask)
    if not acc:
        raise ValueError(f"{run}/config.yaml: no self-validation views in its real sources")
    return {m: t / k * 1000 for m, (t, k) in acc.items()}


def run(sets: Path, runs: list[tuple[str, Path]], device: str) -> tuple[list[dict], list[dict]]:
    """(network rows, classical rows): every step checkpoint of every run scored on its
    dataset's frames of the scoring sets, pooled per set; the classical completers once."""
    names = sorted({n for n, _ in runs})
    by_sensor = held_out_sensors(sets / "imported", names)
    frames = [(s, f, m, by_sensor[sensor]) for s, f, m, sensor in scored_frames(sets)
              if sensor in by_sensor]  # fmt: skip
    acc: dict[tuple[str, str, str], list[float]] = defaultdict(lambda: [0.0, 0])
    completers = {m: get_completer(m) for m in CLASSICAL}
    for set_name, f, mask, name in frames:
        for method, c in completers.items():
            _add(acc[(set_name, name, method)], c, f, mask)
    classical = [
        {"set": s, "sensor": n, "method": m, "mae_mm": t / k * 1000, "pixels": k}
        for (s, n, m), (t, k) in acc.items()
    ]
    rows = []
    for name, folder in runs:
        evals = evaluations(folder)
        for step, ckpt in step_checkpoints(folder).items():
            net = NetworkCompleter(ckpt, device, keep_valid=True)
            per: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])
            for set_name, f, mask, n in frames:
                if n != name:
                    continue
                _add(per[set_name], net, f, mask)
            for set_name, (t, k) in per.items():
                rows.append({"run": str(folder), "sensor_set": name, "step": step,
                             **evals.get(step, {"selfval_mm": None, "pile_parts_holes_mm": None}),
                             "set": set_name, "mae_mm": t / k * 1000, "pixels": k})  # fmt: skip
            print(f"{folder} step {step}: scored", file=sys.stderr, flush=True)
    return rows, classical


def spearman(a: list[float], b: list[float]) -> float:
    """Rank correlation of two equally long lists (ties by order; nan under 3 values)."""
    if len(a) < 3:
        return float("nan")
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def summary(
    rows: list[dict], classical: list[dict], own: dict[str, dict[str, float]] | None = None
) -> list[dict]:
    """Per (run, set): the best classical, and the row at the self-validation's step (its
    lowest), at the last step and at the row's own lowest step; their rank correlation; with
    ``own`` (run -> :func:`selfval_classical`) the chosen step's self-validation and the best
    classical completer on the same views."""
    own = own or {}
    best: dict[tuple[str, str], tuple[float, str]] = {}
    for c in classical:
        key = (c["set"], c["sensor"])
        if key not in best or c["mae_mm"] < best[key][0]:
            best[key] = (c["mae_mm"], c["method"])
    groups: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["run"], r["sensor_set"], r["set"])].append(r)
    out = []
    for (run_, name, set_name), rs in groups.items():
        rs = sorted(rs, key=lambda r: r["step"])
        valid = [r for r in rs if r["selfval_mm"] is not None]
        chosen = min(valid, key=lambda r: r["selfval_mm"]) if valid else None
        oracle = min(rs, key=lambda r: r["mae_mm"])
        b, method = best[(set_name, name)]
        out.append({
            "run": run_, "sensor_set": name, "set": set_name,
            "best_classical_mm": b, "best_classical": method,
            "chosen_step": chosen["step"] if chosen else None,
            "chosen_mm": chosen["mae_mm"] if chosen else None,
            "last_step": rs[-1]["step"], "last_mm": rs[-1]["mae_mm"],
            "oracle_step": oracle["step"], "oracle_mm": oracle["mae_mm"],
            "spearman": spearman([r["selfval_mm"] for r in valid], [r["mae_mm"] for r in valid]),
            "chosen_selfval_mm": chosen["selfval_mm"] if chosen else None,
            **_best_of(own.get(run_, {}), "selfval_best_classical"),
        })  # fmt: skip
    return out


def _best_of(scores: dict[str, float], key: str) -> dict:
    if not scores:
        return {f"{key}_mm": None, key: None}
    m = min(scores, key=scores.get)
    return {f"{key}_mm": scores[m], key: m}


def markdown(rows: list[dict], summ: list[dict], meta: dict) -> str:
    def mm(v: float | None) -> str:
        return "-" if v is None else f"{v:.2f}"

    def star(v: float | None, b: float) -> str:
        return "" if v is None or v > b else "*"

    lines = [
        "# Self-validation against the real rows, step by step",
        "",
        "Each run tuned on its camera's own frames with self-validation views "
        "(`SELFVAL=1 docs/experiments/real_own.sh`); every step checkpoint scored on that "
        "camera's rows as `model predict` runs it.",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores, torch {meta.get('torch', '?')}. Holes MAE in "
        "mm pooled per set; `*`: at or below the best classical. Chosen: the step of lowest "
        "self-validation (best.pt); last: what real_own.sh scores; oracle: the step lowest on "
        "the row (not knowable without truth); rho: Spearman's rank correlation of "
        "self-validation and row over the steps; self-val.: the chosen step's self-validation "
        "against the best classical completer on the same views (what a user sees).",
        "",
        "| run | set | best classical | chosen (step) | last (step) | oracle (step) | rho "
        "| self-val. chosen / best classical |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for s in summ:
        b = s["best_classical_mm"]
        lines.append(
            f"| {s['run']} | {s['set']} | {b:.2f} ({s['best_classical']}) | "
            f"{mm(s['chosen_mm'])}{star(s['chosen_mm'], b)} ({s['chosen_step']}) | "
            f"{mm(s['last_mm'])}{star(s['last_mm'], b)} ({s['last_step']}) | "
            f"{mm(s['oracle_mm'])}{star(s['oracle_mm'], b)} ({s['oracle_step']}) | "
            f"{s['spearman']:.2f} | {mm(s['chosen_selfval_mm'])} / "
            f"{mm(s['selfval_best_classical_mm'])} ({s['selfval_best_classical']}) |"
        )
    n = len(summ)
    lower = sum(s["chosen_mm"] is not None and s["chosen_mm"] < s["last_mm"] for s in summ)
    won_c = sum(s["chosen_mm"] is not None and s["chosen_mm"] <= s["best_classical_mm"]
                for s in summ)  # fmt: skip
    won_l = sum(s["last_mm"] <= s["best_classical_mm"] for s in summ)
    lines += [
        "",
        f"Chosen below last on {lower} of {n} rows; at or below the best classical: chosen "
        f"{won_c} of {n}, last {won_l} of {n}.",
        "",
        "## Every step",
        "",
        "| run | step | self-validation | pile part holes | set | row |",
        "|---|---:|---:|---:|---|---:|",
    ]
    for r in sorted(rows, key=lambda r: (r["run"], r["set"], r["step"])):
        pile = mm(r["pile_parts_holes_mm"])
        lines.append(f"| {r['run']} | {r['step']} | {mm(r['selfval_mm'])} | {pile} | "
                     f"{r['set']} | {r['mae_mm']:.2f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=Path, required=True, help="bench/real_set.py's --out")
    ap.add_argument("--runs", nargs="+", required=True, metavar="NAME=RUN_FOLDER")
    ap.add_argument("--out", type=Path, default=Path("docs/experiments/real_own_pile/selfval"))
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    runs = parse_runs(args.runs)
    rows, classical = run(args.sets, runs, args.device)
    if not rows:
        print(f"{args.sets}: nothing scored (build it with bench/real_set.py)", file=sys.stderr)
        return 2
    summ = summary(rows, classical, {str(f): selfval_classical(f) for _, f in runs})
    meta = run_meta("bench/real_selfval.py", argv)
    body = {"meta": meta, "summary": summ, "rows": rows, "classical": classical}
    write_results(args.out, "real_selfval", body, markdown(rows, summ, meta))
    return 0


if __name__ == "__main__":
    sys.exit(main())
