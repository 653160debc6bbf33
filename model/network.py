"""The masked residual U-Net of "Depth Completion with RGB Prior" (first version).

A torchvision ResNet encoder takes RGB + filled depth + validity mask (5 channels); a U-Net
decoder built from the encoder's per-stage channels and strides predicts a correction that
is added to the filled input::

    d_hat = max(0, fill(d_raw) + depth_unit * f(rgb, fill(d_raw), mask))

The output head is zero-initialised, so an untrained network returns the filled input
exactly and training starts from the classical fill.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.nn.functional as F
import torchvision
from torch import nn

# Per-channel statistics used to normalise RGB in [0, 1] (ImageNet, as torchvision's ResNets).
RGB_MEAN = (0.485, 0.456, 0.406)
RGB_STD = (0.229, 0.224, 0.225)


@dataclass(frozen=True)
class ModelConfig:
    """The network's switches."""

    encoder: str = "resnet18"
    """Encoder name in ``ENCODERS``."""
    unet: bool = True
    """U-Net skip connections between encoder and decoder stages of the same stride."""
    residual: bool = True
    """Predict a correction over the filled input (True) or the depth itself (False)."""
    use_mask: bool = True
    """Give the network the binary validity mask of the measured depth as a channel."""
    depth_unit_m: float = 1.0
    """Depth (input and predicted correction) is divided by this before the network, metres."""
    decoder_channels: tuple[int, ...] = (256, 128, 64, 64, 32)
    """Output channels of the decoder blocks, coarsest first (one per encoder stage)."""


@dataclass(frozen=True)
class EncoderInfo:
    """Per-stage metadata of an encoder, finest first: channels and stride (as in timm)."""

    channels: tuple[int, ...]
    strides: tuple[int, ...]


class ResNetEncoder(nn.Module):
    """A torchvision ResNet as a feature extractor with ``in_channels`` inputs.

    Returns the features after conv1 (stride 2) and after each of layer1-4 (4, 8, 16, 32).
    """

    def __init__(self, builder: Callable[..., torchvision.models.ResNet], in_channels: int):
        super().__init__()
        net = builder(weights=None)
        conv1 = nn.Conv2d(in_channels, 64, kernel_size=7, stride=2, padding=3, bias=False)
        nn.init.kaiming_normal_(conv1.weight, mode="fan_out", nonlinearity="relu")
        self.stem = nn.Sequential(conv1, net.bn1, net.relu)
        self.pool = net.maxpool
        self.layers = nn.ModuleList([net.layer1, net.layer2, net.layer3, net.layer4])
        chans = [64] + [self._out_channels(layer) for layer in self.layers]
        self.info = EncoderInfo(tuple(chans), (2, 4, 8, 16, 32))

    @staticmethod
    def _out_channels(layer: nn.Sequential) -> int:
        last = layer[-1]
        bn = getattr(last, "bn3", None) or last.bn2
        return bn.num_features

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        feats = [self.stem(x)]
        y = self.pool(feats[0])
        for layer in self.layers:
            y = layer(y)
            feats.append(y)
        return feats


ENCODERS: dict[str, Callable[[int], nn.Module]] = {
    "resnet18": lambda c: ResNetEncoder(torchvision.models.resnet18, c),
    "resnet34": lambda c: ResNetEncoder(torchvision.models.resnet34, c),
    "resnet50": lambda c: ResNetEncoder(torchvision.models.resnet50, c),
}


def _block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class DepthCompletionNet(nn.Module):
    """RGB-guided depth completion.

    forward(rgb, depth_fill, mask):
        rgb: (B, 3, H, W) float in [0, 1].
        depth_fill: (B, 1, H, W) float metres, the filled measured depth (0 where unknown).
        mask: (B, 1, H, W) float, 1 where the measured depth was valid.
    Returns (B, 1, H, W) float metres, never negative. Any H, W (padded to the encoder's
    stride internally).
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        if cfg.encoder not in ENCODERS:
            raise ValueError(f"unknown encoder {cfg.encoder!r} (known: {sorted(ENCODERS)})")
        self.cfg = cfg
        self.in_channels = 3 + 1 + (1 if cfg.use_mask else 0)
        self.encoder = ENCODERS[cfg.encoder](self.in_channels)
        info: EncoderInfo = self.encoder.info
        if len(cfg.decoder_channels) != len(info.channels):
            raise ValueError(
                f"decoder_channels needs {len(info.channels)} entries for {cfg.encoder}, "
                f"got {len(cfg.decoder_channels)}"
            )
        self.stride = info.strides[-1]
        # Decoder: from the coarsest stage up to stride 1, one block per finer resolution.
        skips = list(info.channels[:-1])[::-1] + [self.in_channels]  # stride 16, 8, 4, 2, 1
        cin = info.channels[-1]
        blocks = []
        for cout, skip in zip(cfg.decoder_channels, skips, strict=True):
            blocks.append(_block(cin + (skip if cfg.unet else 0), cout))
            cin = cout
        self.blocks = nn.ModuleList(blocks)
        self.head = nn.Conv2d(cin, 1, 3, padding=1)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)
        self.register_buffer("rgb_mean", torch.tensor(RGB_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("rgb_std", torch.tensor(RGB_STD).view(1, 3, 1, 1), persistent=False)

    def forward(
        self, rgb: torch.Tensor, depth_fill: torch.Tensor, mask: torch.Tensor
    ) -> torch.Tensor:
        if rgb.ndim != 4 or rgb.shape[1] != 3:
            raise ValueError(f"rgb must be (B, 3, H, W), got {tuple(rgb.shape)}")
        if depth_fill.shape != (rgb.shape[0], 1, *rgb.shape[2:]) or mask.shape != depth_fill.shape:
            raise ValueError(
                f"depth_fill and mask must be (B, 1, H, W) like rgb, got "
                f"{tuple(depth_fill.shape)} and {tuple(mask.shape)}"
            )
        h, w = rgb.shape[2:]
        unit = self.cfg.depth_unit_m
        parts = [(rgb - self.rgb_mean) / self.rgb_std, depth_fill / unit]
        if self.cfg.use_mask:
            parts.append(mask)
        x = torch.cat(parts, dim=1)
        ph, pw = (-h) % self.stride, (-w) % self.stride
        if ph or pw:
            x = F.pad(x, (0, pw, 0, ph), mode="replicate")
        feats = self.encoder(x)
        skips = feats[:-1][::-1] + [x]
        y = feats[-1]
        for block, skip in zip(self.blocks, skips, strict=True):
            y = F.interpolate(y, size=skip.shape[2:], mode="bilinear", align_corners=False)
            if self.cfg.unet:
                y = torch.cat([y, skip], dim=1)
            y = block(y)
        out = self.head(y)[:, :, :h, :w] * unit
        if self.cfg.residual:
            out = depth_fill + out
        return torch.clamp(out, min=0.0)
