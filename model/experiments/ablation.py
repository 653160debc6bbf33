"""Ablation sets: every config of a set trained with one budget, tabulated against the
set's baseline (the paper's ablation figure and table)."""

from __future__ import annotations

import functools
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from model.checkpoint import resolve_device
from model.experiments.runs import run_finished, summarize_run, training_curve, write_json
from model.experiments.tables import delta, md_table, mm, plot_curves
from model.train import TrainConfig, train
from realdata import __version__
from realdata.config import load_config

BASELINES = {"incremental": "unet", "decremental": "full", "network": "full"}
"""The baseline experiment of each ablation set, by the set's folder name."""


def _config_files(config_dir_or_files) -> tuple[str, list[Path]]:
    """(set name, sorted YAML files) of a folder, a file, or a list of either."""
    items = (
        [config_dir_or_files]
        if isinstance(config_dir_or_files, str | Path)
        else list(config_dir_or_files)
    )
    if not items:
        raise ValueError("ablate: no config folder or files given")
    files: list[Path] = []
    for item in map(Path, items):
        if item.is_dir():
            found = sorted(item.glob("*.yaml"))
            if not found:
                raise FileNotFoundError(f"{item}: no *.yaml configs in this folder")
            files += found
        elif item.is_file():
            files.append(item)
        else:
            raise FileNotFoundError(f"{item}: no such config file or folder")
    names = [f.stem for f in files]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"ablate: experiment names repeat across the configs: {dup}")
    return files[0].parent.name, files


def describe(path: str | Path) -> str:
    """What an experiment changes: the first comment line of its YAML, without the common
    ``Ablation (<set>), after the paper's ablation table:`` prefix."""
    for line in Path(path).read_text().splitlines():
        s = line.strip()
        if s.startswith("#"):
            text = s.lstrip("#").strip()
            marker = "ablation table:"
            return text.split(marker, 1)[1].strip() if marker in text else text
        if s:
            break
    return ""


def ablate(
    config_dir_or_files: str | Path | Sequence[str | Path],
    data: str | Path | Sequence[str | Path] | None,
    out: str | Path,
    device: str = "auto",
    steps: int | None = None,
    overrides: Sequence[str] = (),
    ray: bool = False,
    baseline: str | None = None,
) -> dict:
    """Train every config of an ablation set with one budget and tabulate them.

    Args:
        config_dir_or_files: a folder of TrainConfig YAMLs (the set is its name, e.g.
            ``configs/ablation/incremental``), or YAML files (the set: the first's folder).
        data: dataset root(s) for every run, as :func:`~model.train.train` takes them; None
            when the configs set ``data.sources``.
        out: runs go to ``out/<set>/<name>/``; the table to ``out/<set>/ablation.{json,md}``
            and the training curves to ``out/<set>/curves.png``.
        steps: overrides ``optim.steps`` of every config (None: each config's own).
        overrides: dotted ``KEY=VALUE`` overrides applied to every config (after ``steps``).
        ray: run the experiments as Ray tasks on a local Ray instance (``ray.init()``), each
            with an equal share of the machine's CPUs (and GPUs); default: one after another.
        baseline: the experiment deltas refer to; default by set name (:data:`BASELINES`),
            none when the set has no known baseline.

    Rerunning skips finished runs and resumes unfinished ones; a run folder holding another
    config (e.g. another ``steps``) is an error naming it.

    Returns:
        ``{set, baseline, steps, overrides, data, rows: [{name, what, config, run, trained,
        step, train_mae, val_score, domains, ...}], table, curves}`` (errors in metres).
    """
    set_name, files = _config_files(config_dir_or_files)
    root = Path(out) / set_name
    extra = ([] if steps is None else [f"optim.steps={steps}"]) + list(overrides)
    cfgs = {f.stem: load_config(TrainConfig, f, extra) for f in files}
    base = baseline if baseline is not None else BASELINES.get(set_name)
    if base is not None and base not in cfgs:
        if baseline is not None:
            raise ValueError(f"ablate: baseline {baseline!r} is not among {sorted(cfgs)}")
        base = None
    pending = [n for n in cfgs if not run_finished(root / n, cfgs[n])]
    for n in cfgs:
        if n not in pending:
            print(f"{root / n}: finished, skipped", file=sys.stderr)
    if ray and pending:
        _run_ray({n: cfgs[n] for n in pending}, data, root, device)
    else:
        for n in pending:
            train(cfgs[n], data, root / n, device=device)
    rows = []
    for f in sorted(files, key=lambda f: f.stem != base):  # the baseline first
        n = f.stem
        rows.append(
            {
                "name": n,
                "what": describe(f),
                "config": str(f),
                "run": str(root / n),
                "trained": n in pending,
                "steps": cfgs[n].optim.steps,
                **summarize_run(root / n),
            }
        )
    result = {
        "set": set_name,
        "baseline": base,
        "steps": steps,
        "overrides": list(overrides),
        "data": None if data is None else [str(d) for d in _as_list(data)],
        "package_version": __version__,
        "rows": rows,
        "table": str(root / "ablation.md"),
        "curves": str(root / "curves.png"),
    }
    write_json(root / "ablation.json", result)
    (root / "ablation.md").write_text(_ablation_md(result))
    plot_curves(
        {r["name"]: training_curve(r["run"]) for r in rows},
        root / "curves.png",
        title=f"{set_name} ablation",
    )
    return result


