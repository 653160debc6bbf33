"""DDP under torchrun on CPU (gloo): both ranks end with equal parameters, equal to one
process with the same global batch."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from model.data import AugmentConfig, DataConfig
from model.losses import LossConfig
from model.network import ModelConfig
from model.train import EvalConfig, OptimConfig, TrainConfig, train

ROOT = Path(__file__).resolve().parents[2]


def ddp_config(threads: int = 0) -> TrainConfig:
    """GroupNorm (per sample), fully valid toy ground truth and the plain masked mean (the
    hole share normalises by each rank's own hole count): the mean of the two ranks' losses
    is exactly the one-process loss, so the runs must agree to float tolerance.

    lr 1e-4: at 1e-3 AdamW moves this toy so far in 3 steps that max-unpool argmax choices
    flip on float rounding, and the one-process reference diverged from the ranks after step
    2 (4 of 4 runs on a fresh clone)."""
    return TrainConfig(
        model=ModelConfig(norm="group", early_feedback=True),
        optim=OptimConfig(steps=3, batch_size=4, lr=1e-4, warmup_steps=1),
        loss=LossConfig(w_early=0.5, w_smooth=0.01, hole_share=None),
        threads=threads,
        data=DataConfig(augment=AugmentConfig(crop_hw=(32, 48), hflip=True)),
        eval=EvalConfig(max_frames=1),
        log_every=1,
        tensorboard=False,
    )


def test_torchrun_two_ranks_equal_each_other_and_one_process(toy_dataset, tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    env.pop("WORLD_SIZE", None)
    out = tmp_path / "ddp"
    out.mkdir()
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node=2",
        str(ROOT / "tests" / "model" / "ddp_worker.py"),
        str(toy_dataset),
        str(out),
    ]
    proc = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r0 = torch.load(out / "params_rank0.pt", weights_only=True)
    r1 = torch.load(out / "params_rank1.pt", weights_only=True)
    single_out = tmp_path / "single"
    saved = {}
    threads = torch.get_num_threads()
    try:  # one thread, as each rank: reductions then sum in the same order
        train(
            ddp_config(threads=1),
            toy_dataset,
            single_out,
            device="cpu",
            hooks=[lambda s: saved.update(s.net.state_dict()) if s.step == 3 else None],
        )
    finally:
        torch.set_num_threads(threads)
    assert set(r0) == set(r1) == set(saved)
    for k in saved:
        torch.testing.assert_close(r0[k], r1[k], rtol=0, atol=0, msg=f"ranks differ at {k}")
        torch.testing.assert_close(
            r0[k], saved[k], rtol=1e-4, atol=1e-6, msg=f"ddp vs one process at {k}"
        )
    # rank 0 alone wrote the run folder
    assert (out / "checkpoints" / "last.pt").is_file() and (out / "log.jsonl").is_file()
    assert len((out / "log.jsonl").read_text().splitlines()) == 3


@pytest.mark.parametrize("optimizer,schedule", [("sgd", "step"), ("adamw", "constant")])
def test_other_optimisers_and_schedules_train(toy_dataset, tmp_path, optimizer, schedule):
    cfg = ddp_config()
    cfg = TrainConfig(
        model=cfg.model,
        loss=cfg.loss,
        data=cfg.data,
        eval=cfg.eval,
        tensorboard=False,
        optim=OptimConfig(
            optimizer=optimizer,
            schedule=schedule,
            steps=4,
            batch_size=2,
            lr=1e-3,
            warmup_steps=1,
            step_every=2,
            step_gamma=0.5,
        ),
    )
    summary = train(cfg, toy_dataset, tmp_path / "run", device="cpu")
    assert summary["step"] == 4 and summary["last_loss"] > 0
    from model.train import read_log

    lrs = [r["lr"] for r in read_log(tmp_path / "run")]
    if schedule == "step":
        assert lrs == pytest.approx([1e-3, 1e-3, 5e-4, 5e-4])
    else:
        assert lrs == pytest.approx([1e-3] * 4)
