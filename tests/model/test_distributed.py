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
        model=ModelConfig(width=0.25, norm="group", early_feedback=True),
        optim=OptimConfig(steps=3, batch_size=4, lr=1e-4, warmup_steps=1),
        loss=LossConfig(w_early=0.5, w_smooth=0.01, hole_share=None),
        threads=threads,
        data=DataConfig(augment=AugmentConfig(crop_hw=(32, 48), hflip=True)),
        eval=EvalConfig(max_frames=1),
        log_every=1,
        tensorboard=False,
    )


def _torchrun(ranks: int, data: Path, out: Path) -> dict[int, dict]:
    """``ddp_worker.py`` under torchrun with ``ranks`` processes: each rank's parameters."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    env.pop("WORLD_SIZE", None)
    out.mkdir()
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        f"--nproc_per_node={ranks}",
        str(ROOT / "tests" / "model" / "ddp_worker.py"),
        str(data),
        str(out),
    ]
    proc = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for r in range(ranks):  # each rank trained inside a process group, DDP-wrapped
        assert (out / f"distributed_rank{r}.txt").read_text() == f"gloo {ranks}"
    return {r: torch.load(out / f"params_rank{r}.pt", weights_only=True) for r in range(ranks)}


def _one_process(data: Path, out: Path) -> dict:
    """The same run in this process (no process group), with one thread as each rank has:
    reductions then sum in the same order."""
    saved = {}
    threads = torch.get_num_threads()
    try:
        train(
            ddp_config(threads=1),
            data,
            out,
            device="cpu",
            hooks=[lambda s: saved.update(s.net.state_dict()) if s.step == 3 else None],
        )
    finally:
        torch.set_num_threads(threads)
    return saved


def test_torchrun_two_ranks_equal_each_other_and_one_process(toy_dataset, tmp_path):
    out = tmp_path / "ddp"
    ranks = _torchrun(2, toy_dataset, out)
    saved = _one_process(toy_dataset, tmp_path / "single")
    r0, r1 = ranks[0], ranks[1]
    assert set(r0) == set(r1) == set(saved)
    for k in saved:
        torch.testing.assert_close(r0[k], r1[k], rtol=0, atol=0, msg=f"ranks differ at {k}")
        torch.testing.assert_close(
            r0[k], saved[k], rtol=1e-4, atol=1e-6, msg=f"ddp vs one process at {k}"
        )
    # rank 0 alone wrote the run folder
    assert (out / "checkpoints" / "last.pt").is_file() and (out / "log.jsonl").is_file()
    assert len((out / "log.jsonl").read_text().splitlines()) == 3


def test_torchrun_one_rank_runs_the_ddp_path_and_equals_one_process(toy_dataset, tmp_path):
    """One rank under torchrun (what bench/gpu.py runs with NCCL on one GPU) joins a process
    group and trains through DDP; it ends where the plain process does."""
    r0 = _torchrun(1, toy_dataset, tmp_path / "ddp")[0]
    saved = _one_process(toy_dataset, tmp_path / "single")
    for k in saved:
        torch.testing.assert_close(r0[k], saved[k], rtol=1e-5, atol=1e-7, msg=k)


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
