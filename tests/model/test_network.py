"""The network family: every switch builds and runs, unpooling uses its encoder's indices,
zero-initialised residual heads return the fill exactly, outputs are never negative."""

from __future__ import annotations

import dataclasses

import pytest
import torch
import torch.nn.functional as F

from model.network import (
    ENCODERS,
    MA_KARAMAN,
    UPSAMPLING,
    DecoderLevel,
    DepthCompletionNet,
    ModelConfig,
    count_parameters,
)
from model.network.backbones import ResNet


def _inputs(b=2, h=48, w=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    rgb = torch.rand(b, 3, h, w, generator=g)
    fill = 0.5 + torch.rand(b, 1, h, w, generator=g)
    mask = (torch.rand(b, 1, h, w, generator=g) > 0.3).float()
    return rgb, fill, mask


@pytest.mark.parametrize("upsampling", UPSAMPLING)
@pytest.mark.parametrize("hw", [(48, 64), (37, 50)])
def test_zero_initialised_residual_head_returns_the_fill_exactly(upsampling, hw):
    torch.manual_seed(0)
    cfg = ModelConfig(upsampling=upsampling, early_feedback=True, rgb_head=True)
    net = DepthCompletionNet(cfg).eval()
    rgb, fill, mask = _inputs(h=hw[0], w=hw[1])
    with torch.no_grad():
        out = net(rgb, fill, mask, all_outputs=True)
    assert out.depth.shape == fill.shape
    assert torch.equal(out.depth, fill)
    # early heads return the block mean of the (padded) fill at their stride
    assert [tuple(e.shape[-2:]) for e in out.early] == [
        (-(-hw[0] // s), -(-hw[1] // s)) for s in (16, 8, 4, 2)
    ]
    s2 = out.early[-1]
    padded = F.pad(fill, (0, (-hw[1]) % 32, 0, (-hw[0]) % 32), mode="replicate")
    expect = F.avg_pool2d(padded, 2)[:, :, : s2.shape[2], : s2.shape[3]]
    torch.testing.assert_close(s2, expect)
    assert out.rgb.shape == rgb.shape and (out.rgb >= 0).all() and (out.rgb <= 1).all()


def test_trained_head_changes_output_and_never_goes_negative():
    torch.manual_seed(0)
    net = DepthCompletionNet(ModelConfig())
    torch.nn.init.normal_(net.head.weight, std=1.0)
    torch.nn.init.constant_(net.head.bias, -500.0)  # -5 m in the centimetre unit
    rgb, fill, mask = _inputs()
    out = net(rgb, fill, mask)
    assert not torch.equal(out, fill)
    assert (out >= 0).all() and (out < 1e-3).any()  # pushed far below 0, not negative


def test_direct_prediction_starts_at_the_initial_depth_and_can_learn_holes():
    absolute = ModelConfig(
        residual=False, fill="none", init_depth_m=0.8, depth_centre=False, depth_unit_m=1.0
    )
    net = DepthCompletionNet(absolute)
    rgb, fill, mask = _inputs()
    out = net(rgb, fill * mask, mask)
    torch.testing.assert_close(out, torch.full_like(out, 0.8))
    # centred: an untrained direct prediction is each sample's mean valid input depth
    net = DepthCompletionNet(ModelConfig(residual=False, fill="none"))
    out = net(rgb, fill * mask, mask)
    mean = (fill * mask).sum(dim=(2, 3), keepdim=True) / mask.sum(dim=(2, 3), keepdim=True)
    torch.testing.assert_close(out, mean.expand_as(out))
    assert net(rgb, fill * mask, mask, all_outputs=True).base is None  # nothing to add to
    # residual over a raw input: holes (0) still get a gradient
    net = DepthCompletionNet(ModelConfig(fill="none"))
    out = net(rgb, fill * mask, mask)
    out.sum().backward()
    assert net.head.bias.grad.abs() > 0


@pytest.mark.parametrize("encoder", sorted(ENCODERS))
def test_decoder_is_built_from_encoder_stages(encoder):
    net = DepthCompletionNet(ModelConfig(encoder=encoder, upsampling="unpool"))
    info = net.encoder.info
    expect = {
        "resnet18": (5, 64, 64, 128, 256),
        "resnet34": (5, 64, 64, 128, 256),
        "resnet50": (5, 64, 256, 512, 1024),
        "vgg16": (64, 128, 256, 512, 512),
    }[encoder]
    assert info.skip_channels == expect
    assert info.bottom_channels == {"resnet50": 2048, "vgg16": 512}.get(encoder, 512)
    assert net.encoder.info.pooled == (
        (True,) * 5 if encoder == "vgg16" else (False, True) + (False,) * 3
    )
    rgb, fill, mask = _inputs(b=1)
    enc = net.encoder(torch.cat([rgb, fill, mask], 1), with_indices=True)
    for k, (skip, idx) in enumerate(zip(enc.skips, enc.indices, strict=True)):
        assert skip.shape[1] == info.skip_channels[k] and skip.shape[-1] == 64 >> k
        assert idx.shape[:2] == skip.shape[:2] and idx.shape[-1] == 32 >> k
    assert net(rgb, fill, mask).shape == (1, 1, 48, 64)


def test_vgg_unpooling_puts_values_where_its_encoder_pooled():
    torch.manual_seed(0)
    net = DepthCompletionNet(ModelConfig(encoder="vgg16", upsampling="unpool")).eval()
    rgb, fill, mask = _inputs(b=1, h=64, w=64)  # a multiple of the stride: no padding
    x, _, _ = net.input_tensor(rgb, fill, mask)
    with torch.no_grad():
        enc = net.encoder(x, with_indices=True)
        # the encoder's own pools: recompute the first block's pooling independently
        block1 = net.encoder.blocks[0](x)
        _, idx = F.max_pool2d(block1, 2, 2, return_indices=True)
    assert torch.equal(enc.indices[0], idx)
    captured = {}
    level: DecoderLevel = net.levels[-1]  # stride 2 -> 1, uses indices[0]
    hook = level.post.register_forward_hook(lambda m, i, o: captured.update(input=i[0]))
    with torch.no_grad():
        net(rgb, fill, mask)
    hook.remove()
    unpooled = captured["input"][:, : idx.shape[1]]  # before the U-Net skip concatenation
    # every non-zero of the unpooled map sits at a position its encoder's pool took
    chosen = torch.zeros_like(unpooled, dtype=torch.bool).flatten(2)
    chosen.scatter_(2, idx.flatten(2), True)
    nonzero = (unpooled != 0).flatten(2)
    assert nonzero.any() and not (nonzero & ~chosen).any()


def test_resnet_unpooling_uses_the_stem_max_pool_indices():
    torch.manual_seed(0)
    net = DepthCompletionNet(ModelConfig(encoder="resnet18", upsampling="unpool")).eval()
    rgb, fill, mask = _inputs(b=1)
    x, _, _ = net.input_tensor(rgb, fill, mask)
    with torch.no_grad():
        enc = net.encoder(x, with_indices=True)
        stem = net.encoder.stem(x)
        _, idx = F.max_pool2d(stem, 3, 2, 1, return_indices=True)
    assert torch.equal(enc.indices[1], idx)


def test_inputs_set_the_first_layer_and_weights_load_from_a_local_file(tmp_path):
    torch.manual_seed(1)
    backbone = ResNet("resnet18")
    # A torchvision file: its parameter names, and the classifier the encoder does not have.
    state = backbone.state_dict() | {
        "fc.weight": torch.zeros(1000, 512),
        "fc.bias": torch.zeros(1000),
    }
    assert state["layer2.0.downsample.0.weight"].shape == (128, 64, 1, 1)
    assert len(state) == 122  # as torchvision's resnet18-f37072fd.pth
    path = tmp_path / "resnet18.pth"
    torch.save(state, path)
    cfg = ModelConfig(encoder_weights=str(path), inputs=("rgb", "depth", "mask"))
    net = DepthCompletionNet(cfg)
    conv1 = net.encoder.stem[0]
    assert conv1.in_channels == 5
    torch.testing.assert_close(conv1.weight[:, :3], backbone.conv1.weight)
    mean = backbone.conv1.weight.mean(dim=1)
    torch.testing.assert_close(conv1.weight[:, 3], mean)
    torch.testing.assert_close(
        net.encoder.layers[0][0].conv1.weight, backbone.layer1[0].conv1.weight
    )
    rgbd = DepthCompletionNet(dataclasses.replace(cfg, inputs=("rgb", "depth")))
    assert rgbd.encoder.stem[0].in_channels == 4
    with pytest.raises(FileNotFoundError, match="nope.pth: encoder weights file not found"):
        DepthCompletionNet(ModelConfig(encoder_weights=str(tmp_path / "nope.pth")))
    with pytest.raises(ValueError, match="does not match the torchvision VGG"):
        DepthCompletionNet(ModelConfig(encoder="vgg16", encoder_weights=str(path)))


def test_ma_karaman_preset():
    net = DepthCompletionNet(MA_KARAMAN)
    assert net.in_channels == 4 and not MA_KARAMAN.unet and not MA_KARAMAN.residual
    assert all(type(level.up).__name__ == "UpProjection" for level in net.levels)
    rgb, fill, mask = _inputs()
    out = net(rgb, fill * mask, mask)  # raw depth, holes 0: no fill
    assert out.shape == fill.shape and (out >= 0).all()


def test_bad_configs_and_shapes_are_refused():
    with pytest.raises(ValueError, match="unknown encoder 'vgg99'"):
        ModelConfig(encoder="vgg99")
    with pytest.raises(ValueError, match="unknown upsampling 'nearest'"):
        ModelConfig(upsampling="nearest")
    with pytest.raises(ValueError, match="unknown fill 'magic'"):
        ModelConfig(fill="magic")
    with pytest.raises(ValueError, match="inputs must be distinct names"):
        ModelConfig(inputs=("rgb", "normals"))
    with pytest.raises(ValueError, match="decoder_channels needs 5 entries"):
        ModelConfig(decoder_channels=(64, 32))
    net = DepthCompletionNet(ModelConfig())
    rgb, fill, mask = _inputs()
    with pytest.raises(ValueError, match=r"depth_fill must be \(B, 1, H, W\)"):
        net(rgb, fill[:, :, :10], mask)


def test_width_multiplier_scales_channels_and_compute():
    full = DepthCompletionNet(ModelConfig())
    half = DepthCompletionNet(ModelConfig(width=0.5))
    assert half.encoder.info.skip_channels == (5, 32, 32, 64, 128)
    assert half.encoder.info.bottom_channels == 256
    assert [lv.post[-2].num_features for lv in half.levels] == [128, 64, 32, 32, 16]
    ratio = count_parameters(half) / count_parameters(full)
    assert 0.2 < ratio < 0.3  # parameters (and FLOPs) fall about as width^2
    rgb, fill, mask = _inputs()
    torch.testing.assert_close(half(rgb, fill, mask), fill)  # zero head: the fill
    with pytest.raises(ValueError, match="full-width"):
        ModelConfig(width=0.5, encoder_weights="resnet18.pth")
    with pytest.raises(ValueError, match="ResNet"):
        ModelConfig(width=0.5, encoder="vgg16")


def test_depth_input_is_centred_per_sample_and_in_centimetres():
    net = DepthCompletionNet(ModelConfig(inputs=("depth", "mask")))
    fill = torch.zeros(2, 1, 4, 4)
    fill[0] = 1.0
    fill[0, 0, 0, 0] = 1.03  # mean 1.001875 m
    fill[1, 0, :2] = 2.0  # the other half is a hole (0)
    mask = (fill > 0).float()
    x, centre, unit = net.input_tensor(torch.zeros(2, 3, 4, 4), fill, mask)
    assert unit == 0.01
    assert centre.flatten().tolist() == pytest.approx([1.001875, 2.0])
    assert x[0, 0, 0, 0].item() == pytest.approx((1.03 - 1.001875) * 100, rel=1e-4)
    assert (x[1, 0, 2:] == 0).all() and (x[1, 0, :2] == 0).all()
    # the same shape seen from 1 m further gives the same input
    x2, _, _ = net.input_tensor(torch.zeros(2, 3, 4, 4), fill + mask, mask)
    torch.testing.assert_close(x2, x, atol=1e-3, rtol=0)


def test_reference_depth_makes_the_network_scale_invariant():
    torch.manual_seed(0)
    rgb, fill, mask = _inputs(b=1)
    corrections = {}
    for ref in (0.0, 0.5):
        net = DepthCompletionNet(ModelConfig(width=0.25, depth_reference_m=ref)).eval()
        torch.nn.init.normal_(net.head.weight, std=0.05)
        with torch.no_grad():
            x1, _, unit1 = net.input_tensor(rgb, fill, mask)
            x3, _, unit3 = net.input_tensor(rgb, 3 * fill, mask)
            corrections[ref] = [net(rgb, k * fill, mask) - k * fill for k in (1, 3)]
        if ref:
            # three times as far: the same input, a unit three times as large
            torch.testing.assert_close(x3, x1)
            torch.testing.assert_close(unit3, 3 * unit1)
    near, far = corrections[0.5]
    assert near.abs().mean() > 1e-3
    torch.testing.assert_close(far, 3 * near, atol=1e-5, rtol=1e-4)
    near, far = corrections[0.0]  # without: centimetres at every distance
    assert not torch.allclose(far, 3 * near, atol=1e-4)
    with pytest.raises(ValueError, match="depth_reference_m must be >= 0"):
        ModelConfig(depth_reference_m=-1.0)
    with pytest.raises(ValueError, match="needs depth_centre"):
        ModelConfig(depth_reference_m=0.5, depth_centre=False)


PAIR = dict(fill="nearest|joint_bilateral", inputs=("rgb", "depth", "mask", "spread"))


def test_a_pair_of_fills_starts_at_their_mean_and_its_gate_reaches_either():
    torch.manual_seed(0)
    rgb, a, mask = _inputs(b=2)
    b = torch.where(mask > 0, a, a + 0.2 * torch.rand_like(a))  # the fills agree where measured
    pair = torch.cat([a, b], dim=1)
    net = DepthCompletionNet(ModelConfig(width=0.25, **PAIR)).eval()
    assert net.in_channels == 6 and net.head.out_channels == 2
    with torch.no_grad():
        x, _, unit = net.input_tensor(rgb, pair, mask)
        torch.testing.assert_close(x[:, 5:6], (b - a) / (2 * unit))  # spread, in the unit
        assert torch.equal(net(rgb, pair, mask), pair.mean(dim=1, keepdim=True))  # zero head
        for gate, want in ((50.0, b), (-50.0, a)):  # the gate alone: one fill or the other
            net.head.bias[1] = gate
            torch.testing.assert_close(net(rgb, pair, mask), want, atol=1e-6, rtol=0)
            assert net(rgb, pair, mask).shape == want.shape
        net.head.bias[0] = 1.0  # the correction adds on top of the gated base (1 cm)
        torch.testing.assert_close(net(rgb, pair, mask), a + 0.01, atol=1e-6, rtol=0)
    with pytest.raises(ValueError, match=r"depth_fill must be \(B, 2, H, W\)"):
        net(rgb, a, mask)
    with pytest.raises(ValueError, match="'spread' input go together"):
        ModelConfig(fill="nearest|joint_bilateral")
    with pytest.raises(ValueError, match="'spread' input go together"):
        ModelConfig(fill="nearest|telea|joint_bilateral")
    with pytest.raises(ValueError, match="'spread' input go together"):
        ModelConfig(inputs=PAIR["inputs"])
    with pytest.raises(ValueError, match="needs residual"):
        ModelConfig(residual=False, **PAIR)


def test_a_choice_of_three_fills_starts_at_their_mean_and_its_softmax_reaches_each():
    torch.manual_seed(0)
    rgb, a, mask = _inputs(b=2)
    b = torch.where(mask > 0, a, a + 0.2 * torch.rand_like(a))
    c = torch.where(mask > 0, a, a - 0.1 * torch.rand_like(a))
    fills = torch.cat([a, b, c], dim=1)
    mean = fills.mean(dim=1, keepdim=True)
    cfg = ModelConfig(width=0.25, fill="nearest|telea|joint_bilateral", inputs=PAIR["inputs"])
    assert cfg.encoder_inputs() == ("rgb", "depth", "mask", "spread", "spread")
    net = DepthCompletionNet(cfg).eval()
    assert net.in_channels == 7 and net.head.out_channels == 3
    with torch.no_grad():
        x, _, unit = net.input_tensor(rgb, fills, mask)
        torch.testing.assert_close(x[:, 5:7], (fills[:, 1:] - mean) / unit)  # spread per fill
        assert x[:, 5:7][mask.expand(-1, 2, -1, -1) > 0].abs().max() < 1e-4  # 0 where measured
        torch.testing.assert_close(net(rgb, fills, mask), mean, atol=1e-6, rtol=0)  # zero head
        for logits, want in (((-50.0, -50.0), a), ((50.0, 0.0), b), ((0.0, 50.0), c)):
            net.head.bias[1:] = torch.tensor(logits)
            torch.testing.assert_close(net(rgb, fills, mask), want, atol=1e-6, rtol=0)
        net.head.bias[0] = -1.0  # the correction adds on top of the chosen fill (-1 cm)
        torch.testing.assert_close(net(rgb, fills, mask), c - 0.01, atol=1e-6, rtol=0)
        out = net(rgb, fills, mask, all_outputs=True)  # the base: the choice, no correction
        torch.testing.assert_close(out.base, c, atol=1e-6, rtol=0)
        torch.testing.assert_close(out.depth, c - 0.01, atol=1e-6, rtol=0)
    with pytest.raises(ValueError, match=r"depth_fill must be \(B, 3, H, W\)"):
        net(rgb, fills[:, :2], mask)


def test_channels_last_inputs_on_a_padded_frame_give_the_same_depth_in_that_layout():
    """A frame whose size is not a multiple of the stride is padded (replicate padding returns
    NCHW); given channels-last inputs (``model predict``'s layout) the network keeps that
    layout through the encoder's input and gives the depth of NCHW inputs."""
    torch.manual_seed(3)
    net = DepthCompletionNet(ModelConfig(width=0.25)).eval()
    torch.nn.init.normal_(net.head.weight, std=1e-3)
    rgb, fill = torch.rand(1, 3, 37, 53), 1.0 + torch.rand(1, 1, 37, 53)
    mask = (torch.rand(1, 1, 37, 53) > 0.3).float()
    cl = [t.contiguous(memory_format=torch.channels_last) for t in (rgb, fill, mask)]
    seen = []
    net.encoder.register_forward_pre_hook(lambda m, args: seen.append(args[0]))
    with torch.no_grad():
        want, got = net(rgb, fill, mask), net(*cl)
    assert not seen[0].is_contiguous(memory_format=torch.channels_last)
    assert seen[1].is_contiguous(memory_format=torch.channels_last)
    torch.testing.assert_close(got, want, atol=1e-6, rtol=1e-5)
