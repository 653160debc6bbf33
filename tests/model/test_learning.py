"""Learning happens: a tiny network trained for seconds beats its own fill on holes, on frames
it has not seen, by a margin that a residual without gradient or a loss on the wrong pixels
would miss."""

from __future__ import annotations

import pytest

from model.data import AugmentConfig, DataConfig
from model.losses import LossConfig
from model.network import ModelConfig
from model.train import EvalConfig, OptimConfig, TrainConfig, read_log, train
from realdata.toy import make_toy_dataset


def tiny_run(loss: LossConfig) -> TrainConfig:
    return TrainConfig(
        model=ModelConfig(width=0.125, upsampling="bilinear", fill="nearest"),
        optim=OptimConfig(steps=150, batch_size=8, lr=3e-3, warmup_steps=10),
        loss=loss,
        data=DataConfig(augment=AugmentConfig(crop_hw=(32, 32), hflip=True)),
        eval=EvalConfig(region="holes", max_frames=0),
        checkpoint_every=1000,
        log_every=50,
        tensorboard=False,
        threads=2,
    )


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    # box edges are holes: the nearest fill takes the box or the plane, whichever is nearer
    return make_toy_dataset(tmp_path_factory.mktemp("learn") / "toy", scenes=12, views=2)


def holes_after(cfg: TrainConfig, data, out) -> tuple[float, float]:
    """(network, fill) holes MAE on the val frames after training, metres."""
    summary = train(cfg, data, out, device="cpu")
    last = read_log(out, "eval.jsonl")[-1]
    assert summary["step"] == cfg.optim.steps
    return last["holes_MAE"], last["fill"]["holes_MAE"]


def test_a_tiny_network_beats_its_fill_on_unseen_holes(toy, tmp_path):
    net, fill = holes_after(tiny_run(LossConfig(hole_share=0.5)), toy, tmp_path / "holes")
    assert net < 0.7 * fill, (net, fill)


def test_a_loss_on_the_measured_pixels_only_leaves_the_holes_to_the_fill(toy, tmp_path):
    # the same run with the whole prediction term on valid-input pixels: there the fill is
    # the measurement, so the residual learns to stay put and the holes stay the fill's
    net, fill = holes_after(tiny_run(LossConfig(hole_share=0.0)), toy, tmp_path / "valid")
    assert net > 0.85 * fill, (net, fill)
