"""The masked residual U-Net: shapes, exact identity at initialisation, non-negative output."""

from __future__ import annotations

import pytest
import torch

from model.network import DepthCompletionNet, ModelConfig


def _inputs(b=2, h=48, w=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    rgb = torch.rand(b, 3, h, w, generator=g)
    fill = 0.5 + torch.rand(b, 1, h, w, generator=g)
    mask = (torch.rand(b, 1, h, w, generator=g) > 0.3).float()
    return rgb, fill, mask


@pytest.mark.parametrize("hw", [(48, 64), (37, 50)])
def test_zero_initialised_head_returns_the_filled_input_exactly(hw):
    torch.manual_seed(0)
    net = DepthCompletionNet(ModelConfig()).eval()
    rgb, fill, mask = _inputs(h=hw[0], w=hw[1])
    with torch.no_grad():
        out = net(rgb, fill, mask)
    assert out.shape == fill.shape
    assert torch.equal(out, fill)


def test_trained_head_changes_output_and_never_goes_negative():
    torch.manual_seed(0)
    net = DepthCompletionNet(ModelConfig())
    torch.nn.init.normal_(net.head.weight, std=1.0)
    torch.nn.init.constant_(net.head.bias, -5.0)
    rgb, fill, mask = _inputs()
    out = net(rgb, fill, mask)
    assert not torch.equal(out, fill)
    assert (out >= 0).all() and (out == 0).any()


def test_decoder_is_built_from_encoder_stages():
    net = DepthCompletionNet(ModelConfig(encoder="resnet50"))
    assert net.encoder.info.channels == (64, 256, 512, 1024, 2048)
    rgb, fill, mask = _inputs(b=1)
    assert net(rgb, fill, mask).shape == (1, 1, 48, 64)


def test_bad_shapes_and_names_are_refused():
    with pytest.raises(ValueError, match="unknown encoder 'vgg99'"):
        DepthCompletionNet(ModelConfig(encoder="vgg99"))
    net = DepthCompletionNet(ModelConfig())
    rgb, fill, mask = _inputs()
    with pytest.raises(ValueError, match=r"depth_fill and mask must be \(B, 1, H, W\)"):
        net(rgb, fill[:, :, :10], mask)
