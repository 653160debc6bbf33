"""The paper's experiments on top of :func:`model.train.train`: ablations, sim-to-real, tuning.

- :func:`ablate`: every config of a set (``configs/ablation/incremental``, ``.../decremental``)
  trained with the same budget, then tabulated against the set's baseline (the paper's
  ablation figure and table; ``unet`` is the incremental baseline, ``full`` the decremental).
- :func:`sim2real`: the same budget trained on real data alone, real + NYUv2 (1:1, as the
  paper) and real + NYUv2 + synthetic, each validated on the real val split only.
- :func:`tune_hparams`: an Optuna (TPE) search over learning rate, its decay, weight decay,
  loss criterion and loss weights for any preset (the paper's Table 2 tunes Ma & Karaman's
  model this way before comparing it with ours).

Every run is a :func:`~model.train.train` run folder, so a killed experiment resumes: a
finished run (its ``last.pt`` at its configured steps) is skipped, an unfinished one resumes
from its checkpoint, and a search resumes from its ``study.db``. Scores come from the runs'
``eval.jsonl`` (validation MAE in metres; the tables show millimetres) and training MAE from
``log.jsonl`` (the prediction term, mean over the last 10 % of steps, as the paper's
ablation figure reports training MAE). Curves are drawn by :mod:`model.plots`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from model.checkpoint import load_checkpoint, resolve_device
from model.data import SourceConfig
from model.train import TrainConfig, read_log, train
from realdata import __version__
from realdata.config import load_config, to_dict
from realdata.frames import json_safe

BASELINES = {"incremental": "unet", "decremental": "full", "network": "full"}
"""The baseline experiment of each ablation set, by the set's folder name."""

_TAIL = 0.1
"""Share of the last training steps whose mean is a run's training MAE."""


# ----------------------------------------------------------------------------- run folders


def run_finished(run_dir: str | Path, cfg: TrainConfig) -> bool:
    """Whether ``run_dir`` holds a finished run of ``cfg``: ``last.pt`` at ``cfg.optim.steps``
    (or stopped early by patience) and written with this very config.

    A folder with another config is not finished; :func:`~model.train.train` then refuses it
    with a message naming the folder.
    """
    path = Path(run_dir) / "checkpoints" / "last.pt"
    if not path.is_file():
        return False
    ckpt = load_checkpoint(path)
    if ckpt.get("train_config") != to_dict(cfg):
        return False
    patience = cfg.eval.patience
    stopped = patience > 0 and int(ckpt.get("bad_evals", 0)) >= patience
    return int(ckpt["step"]) >= cfg.optim.steps or stopped


def _train_or_skip(cfg: TrainConfig, data, run_dir: Path, device: str) -> bool:
    """Train (or resume) ``cfg`` into ``run_dir`` unless finished; True when it trained."""
    if run_finished(run_dir, cfg):
        print(f"{run_dir}: finished, skipped", file=sys.stderr)
        return False
    train(cfg, data, run_dir, device=device)
    return True


def _train_task(cfg: TrainConfig, data, run_dir: str, device: str, threads: int) -> str:
    """One Ray task: a run with ``threads`` torch CPU threads (the task's share)."""
    import torch

    torch.set_num_threads(max(1, threads))
    train(cfg, data, run_dir, device=device)
    return run_dir


