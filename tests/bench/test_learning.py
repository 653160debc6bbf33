"""bench/learning.py: the network predictor on a tiny frame, for one fill and a pair."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from bench.learning import EvalFrame, network_predictor
from model.completers import fill_depth
from model.network import DepthCompletionNet, ModelConfig


def _frame(rng: np.random.Generator) -> EvalFrame:
    h, w = 32, 48
    rgb = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    gt = (0.6 + 0.1 * rng.random((h, w))).astype(np.float32)
    raw = np.where(rng.random((h, w)) < 0.3, 0.0, gt).astype(np.float32)
    return EvalFrame(rgb, raw, gt, None, "synthetic")


@pytest.mark.parametrize(
    "fill, inputs",
    [
        ("nearest", ("rgb", "depth", "mask")),
        ("nearest|joint_bilateral", ("rgb", "depth", "mask", "spread")),
    ],
)
def test_network_predictor_gives_the_network_its_fills(fill, inputs):
    torch.manual_seed(0)
    net = DepthCompletionNet(ModelConfig(width=0.25, fill=fill, inputs=inputs)).eval()
    f = _frame(np.random.default_rng(0))
    out = network_predictor(net, fill, torch.device("cpu"))(f)
    assert out.shape == f.raw.shape and out.dtype == np.float32
    assert f.fills[fill].shape == (len(fill.split("|")), *f.raw.shape)
    # a fresh network's head is zero: its answer is its fill (a pair's mean, gate at zero)
    np.testing.assert_allclose(out, fill_depth(fill, f.rgb, f.raw), atol=1e-5)
