"""bench/val_score.py: a run's validation score of any checkpoint, as its trainer scored."""

from __future__ import annotations

import json

import pytest

from bench import val_score
from model.checkpoint import average_checkpoints, save_checkpoint
from model.network import ModelConfig
from model.train import EvalConfig, OptimConfig, TrainConfig, read_log, train


def test_a_runs_last_checkpoint_scores_its_last_evaluation(toy_dataset, tmp_path):
    cfg = TrainConfig(
        model=ModelConfig(width=0.125),
        optim=OptimConfig(steps=4, batch_size=2, warmup_steps=1),
        eval=EvalConfig(every=4, region="holes"),
        checkpoint_every=4,
        tensorboard=False,
    )
    run = tmp_path / "run"
    train(cfg, toy_dataset, run, device="cpu")
    last = run / "checkpoints" / "last.pt"
    save_checkpoint(average_checkpoints([last, last]), tmp_path / "soup.pt")
    out = tmp_path / "rows.json"
    args = ["--run", str(run), "--checkpoints", str(last), str(tmp_path / "soup.pt")]
    assert val_score.main([*args, "--out", str(out), "--threads", "1"]) == 0
    rows = json.loads(out.read_text())
    logged = read_log(run, "eval.jsonl")[-1]
    assert rows[0]["score"] == pytest.approx(logged["score"] * 1000, abs=1e-3)
    assert rows[0]["holes_MAE"] == pytest.approx(logged["holes_MAE"] * 1000, abs=1e-3)
    assert rows[1]["score"] == pytest.approx(rows[0]["score"], abs=1e-3)  # itself, averaged
    assert rows[0]["region"] == "holes" and rows[0]["frames"] > 0