def summarize_run(run_dir: str | Path) -> dict:
    """A run folder's numbers, in metres: training MAE and the best and last validation.

    Returns ``{step, train_mae, train_criterion, val_score, best_step, last_score, domains,
    regions, fill, checkpoint}``: ``train_mae`` is the mean ``loss_pred`` (the criterion of
    prediction minus ground truth: the MAE when the criterion is ``l1``) over the last 10 % of
    logged steps; ``val_score``, ``domains`` (``{domain: {MAE, RMSE, holes_MAE}}``), ``regions``
    (``{holes, parts_holes}``: pooled MAE of the network over the eval frames) and ``fill``
    (the same for the fill the network starts from, so a run that never left it shows) are
    those of the evaluation with the best score (NaN and ``{}`` without a val split);
    ``checkpoint`` is ``best.pt`` when written, else ``last.pt``.
    """
    run_dir = Path(run_dir)
    log = read_log(run_dir) if (run_dir / "log.jsonl").is_file() else []
    evals = read_log(run_dir, "eval.jsonl") if (run_dir / "eval.jsonl").is_file() else []
    key = "loss_pred" if log and "loss_pred" in log[-1] else "loss"
    tail = log[-max(1, math.ceil(_TAIL * len(log))) :] if log else []
    scored = [e for e in evals if np.isfinite(e["score"])]
    best = min(scored, key=lambda e: (e["score"], e["step"])) if scored else None
    cfg_path = run_dir / "config.yaml"
    criterion = ""
    if cfg_path.is_file():
        criterion = yaml.safe_load(cfg_path.read_text())["config"]["loss"]["criterion"]
    ckpt = run_dir / "checkpoints" / ("best.pt" if best is not None else "last.pt")
    return {
        "step": log[-1]["step"] if log else 0,
        "train_mae": float(np.mean([r[key] for r in tail])) if tail else float("nan"),
        "train_criterion": criterion,
        "val_score": best["score"] if best else float("nan"),
        "best_step": best["step"] if best else None,
        "last_score": evals[-1]["score"] if evals else float("nan"),
        "domains": best["domains"] if best else {},
        "regions": _regions(best),
        "fill": _regions((best or {}).get("fill")),
        "checkpoint": str(ckpt),
    }


def _regions(evaluation: dict | None) -> dict:
    """``{holes, parts_holes}`` MAE in metres of an eval.jsonl entry (or its ``fill``)."""
    if not evaluation:
        return {}
    names = {"holes_MAE": "holes", "parts_holes_MAE": "parts_holes"}
    return {v: evaluation[k] for k, v in names.items() if evaluation.get(k) is not None}


