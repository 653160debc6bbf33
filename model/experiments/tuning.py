"""Optuna (TPE) search of a preset's training hyperparameters (the paper's Table 2)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from model.experiments.runs import summarize_run, train_or_skip, write_json
from model.experiments.tables import md_table, mm
from model.train import TrainConfig
from realdata.config import to_dict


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
        train_or_skip(run_cfg, data, out / run_dir, device)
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
            mm(t.value, 3) if t.state == TrialState.COMPLETE else "—",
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
        + md_table(["trial", "state", "score mm", "best step", *names, "run"], rows)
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
    write_json(out / "trials.json", result)
    return result