def _as_list(data) -> list:
    return [data] if isinstance(data, str | Path) else list(data)


def _domains_mm(domains: dict) -> str:
    return ", ".join(f"{d} {mm(m['MAE'])}" for d, m in sorted(domains.items())) or "—"


def _ablation_md(result: dict) -> str:
    rows = result["rows"]
    base = next((r for r in rows if r["name"] == result["baseline"]), None)
    crits = {r["train_criterion"] for r in rows} - {"l1", ""}
    header = [
        "experiment",
        "what changes",
        "train MAE mm",
        "val score mm",
        "per-domain val MAE mm",
        f"Δ train mm vs {result['baseline'] or '—'}",
        f"Δ val mm vs {result['baseline'] or '—'}",
    ]
    regions = [g for g in ("holes", "parts_holes") if any(g in r.get("regions", {}) for r in rows)]
    header[4:4] = [f"val {g} mm (its fill)" for g in regions]
    body = []
    for r in rows:
        star = "*" if r["train_criterion"] not in ("l1", "") else ""
        net, fill = r.get("regions", {}), r.get("fill", {})
        body.append(
            [
                f"**{r['name']}**" if base is r else r["name"],
                r["what"],
                mm(r["train_mae"]) + star,
                mm(r["val_score"]),
                *(f"{mm(net.get(g))} ({mm(fill.get(g))})" for g in regions),
                _domains_mm(r["domains"]),
                delta(r["train_mae"], base["train_mae"]) if base else "—",
                delta(r["val_score"], base["val_score"]) if base else "—",
            ]
        )
    steps = sorted({r["steps"] for r in rows})
    text = (
        f"# Ablation: {result['set']}\n\n"
        f"Every run trained {'/'.join(map(str, steps))} steps from scratch"
        + (f" with overrides `{' '.join(result['overrides'])}`" if result["overrides"] else "")
        + ". Train MAE: mean prediction loss over the last 10 % of steps; val score: the best "
        "evaluation's weighted MAE on the val split (per-domain MAE at that evaluation). "
        + (
            "Regions: pooled MAE at that evaluation, and in brackets that of the fill the run "
            "starts from (a run that never left its fill scores its fill's). "
            if regions
            else ""
        )
        + (f"Baseline: **{result['baseline']}**." if result["baseline"] else "No baseline.")
        + "\n\n"
        + md_table(header, body)
    )
    if crits:
        text += "\n\\* the prediction term under that run's criterion, not the MAE.\n"
    return text + "\n![training curves](curves.png)\n"


def _train_job(
    cfgs: list[TrainConfig], data, run_dirs: list[str], device: str, threads: int, index: int
) -> str:
    """Job ``index`` of :func:`_run_ray`: run ``index`` with ``threads`` torch CPU threads (the
    task's share)."""
    import torch

    torch.set_num_threads(max(1, threads))
    train(cfgs[index], data, run_dirs[index], device=device)
    return run_dirs[index]


def _run_ray(cfgs: dict[str, TrainConfig], data, root: Path, device: str) -> None:
    """Each config as one Ray task on a local Ray instance (:class:`synth.scheduler.RayBackend`,
    the renderer's), sharing CPUs (and GPUs) evenly; raises if a run failed."""
    import torch

    from synth.scheduler import RayBackend, run_jobs

    n = len(cfgs)
    ncpu = os.cpu_count() or 1
    cpus = max(1, ncpu // min(n, ncpu))
    gpus = 0.0
    task_device = device
    if resolve_device(device).type == "cuda":
        gpus = min(1.0, torch.cuda.device_count() / n)
        task_device = "cuda"  # Ray sets CUDA_VISIBLE_DEVICES per task
    names = list(cfgs)
    job = functools.partial(
        _train_job, [cfgs[k] for k in names], data, [str(root / k) for k in names], task_device,
        cpus,
    )  # fmt: skip
    backend = RayBackend(job, "auto", slots=n, cpus_per_task=cpus, timeout_s=math.inf,
                         gpus_per_task=gpus)  # fmt: skip
    failed = [r for r in run_jobs(backend, list(range(n)), retries=0) if not r.ok]
    if failed:
        raise RuntimeError(
            "; ".join(
                f"{root / names[r.index]}: {(r.error or '').splitlines()[-1]}" for r in failed
            )
        )
