"""The encoders' backbones: ResNet-18/34/50 and VGG-16 with batch norm, without classifiers.

Layouts, parameter names and initialisation are torchvision's (``torchvision.models.resnet``
v1.5, stride in the bottleneck's 3x3 convolution; ``vgg16_bn``), so a torchvision state dict
file loads into them as it is (its classifier entries are skipped). They are written out here
so that the project needs only ``torch``: torchvision's CPU wheels are not on PyPI, and its
CUDA builds pull several GB of CUDA libraries into a CPU-only environment. ResNet stages can
be narrowed by ``width`` (channels rounded to multiples of 8); a pretrained file then no longer
fits, which :func:`load_torchvision_state` reports.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn


def scaled_channels(channels: int, width: float) -> int:
    """``channels * width`` rounded to a multiple of 8, at least 8 (``channels`` at width 1)."""
    if width == 1:
        return channels
    return max(8, int(round(channels * width / 8)) * 8)


def _init_like_torchvision(net: nn.Module) -> None:
    for m in net.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.BatchNorm2d):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)


def _downsample(cin: int, cout: int, stride: int) -> nn.Sequential | None:
    if stride == 1 and cin == cout:
        return None
    return nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with a shortcut (ResNet-18/34)."""

    expansion = 1

    def __init__(self, cin: int, planes: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, planes, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = _downsample(cin, planes, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return self.relu(y + (x if self.downsample is None else self.downsample(x)))


class Bottleneck(nn.Module):
    """1x1 down, 3x3 (strided), 1x1 up to ``4 * planes``, with a shortcut (ResNet-50)."""

    expansion = 4

    def __init__(self, cin: int, planes: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.conv3 = nn.Conv2d(planes, planes * 4, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(planes * 4)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = _downsample(cin, planes * 4, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.relu(self.bn2(self.conv2(y)))
        y = self.bn3(self.conv3(y))
        return self.relu(y + (x if self.downsample is None else self.downsample(x)))


RESNETS = {
    "resnet18": (BasicBlock, (2, 2, 2, 2)),
    "resnet34": (BasicBlock, (3, 4, 6, 3)),
    "resnet50": (Bottleneck, (3, 4, 6, 3)),
}


class ResNet(nn.Module):
    """Stem (7x7 stride-2 convolution, batch norm, ReLU, 3x3 stride-2 max-pool) and four
    stages of 64w, 128w, 256w, 512w channels (x4 for bottlenecks), strides 4, 8, 16, 32.
    ``forward`` is not defined: the encoder calls the parts."""

    def __init__(self, name: str, width: float = 1.0):
        super().__init__()
        if name not in RESNETS:
            raise ValueError(f"unknown ResNet {name!r} (known: {sorted(RESNETS)})")
        block, depths = RESNETS[name]
        planes = [scaled_channels(64 * 2**i, width) for i in range(4)]
        self.conv1 = nn.Conv2d(3, planes[0], 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(planes[0])
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        cin = planes[0]
        for i, (p, n) in enumerate(zip(planes, depths, strict=True)):
            blocks = []
            for j in range(n):
                blocks.append(block(cin, p, 2 if (i > 0 and j == 0) else 1))
                cin = p * block.expansion
            setattr(self, f"layer{i + 1}", nn.Sequential(*blocks))
        _init_like_torchvision(self)


# torchvision's configuration "D" (VGG-16): channels of each 3x3 convolution, "M" a 2x2 pool.
VGG16_CFG = (64, 64, "M", 128, 128, "M", 256, 256, 256, "M") + (512, 512, 512, "M") * 2


class VGG(nn.Module):
    """VGG-16 with batch norm: ``features`` as torchvision's (convolution, batch norm, ReLU;
    five 2x2 max-pools)."""

    def __init__(self):
        super().__init__()
        layers: list[nn.Module] = []
        cin = 3
        for v in VGG16_CFG:
            if v == "M":
                layers.append(nn.MaxPool2d(2, 2))
            else:
                layers += [nn.Conv2d(cin, v, 3, padding=1), nn.BatchNorm2d(v), nn.ReLU(True)]
                cin = v
        self.features = nn.Sequential(*layers)
        _init_like_torchvision(self)


# Entries of torchvision files that these backbones do not have (the classifiers).
CLASSIFIER_PREFIXES = ("fc.", "classifier.")


def load_torchvision_state(net: nn.Module, path: str) -> None:
    """Load a torchvision state dict file into ``net`` (its classifier entries skipped).

    Raises FileNotFoundError (no file) or ValueError (unreadable, or not this backbone)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: encoder weights file not found")
    try:
        state = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as err:
        raise ValueError(f"{p}: not a readable state dict: {err}") from err
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise ValueError(f"{p}: not a state dict (a {type(state).__name__})")
    state = {k: v for k, v in state.items() if not k.startswith(CLASSIFIER_PREFIXES)}
    try:
        net.load_state_dict(state)
    except (RuntimeError, TypeError) as err:
        raise ValueError(
            f"{p}: does not match the torchvision {type(net).__name__}: {err}"
        ) from err
