"""Encoders as feature extractors: per-stage skips, the bottom, and unpooling indices, over the
backbones of :mod:`model.network.backbones`; the registry :data:`ENCODERS`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from model.network.backbones import VGG, ResNet, load_torchvision_state
from realdata.registry import Registry

INPUTS = ("rgb", "depth", "mask", "spread")
"""The network's input names, in channel order (``spread``: the differences of a choice of
fills, only with a choice ``ModelConfig.fill``; one channel per fill but the first,
``ModelConfig.encoder_inputs``)."""
DEFAULT_INPUTS = ("rgb", "depth", "mask")
INPUT_CHANNELS = {"rgb": 3, "depth": 1, "mask": 1, "spread": 1}


@dataclass(frozen=True)
class EncoderInfo:
    """Per-stage metadata of an encoder.

    ``skip_channels``: channels of the features at strides 1, 2, 4, 8, 16 (finest first);
    ``bottom_channels``: channels at stride 32; ``pooled``: for each of the 5 downsampling
    steps, whether the encoder's own max-pooling made it (otherwise its unpooling indices
    are the 2x2 argmax of the finer encoder feature).
    """

    skip_channels: tuple[int, ...]
    bottom_channels: int
    pooled: tuple[bool, ...]
    strides: tuple[int, ...] = (1, 2, 4, 8, 16, 32)


@dataclass
class EncoderOutput:
    """``skips`` at strides 1..16 (finest first), ``bottom`` at 32, ``indices[k]``: max-pool
    indices from the resolution of ``skips[k]`` to the next (None unless asked for)."""

    skips: list[torch.Tensor]
    bottom: torch.Tensor
    indices: list[torch.Tensor | None]


def _adapt_first_conv(conv: nn.Conv2d, inputs: tuple[str, ...], pretrained: bool) -> nn.Conv2d:
    """A copy of ``conv`` taking the channels of ``inputs``; pretrained RGB filters kept."""
    cin = sum(INPUT_CHANNELS[i] for i in inputs)
    new = nn.Conv2d(
        cin,
        conv.out_channels,
        conv.kernel_size,
        conv.stride,
        conv.padding,
        bias=conv.bias is not None,
    )
    if not pretrained:
        nn.init.kaiming_normal_(new.weight, mode="fan_out", nonlinearity="relu")
        if new.bias is not None:
            nn.init.zeros_(new.bias)
        return new
    with torch.no_grad():
        old = conv.weight
        mean = old.mean(dim=1, keepdim=True)
        c = 0
        for name in inputs:
            if name == "rgb":
                new.weight[:, c : c + 3] = old
            else:
                new.weight[:, c : c + 1] = mean
            c += INPUT_CHANNELS[name]
        if new.bias is not None:
            new.bias.copy_(conv.bias)
    return new


def _argmax_indices(x: torch.Tensor) -> torch.Tensor:
    return F.max_pool2d(x, 2, 2, return_indices=True)[1]


class ResNetEncoder(nn.Module):
    """A ResNet (torchvision's layout, :mod:`model.network.backbones`) as a feature extractor.

    Skips: the input itself (stride 1), conv1 (2), layer1 (4), layer2 (8), layer3 (16); bottom:
    layer4 (32). The stem's max-pool (stride 2 -> 4) gives real pooling indices; the other
    steps downsample by strided convolution, and their unpooling indices are the 2x2 argmax
    of the finer encoder feature (where a max-pool there would have taken its values).
    """

    def __init__(self, net: ResNet, inputs: tuple[str, ...], weights: str):
        super().__init__()
        if weights:
            load_torchvision_state(net, weights)
        conv1 = _adapt_first_conv(net.conv1, inputs, pretrained=bool(weights))
        self.stem = nn.Sequential(conv1, net.bn1, net.relu)
        self.pool = nn.MaxPool2d(3, 2, 1, return_indices=True)
        self.layers = nn.ModuleList([net.layer1, net.layer2, net.layer3, net.layer4])
        chans = [conv1.in_channels, conv1.out_channels]
        chans += [self._out_channels(layer) for layer in self.layers]
        self.info = EncoderInfo(tuple(chans[:5]), chans[5], (False, True, False, False, False))

    @staticmethod
    def _out_channels(layer: nn.Sequential) -> int:
        last = layer[-1]
        bn = getattr(last, "bn3", None) or last.bn2
        return bn.num_features

    def forward(self, x: torch.Tensor, with_indices: bool = False) -> EncoderOutput:
        stem = self.stem(x)
        y, pool_idx = self.pool(stem)
        feats = [x, stem]
        for layer in self.layers:
            y = layer(y)
            feats.append(y)
        skips, bottom = feats[:5], feats[5]
        indices: list[torch.Tensor | None] = [None] * 5
        if with_indices:
            indices = [_argmax_indices(s) for s in skips]
            indices[1] = pool_idx
        return EncoderOutput(skips, bottom, indices)


class VGGEncoder(nn.Module):
    """VGG-16 with batch norm (torchvision's layout, :mod:`model.network.backbones`): five conv
    blocks, each ended by a 2x2 max-pool.

    Skips: the output of blocks 1-5 (strides 1-16, before their pool); bottom: the last pool's
    output (stride 32). Every downsampling is a max-pool, so all unpooling indices are real.
    """

    def __init__(self, net: VGG, inputs: tuple[str, ...], weights: str):
        super().__init__()
        if weights:
            load_torchvision_state(net, weights)
        layers = list(net.features)
        layers[0] = _adapt_first_conv(layers[0], inputs, pretrained=bool(weights))
        blocks, current = [], []
        for layer in layers:
            if isinstance(layer, nn.MaxPool2d):
                blocks.append(nn.Sequential(*current))
                current = []
            else:
                current.append(layer)
        self.blocks = nn.ModuleList(blocks)
        chans = [b[-2].num_features for b in blocks]  # each block ends conv, bn, relu
        self.info = EncoderInfo(tuple(chans), chans[-1], (True,) * 5)

    def forward(self, x: torch.Tensor, with_indices: bool = False) -> EncoderOutput:
        skips, indices = [], []
        y = x
        for block in self.blocks:
            y = block(y)
            skips.append(y)
            y, idx = F.max_pool2d(y, 2, 2, return_indices=True)
            indices.append(idx if with_indices else None)
        return EncoderOutput(skips, y, indices)


ENCODERS: Registry[Callable[[tuple[str, ...], str, float], nn.Module]] = Registry(
    "encoder",
    {
        "resnet18": lambda i, w, k: ResNetEncoder(ResNet("resnet18", k), i, w),
        "resnet34": lambda i, w, k: ResNetEncoder(ResNet("resnet34", k), i, w),
        "resnet50": lambda i, w, k: ResNetEncoder(ResNet("resnet50", k), i, w),
        "vgg16": lambda i, w, k: VGGEncoder(VGG(), i, w),
    },
)