def training_curve(run_dir: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(steps, training MAE in metres) of a run: ``loss_pred`` per step (``loss`` without it)."""
    log = read_log(run_dir)
    key = "loss_pred" if log and "loss_pred" in log[-1] else "loss"
    return np.array([r["step"] for r in log]), np.array([r[key] for r in log], np.float64)


# ----------------------------------------------------------------------------- tables, plots


def _mm(x: float | None, digits: int = 2) -> str:
    if x is None or not np.isfinite(x):
        return "—"
    return f"{x * 1000:.{digits}f}"


def _delta(x: float, base: float) -> str:
    if not (np.isfinite(x) and np.isfinite(base)):
        return "—"
    pct = f" ({100 * (x - base) / base:+.0f} %)" if base else ""
    return f"{(x - base) * 1000:+.2f}{pct}"


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "/") for c in cells) + " |"

    return "\n".join([line(header), line(["---"] * len(header)), *map(line, rows)]) + "\n"


def _smooth(y: np.ndarray) -> np.ndarray:
    """Running mean over ~2 % of the points (at least 1), so noisy curves stay readable."""
    k = max(1, len(y) // 50)
    if k == 1:
        return y
    c = np.cumsum(np.insert(y, 0, 0.0))
    head = c[1:k] / np.arange(1, k)
    return np.concatenate([head, (c[k:] - c[:-k]) / k])


def plot_curves(
    curves: dict[str, tuple[np.ndarray, np.ndarray]],
    path: str | Path,
    title: str = "",
    ylabel: str = "train MAE (mm, log)",
    scale: float = 1000.0,
) -> Path:
    """Write a PNG of ``{name: (steps, values)}``, values times ``scale``, one line each, on a
    log y axis (:func:`model.plots.line_plot`); curves are smoothed by a running mean over
    ~2 % of their points."""
    from model.plots import line_plot, save_rgb

    series = {
        k: (np.asarray(x), _smooth(np.asarray(y, np.float64) * scale))
        for k, (x, y) in curves.items()
    }
    path = Path(path)
    save_rgb(path, line_plot(series, title, "step", ylabel, size=(900, 540), log_y=True))
    return path


# ----------------------------------------------------------------------------- ablation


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
    _write_json(root / "ablation.json", result)
    (root / "ablation.md").write_text(_ablation_md(result))
    plot_curves(
        {r["name"]: training_curve(r["run"]) for r in rows},
        root / "curves.png",
        title=f"{set_name} ablation",
    )
    return result


def _as_list(data) -> list:
    return [data] if isinstance(data, str | Path) else list(data)


def _write_json(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(json_safe(obj), indent=1, default=float, allow_nan=False) + "\n")
    tmp.replace(path)


def _domains_mm(domains: dict) -> str:
    return ", ".join(f"{d} {_mm(m['MAE'])}" for d, m in sorted(domains.items())) or "—"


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
                _mm(r["train_mae"]) + star,
                _mm(r["val_score"]),
                *(f"{_mm(net.get(g))} ({_mm(fill.get(g))})" for g in regions),
                _domains_mm(r["domains"]),
                _delta(r["train_mae"], base["train_mae"]) if base else "—",
                _delta(r["val_score"], base["val_score"]) if base else "—",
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
        + _md_table(header, body)
    )
    if crits:
        text += "\n\\* the prediction term under that run's criterion, not the MAE.\n"
    return text + "\n![training curves](curves.png)\n"


def _run_ray(cfgs: dict[str, TrainConfig], data, root: Path, device: str) -> None:
    """Each config as one Ray task on a local Ray instance, sharing CPUs (and GPUs) evenly."""
    import ray as ray_mod
    import torch

    n = len(cfgs)
    ncpu = os.cpu_count() or 1
    cpus = max(1, ncpu // min(n, ncpu))
    gpus = 0.0
    task_device = device
    if resolve_device(device).type == "cuda":
        gpus = min(1.0, torch.cuda.device_count() / n)
        task_device = "cuda"  # Ray sets CUDA_VISIBLE_DEVICES per task
    started = not ray_mod.is_initialized()
    if started:
        ray_mod.init(num_cpus=ncpu, include_dashboard=False, ignore_reinit_error=True)
    try:
        task = ray_mod.remote(num_cpus=cpus, num_gpus=gpus, max_retries=0)(_train_task)
        refs = [task.remote(c, data, str(root / name), task_device, cpus) for name, c in
                cfgs.items()]  # fmt: skip
        ray_mod.get(refs)
    finally:
        if started:
            ray_mod.shutdown()


# ----------------------------------------------------------------------------- sim2real


SIM2REAL_RUNS = ("real", "real+nyuv2", "real+nyuv2+synthetic")
"""The sim-to-real runs, in table order."""


def _source_kind(path: str | Path) -> str:
    """``frames`` for a frame-format dataset root (with ``frames.jsonl``), else ``nyuv2``."""
    return "frames" if (Path(path) / "frames.jsonl").is_file() else "nyuv2"


def sim2real_sources(
    real: str | Path,
    nyuv2: str | Path | None = None,
    synthetic: str | Path | None = None,
    synthetic_share: float = 1 / 3,
    redegrade_synthetic: bool = False,
) -> tuple[SourceConfig, ...]:
    """Sources of one sim-to-real run: ``real`` (weight 1), ``nyuv2`` (weight 1: the paper's
    1:1 mix) and ``synthetic`` with ``synthetic_share`` of the batches (1/3: equal thirds).

    Only ``real`` has a val weight (1): every run is scored on the real val split. A NYUv2
    path without ``frames.jsonl`` is read as a NYUv2 source (``kind: nyuv2``). With
    ``redegrade_synthetic`` the synthetic frames get a fresh parametric draw per sample
    (:attr:`SourceConfig.redegrade`); the real and NYUv2 frames always stay as they are.
    """
    if not 0 < synthetic_share < 1:
        raise ValueError(f"synthetic_share must be in (0, 1), got {synthetic_share}")
    srcs = [SourceConfig(path=str(real), domain="real", weight=1.0, val_weight=1.0)]
    if nyuv2 is not None:
        srcs.append(SourceConfig(path=str(nyuv2), kind=_source_kind(nyuv2), domain="nyuv2",
                                 weight=1.0, val_weight=0.0))  # fmt: skip
    if synthetic is not None:
        others = sum(s.weight for s in srcs)
        srcs.append(
            SourceConfig(
                path=str(synthetic),
                domain="synthetic",
                weight=synthetic_share / (1 - synthetic_share) * others,
                val_weight=0.0,
                redegrade=redegrade_synthetic,
            )
        )
    return tuple(srcs)


def sim2real(
    cfg: TrainConfig,
    real: str | Path,
    nyuv2: str | Path,
    synthetic: str | Path,
    out: str | Path,
    steps: int,
    device: str = "auto",
    synthetic_share: float = 1 / 3,
) -> dict:
    """Does synthetic data help on real data? Three runs of ``cfg`` with ``steps`` steps each.

    ``out/real``: the real dataset alone; ``out/real+nyuv2``: real and NYUv2 1:1;
    ``out/real+nyuv2+synthetic``: plus the synthetic set with ``synthetic_share`` of the
    batches (default: equal thirds). Every run is validated on the real val split only (val
    weight 0 for the others). ``cfg`` must not set ``data.sources`` (they are built here);
    its augmentation, workers and cache apply, and ``data.redegrade`` re-degrades the
    synthetic frames online. Finished runs are skipped on a rerun.

    Writes ``out/sim2real.json`` and ``out/sim2real.md`` (run | sources | steps | val MAE
    all | val MAE holes | delta vs real-only). Returns the JSON's content (metres).
    """
    if cfg.data.sources:
        raise ValueError(
            "sim2real builds the data sources itself: use a config without data.sources"
        )
    for p in (real, nyuv2, synthetic):
        if not Path(p).exists():
            raise FileNotFoundError(f"{p}: no such dataset")
    out = Path(out)
    plans = {
        "real": sim2real_sources(real),
        "real+nyuv2": sim2real_sources(real, nyuv2),
        "real+nyuv2+synthetic": sim2real_sources(
            real, nyuv2, synthetic, synthetic_share, redegrade_synthetic=cfg.data.redegrade
        ),
    }
    rows = []
    for name in SIM2REAL_RUNS:
        srcs = plans[name]
        run_cfg = dataclasses.replace(
            cfg,
            optim=dataclasses.replace(cfg.optim, steps=steps),
            data=dataclasses.replace(cfg.data, sources=srcs),
        )
        trained = _train_or_skip(run_cfg, None, out / name, device)
        s = summarize_run(out / name)
        dom = s["domains"].get("real", {})
        rows.append(
            {
                "name": name,
                "run": str(out / name),
                "trained": trained,
                "steps": steps,
                "sources": [
                    {
                        "domain": x.domain,
                        "path": x.path,
                        "kind": x.kind,
                        "weight": x.weight,
                        "redegrade": x.redegrade,
                    }  # fmt: skip
                    for x in srcs
                ],
                "val_mae": dom.get("MAE", float("nan")),
                "val_holes_mae": dom.get("holes_MAE", float("nan")),
                "train_mae": s["train_mae"],
                "best_step": s["best_step"],
                "checkpoint": s["checkpoint"],
            }
        )
    result = {
        "steps": steps,
        "region": cfg.eval.region,
        "synthetic_share": synthetic_share,
        "package_version": __version__,
        "rows": rows,
    }
    _write_json(out / "sim2real.json", result)
    (out / "sim2real.md").write_text(_sim2real_md(result))
    return result


def _sim2real_md(result: dict) -> str:
    rows = result["rows"]
    base = rows[0]
    header = ["run", "sources", "steps", f"val MAE {result['region']} mm", "val MAE holes mm",
              "Δ vs real-only mm"]  # fmt: skip
    body = []
    for r in rows:
        total = sum(s["weight"] for s in r["sources"])
        srcs = ", ".join(f"{s['domain']} {s['weight'] / total:.0%}" for s in r["sources"])
        body.append([r["name"], srcs, r["steps"], _mm(r["val_mae"]), _mm(r["val_holes_mae"]),
                     "—" if r is base else _delta(r["val_mae"], base["val_mae"])])  # fmt: skip
    return (
        "# Sim-to-real\n\nThe same budget on real data alone, with NYUv2 (1:1) and with "
        "NYUv2 and synthetic data; every run validated on the real val split only (its best "
        "evaluation; percentages are shares of training batches).\n\n" + _md_table(header, body)
    )


# ----------------------------------------------------------------------------- tuning


@dataclass(frozen=True)
class SearchSpace:
    """The hyperparameters :func:`tune_hparams` searches (ranges inclusive, log where noted)."""

    lr: tuple[float, float] | None = None
    """Peak learning rate, log-uniform; None = two decades around the preset's own
    ``optim.lr`` (/10 to x10), so SGD presets (Ma & Karaman: 0.01) and AdamW presets (ours:
    3e-4) are each searched where their optimiser works."""
    weight_decay: tuple[float, float] = (1e-6, 1e-2)
    """Weight decay, log-uniform."""
    schedules: tuple[str, ...] = ("cosine", "step")
    """Learning-rate decays to choose from (``OptimConfig.schedule``)."""
    step_gamma: tuple[float, float] = (0.1, 0.5)
    """``step`` schedule: factor per decay, uniform."""
    step_every: tuple[float, float] = (0.2, 0.5)
    """``step`` schedule: steps between decays as a share of the run's steps, uniform."""
    criteria: tuple[str, ...] = ("l1", "l2", "huber", "berhu")
    """Loss criteria to choose from (``LossConfig.criterion``)."""
    w_smooth: tuple[float, float] = (1e-4, 1e-1)
    """Smoothness term weight, log-uniform."""
    w_grad: tuple[float, float] = (1e-3, 1.0)
    """Gradient term weight, log-uniform."""
    w_early: tuple[float, float] = (1e-2, 1.0)
    """Early-feedback term weight, log-uniform; searched only when the model has
    ``early_feedback``."""


def suggest_config(trial, cfg: TrainConfig, steps: int, space: SearchSpace = SearchSpace()):
    """``cfg`` with the trial's hyperparameters and ``steps`` steps (an Optuna trial, or an
    ``optuna.trial.FixedTrial`` to rebuild a config from stored params)."""
    lr_range = space.lr or (cfg.optim.lr / 10, cfg.optim.lr * 10)
    lr = trial.suggest_float("lr", *lr_range, log=True)
    wd = trial.suggest_float("weight_decay", *space.weight_decay, log=True)
    schedule = trial.suggest_categorical("schedule", list(space.schedules))
    optim = dataclasses.replace(cfg.optim, steps=steps, lr=lr, weight_decay=wd, schedule=schedule)
    if schedule == "step":
        gamma = trial.suggest_float("step_gamma", *space.step_gamma)
        every = trial.suggest_float("step_every", *space.step_every)
        optim = dataclasses.replace(
            optim, step_gamma=gamma, step_every=max(1, round(every * steps))
        )
    loss = dataclasses.replace(
        cfg.loss,
        criterion=trial.suggest_categorical("criterion", list(space.criteria)),
        w_smooth=trial.suggest_float("w_smooth", *space.w_smooth, log=True),
        w_grad=trial.suggest_float("w_grad", *space.w_grad, log=True),
    )
    if cfg.model.early_feedback:
        loss = dataclasses.replace(
            loss, w_early=trial.suggest_float("w_early", *space.w_early, log=True)
        )
    return dataclasses.replace(cfg, optim=optim, loss=loss)


def _import_optuna():
    try:
        import optuna
    except ImportError as err:
        raise ImportError(
            "tune_hparams needs optuna: pip install optuna (it is not a core dependency)"
        ) from err
    return optuna


def tune_hparams(
    cfg: TrainConfig,
    data: str | Path | Sequence[str | Path] | None,
    out: str | Path,
    trials: int,
    steps: int,
    device: str = "auto",
    seed: int = 0,
    space: SearchSpace = SearchSpace(),
) -> dict:
    """Optuna (TPE, seeded) search of ``cfg``'s training hyperparameters; any preset.

    Each trial trains ``steps`` steps into ``out/trial_NNN`` and is scored by its best
    validation score (metres; lower is better), so ``data`` needs a val split. The study is
    stored in ``out/study.db`` (SQLite): rerunning resumes it, running trials until ``trials``
    have completed; a trial killed mid-run is marked failed and its parameters are re-run in
    its own folder, which resumes from its checkpoint. The TPE sampler is seeded from
    ``(seed, trials so far)``: a fresh search is reproducible, and a resumed one does not
    repeat the draws made before it stopped. One search process per study.

    Writes ``out/best.yaml`` (the best trial's hyperparameters on ``cfg``, at ``cfg``'s own
    ``optim.steps``; a TrainConfig preset) and ``out/trials.md`` / ``out/trials.json``.

    Returns ``{best_trial, best_score, best_params, best_config, completed, trials}``.
    """
    optuna = _import_optuna()
    from optuna.trial import TrialState

    if trials < 1 or steps < 1:
        raise ValueError(f"trials and steps must be >= 1, got {trials}, {steps}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        study_name="tune",
        storage=f"sqlite:///{out / 'study.db'}",
        direction="minimize",
        load_if_exists=True,
    )
    # A sampler seeded alike in every process would repeat the first process's draws after a
    # resume; (seed, trials so far) keeps a fresh search reproducible and a resumed one new.
    sub_seed = np.random.SeedSequence([seed, len(study.trials)]).generate_state(1)[0]
    study.sampler = optuna.samplers.TPESampler(seed=int(sub_seed))
    base = to_dict(cfg)
    stored = study.user_attrs.get("base_config")
    if stored is None:
        study.set_user_attr("base_config", base)
        study.set_user_attr("steps", steps)
    elif stored != base or study.user_attrs.get("steps") != steps:
        raise ValueError(
            f"{out / 'study.db'}: this study searched another config or step budget; "
            "resume with the same ones or use a new --out"
        )
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        # left RUNNING by a killed search: fail it and re-run its params in its folder
        study.tell(t.number, state=TrialState.FAIL)
        study.enqueue_trial(t.params, user_attrs={"run_dir": t.user_attrs.get("run_dir")})

    def objective(trial) -> float:
        run_cfg = suggest_config(trial, cfg, steps, space)
        run_dir = trial.user_attrs.get("run_dir") or f"trial_{trial.number:03d}"
        trial.set_user_attr("run_dir", run_dir)
        _train_or_skip(run_cfg, data, out / run_dir, device)
        s = summarize_run(out / run_dir)
        trial.set_user_attr("best_step", s["best_step"])
        trial.set_user_attr("train_mae", s["train_mae"])
        if not np.isfinite(s["val_score"]):
            raise ValueError(f"{out / run_dir}: no validation score; the data needs a val split")
        return float(s["val_score"])

    done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    if trials > done:
        study.optimize(objective, n_trials=trials - done, catch=())
    return _write_tuning(study, cfg, steps, space, out)


def _write_tuning(study, cfg: TrainConfig, steps: int, space: SearchSpace, out: Path) -> dict:
    import optuna
    from optuna.trial import TrialState

    best = study.best_trial
    best_cfg = suggest_config(optuna.trial.FixedTrial(best.params), cfg, cfg.optim.steps, space)
    header = (
        f"# Best of an Optuna search ({out / 'study.db'}): trial {best.number}, best val "
        f"score {best.value * 1000:.3f} mm\n# after {steps} steps per trial; steps here are "
        "the preset's (step_every scaled to them).\n"
    )
    tmp = out / "best.yaml.tmp"
    tmp.write_text(header + yaml.safe_dump(to_dict(best_cfg), sort_keys=False))
    tmp.replace(out / "best.yaml")
    names = ["lr", "schedule", "step_gamma", "step_every", "weight_decay", "criterion",
             "w_smooth", "w_grad", "w_early"]  # fmt: skip
    rows, listing = [], []
    for t in study.get_trials(deepcopy=False):
        listing.append({"number": t.number, "state": t.state.name, "value": t.value,
                        "params": t.params, "user_attrs": t.user_attrs})  # fmt: skip
        cells = [
            f"**{t.number}**" if t.number == best.number else t.number,
            t.state.name.lower(),
            _mm(t.value, 3) if t.state == TrialState.COMPLETE else "—",
            t.user_attrs.get("best_step", "—"),
        ]
        for n in names:
            v = t.params.get(n)
            cells.append("—" if v is None else f"{v:.3g}" if isinstance(v, float) else v)
        cells.append(t.user_attrs.get("run_dir", "—"))
        rows.append(cells)
    (out / "trials.md").write_text(
        f"# Hyperparameter search: {steps} steps per trial\n\nScore: best validation MAE (mm). "
        f"Best: trial {best.number}, written to best.yaml.\n\n"
        + _md_table(["trial", "state", "score mm", "best step", *names, "run"], rows)
    )
    complete = [t for t in listing if t["state"] == "COMPLETE"]
    result = {
        "best_trial": best.number,
        "best_score": best.value,
        "best_params": best.params,
        "best_config": str(out / "best.yaml"),
        "completed": len(complete),
        "trials": listing,
    }
    _write_json(out / "trials.json", result)
    return result
