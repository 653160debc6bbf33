"""Run folders of the experiments: finished or not, their numbers, their JSON files."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from model.checkpoint import load_checkpoint
from model.train import TrainConfig, read_log, train
from realdata.config import to_dict
from realdata.frames import json_safe

_TAIL = 0.1
"""Share of the last training steps whose mean is a run's training MAE."""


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


def train_or_skip(cfg: TrainConfig, data, run_dir: Path, device: str) -> bool:
    """Train (or resume) ``cfg`` into ``run_dir`` unless finished; True when it trained."""
    if run_finished(run_dir, cfg):
        print(f"{run_dir}: finished, skipped", file=sys.stderr)
        return False
    train(cfg, data, run_dir, device=device)
    return True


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


def write_json(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(json_safe(obj), indent=1, default=float, allow_nan=False) + "\n")
    tmp.replace(path)
