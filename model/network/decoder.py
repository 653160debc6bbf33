"""Decoder levels: upsampling (max-unpooling, deconvolution, Ma & Karaman's up-projection,
bilinear) and the optional U-Net skip."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def _conv_bn_relu(cin: int, cout: int, k: int = 3) -> list[nn.Module]:
    return [nn.Conv2d(cin, cout, k, padding=k // 2, bias=False), nn.BatchNorm2d(cout), nn.ReLU()]


def _block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(*_conv_bn_relu(cin, cout), *_conv_bn_relu(cout, cout))


class ZeroInsert(nn.Module):
    """Ma & Karaman's "unpool": each value to the top-left of a 2x2 cell, zeros elsewhere.

    A depthwise transposed convolution with a fixed kernel [[1, 0], [0, 0]] (exportable).
    """

    def __init__(self, channels: int):
        super().__init__()
        w = torch.zeros(channels, 1, 2, 2)
        w[:, :, 0, 0] = 1.0
        self.register_buffer("weight", w, persistent=False)
        self.channels = channels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.conv_transpose2d(x, self.weight, stride=2, groups=self.channels)


class UpProjection(nn.Module):
    """Ma & Karaman's up-projection (after Laina et al.): zero-insertion x2, then
    relu(conv5-bn-relu-conv3-bn + conv5-bn)."""

    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.unpool = ZeroInsert(cin)
        self.branch1 = nn.Sequential(
            *_conv_bn_relu(cin, cout, 5),
            nn.Conv2d(cout, cout, 3, padding=1, bias=False),
            nn.BatchNorm2d(cout),
        )
        self.branch2 = nn.Sequential(
            nn.Conv2d(cin, cout, 5, padding=2, bias=False), nn.BatchNorm2d(cout)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.unpool(x)
        return F.relu(self.branch1(x) + self.branch2(x))


class DecoderLevel(nn.Module):
    """One decoder level: upsample x2 (``mode``), concatenate the skip (U-Net), convolve.

    forward(y (B, cin, h, w), skip (B, cskip, 2h, 2w), indices) -> (B, cout, 2h, 2w).
    """

    def __init__(self, mode: str, cin: int, cskip: int, cout: int, unet: bool):
        super().__init__()
        self.mode, self.unet = mode, unet
        if mode == "bilinear":
            self.up, cup = nn.Identity(), cin
        elif mode == "deconv":
            self.up = nn.Sequential(
                nn.ConvTranspose2d(cin, cout, 4, stride=2, padding=1, bias=False),
                nn.BatchNorm2d(cout),
                nn.ReLU(),
            )
            cup = cout
        elif mode == "unpool":
            # to the channels of the encoder feature whose pooling indices are used
            self.up, cup = nn.Sequential(*_conv_bn_relu(cin, cskip)), cskip
        else:
            self.up, cup = UpProjection(cin, cout), cout
        cpost = cup + (cskip if unet else 0)
        self.post = nn.Identity() if (mode == "upproj" and not unet) else _block(cpost, cout)

    def forward(
        self, y: torch.Tensor, skip: torch.Tensor, indices: torch.Tensor | None
    ) -> torch.Tensor:
        size = skip.shape[-2:]
        if self.mode == "bilinear":
            y = F.interpolate(y, size=size, mode="bilinear", align_corners=False)
        elif self.mode == "unpool":
            y = F.max_unpool2d(self.up(y), indices, kernel_size=2, stride=2, output_size=size)
        else:
            y = self.up(y)
        if self.unet:
            y = torch.cat([y, skip], dim=1)
        return self.post(y)
