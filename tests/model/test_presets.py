"""Every training preset and ablation config builds its network and trains one step at 64x48."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from model.data import arrays_to_sample, collate
from model.losses import completion_loss
from model.network import DepthCompletionNet
from model.train import TrainConfig
from realdata.config import load_config
from realdata.toy import toy_view

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
PRESETS = sorted(CONFIGS.glob("train/*.yaml")) + sorted(CONFIGS.glob("ablation/*/*.yaml"))


def test_the_ablation_sets_match_the_papers_table():
    names = {p.parent.name: set() for p in PRESETS if p.parent.parent.name == "ablation"}
    for p in PRESETS:
        if p.parent.parent.name == "ablation":
            names[p.parent.name].add(p.stem)
    assert names["incremental"] == {
        "unet",
        "criterion",
        "dol",
        "mask",
        "unpool",
        "delta",
        "delta-interp-mask",
    }
    assert names["decremental"] == {
        "full",
        "criterion",
        "dol",
        "mask",
        "unpool",
        "delta",
        "interp",
        "delta-interp",
    }


@pytest.mark.parametrize("path", PRESETS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_preset_builds_and_trains_a_step_at_64x48(path):
    cfg = load_config(TrainConfig, path)
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(2):
        rgb, gt, raw = toy_view(rng, 64, 48)
        samples.append(arrays_to_sample(rgb, raw, gt, fill=cfg.model.fill))
    batch = collate(samples)
    if cfg.model.fill == "none":
        assert torch.equal(batch["fill"], batch["depth_raw"])
    else:
        assert (batch["fill"] > 0).all()
    torch.manual_seed(0)
    net = DepthCompletionNet(cfg.model)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-3)
    before = {k: v.detach().clone() for k, v in net.state_dict().items()}
    out = net(batch["rgb"], batch["fill"], batch["mask"], all_outputs=True)
    assert out.depth.shape == (2, 1, 48, 64) and (out.depth >= 0).all()
    assert len(out.early) == (4 if cfg.model.early_feedback else 0)
    loss, terms = completion_loss(cfg.loss, batch, out.depth, out.early, out.rgb)
    assert torch.isfinite(loss) and loss > 0
    opt.zero_grad()
    loss.backward()
    opt.step()
    changed = [k for k, v in net.state_dict().items() if not torch.equal(v, before[k])]
    assert "head.weight" in changed and any(k.startswith("encoder.") for k in changed)


@pytest.mark.parametrize("path", PRESETS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_preset_runs_two_trainer_steps_on_cpu(path, toy_dataset, tmp_path):
    from model.train import read_log, train

    over = [
        "optim.steps=2",
        "optim.batch_size=2",
        "optim.warmup_steps=1",
        "data.augment.crop_hw=[48,64]",
        "eval.max_frames=1",
        "tensorboard=false",
        "checkpoint_every=1",
    ]
    cfg = load_config(TrainConfig, path, over)
    summary = train(cfg, toy_dataset, tmp_path / "run", device="cpu")
    assert summary["step"] == 2 and np.isfinite(summary["last_loss"])
    assert len(read_log(tmp_path / "run")) == 2
    assert (tmp_path / "run" / "checkpoints" / "best.pt").is_file()
