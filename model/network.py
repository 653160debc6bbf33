"""The network family of "Depth Completion with RGB Prior": every modelling choice a switch.

An encoder from a registry (ResNet-18/34/50, VGG-16 with batch norm; torchvision layouts) takes the
chosen inputs (RGB, the input depth, its validity mask); a decoder built from the encoder's
per-stage channels and strides goes back to full resolution, upsampling by max-unpooling
with the encoder's pooling indices, deconvolution, Ma & Karaman's up-projection or bilinear
interpolation, with or without U-Net skips. With ``residual`` the output is a correction of
the filled input depth (the fill is made by the data pipeline, see ``ModelConfig.fill``)::

    d_hat = softplus_b(fill(d_raw) + depth_unit * f(rgb, fill(d_raw), mask))

where ``softplus_b(x) = log(1 + exp(b x)) / b`` with b = 1000 / m keeps the output positive
and trainable everywhere, and equals x exactly (in float32) for x > 2 cm. Output heads are
zero-initialised, so an untrained residual network returns its input fill exactly wherever
the fill has depth; without ``residual`` the head's bias starts at ``init_depth_m``.
Optional heads: early feedback (a depth map at each coarser decoder scale) and an
auxiliary RGB reconstruction.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import nn

from model.backbones import VGG, ResNet, load_torchvision_state, scaled_channels
from model.completers import FILLS

# Sharpness of the softplus that keeps depth positive, 1/m: exact identity above 20/b = 2 cm.
SOFTPLUS_BETA = 1000.0
# Per-channel statistics used to normalise RGB in [0, 1] (ImageNet, as torchvision's weights).
RGB_MEAN = (0.485, 0.456, 0.406)
RGB_STD = (0.229, 0.224, 0.225)

INPUTS = ("rgb", "depth", "mask")
UPSAMPLING = ("unpool", "deconv", "upproj", "bilinear")
INPUT_CHANNELS = {"rgb": 3, "depth": 1, "mask": 1}
NORMS = ("batch", "group")


@dataclass(frozen=True)
class ModelConfig:
    """The network's switches (defaults: the paper's full model)."""

    encoder: str = "resnet18"
    """Encoder name in ``ENCODERS``: resnet18, resnet34, resnet50, vgg16 (with batch norm)."""
    encoder_weights: str = ""
    """Optional local file with the torchvision state dict of the encoder's backbone (e.g.
    ``resnet18-f37072fd.pth``); nothing is downloaded. The first convolution is adapted to
    the inputs: RGB filters copied, depth and mask filters set to the mean RGB filter."""
    inputs: tuple[str, ...] = INPUTS
    """Input channels, in this order: ``rgb`` (3), ``depth`` (the fill, 1), ``mask`` (1)."""
    upsampling: str = "unpool"
    """Decoder upsampling: ``unpool`` (max-unpooling with the encoder's pooling indices),
    ``deconv`` (4x4 transposed convolution), ``upproj`` (Ma & Karaman's up-projection),
    ``bilinear`` (interpolation, then convolutions)."""
    unet: bool = True
    """U-Net skip connections between encoder and decoder stages of the same stride."""
    residual: bool = True
    """Predict a correction over the input depth (True) or the depth itself (False)."""
    fill: str = "nearest"
    """How the measured depth's holes are filled before the network (``FILLS``): ``none``
    keeps them 0; the others are the classical completers of :mod:`model.completers`."""
    early_feedback: bool = False
    """Depth heads at each coarser decoder scale (stride 16, 8, 4, 2), for a multi-scale loss;
    only the early-feedback loss trains them, so a training config with them needs
    ``loss.w_early > 0`` (the paper's full model, ``configs/train/ours.yaml``: 0.5)."""
    rgb_head: bool = False
    """Auxiliary head reconstructing the input RGB (multi-task learning); needs
    ``loss.w_rgb > 0`` in a training config."""
    norm: str = "batch"
    """Normalisation layers: ``batch`` (as torchvision; SyncBatchNorm under multi-GPU DDP) or
    ``group`` (GroupNorm, per sample: small batches, and DDP on CPU equal to one process)."""
    depth_unit_m: float = 0.01
    """Depth (input and predicted correction) is divided by this before the network, metres:
    0.01 = the network sees and predicts centimetres."""
    depth_centre: bool = True
    """Centre the input depth per sample: subtract the mean of its valid (> 0) pixels before
    scaling by ``depth_unit_m``, so the network sees shape, not distance; holes of an unfilled
    input (``fill: none``) stay 0. A direct (non-residual) prediction is then made relative to
    that mean too."""
    width: float = 1.0
    """Channel multiplier of the encoder (ResNets: the stem and the four stages, each rounded to
    a multiple of 8) and of ``decoder_channels``; compute falls about as its square. Pretrained
    ``encoder_weights`` need 1."""
    init_depth_m: float = 1.0
    """Without ``residual``: the depth an untrained network predicts everywhere, metres (the
    working range; a head starting at 0 m would spend its first thousands of steps there)."""
    decoder_channels: tuple[int, ...] = (256, 128, 64, 64, 32)
    """Output channels of the decoder levels, coarsest (stride 16) to finest (stride 1)."""

    def __post_init__(self):
        if self.encoder not in ENCODERS:
            raise ValueError(f"unknown encoder {self.encoder!r} (known: {sorted(ENCODERS)})")
        bad = [i for i in self.inputs if i not in INPUTS]
        if bad or not self.inputs or len(set(self.inputs)) != len(self.inputs):
            raise ValueError(f"inputs must be distinct names from {INPUTS}, got {self.inputs}")
        if self.upsampling not in UPSAMPLING:
            raise ValueError(f"unknown upsampling {self.upsampling!r} (known: {UPSAMPLING})")
        if self.norm not in NORMS:
            raise ValueError(f"unknown norm {self.norm!r} (known: {NORMS})")
        if self.fill not in FILLS:
            raise ValueError(f"unknown fill {self.fill!r} (known: {FILLS})")
        if len(self.decoder_channels) != 5:
            raise ValueError(
                f"decoder_channels needs 5 entries (strides 16 to 1), got {self.decoder_channels}"
            )
        if self.depth_unit_m <= 0:
            raise ValueError(f"depth_unit_m must be > 0, got {self.depth_unit_m}")
        if not 0 < self.width <= 4:
            raise ValueError(f"width must be in (0, 4], got {self.width}")
        if self.width != 1 and self.encoder_weights:
            raise ValueError(
                f"encoder_weights {self.encoder_weights!r} are for the full-width encoder; "
                f"width {self.width} needs 1 (or no pretrained weights)"
            )
        if self.width != 1 and self.encoder == "vgg16":
            raise ValueError("width != 1 is implemented for the ResNet encoders only")

    def decoder_widths(self) -> tuple[int, ...]:
        """``decoder_channels`` times ``width``, each rounded to a multiple of 8 (at least 8)."""
        return tuple(scaled_channels(c, self.width) for c in self.decoder_channels)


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
    """A ResNet (torchvision's layout, :mod:`model.backbones`) as a feature extractor.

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
    """VGG-16 with batch norm (torchvision's layout, :mod:`model.backbones`): five conv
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


ENCODERS: dict[str, Callable[[tuple[str, ...], str, float], nn.Module]] = {
    "resnet18": lambda i, w, k: ResNetEncoder(ResNet("resnet18", k), i, w),
    "resnet34": lambda i, w, k: ResNetEncoder(ResNet("resnet34", k), i, w),
    "resnet50": lambda i, w, k: ResNetEncoder(ResNet("resnet50", k), i, w),
    "vgg16": lambda i, w, k: VGGEncoder(VGG(), i, w),
}


# Ma & Karaman (ICRA 2018), "Sparse-to-Dense": ResNet encoder, up-projection decoder without
# skips, RGB + raw sparse depth in, depth out. Their decoder has 4 up-projections and a final
# bilinear x2; ours has 5 up-projections to full resolution, channels halving as theirs.
MA_KARAMAN = ModelConfig(
    inputs=("rgb", "depth"),
    upsampling="upproj",
    unet=False,
    residual=False,
    fill="none",
    early_feedback=False,
    depth_unit_m=1.0,
    depth_centre=False,
    decoder_channels=(256, 128, 64, 32, 16),
)
PRESETS = {"ours": ModelConfig(), "ma_karaman": MA_KARAMAN}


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


@dataclass
class NetOutput:
    """Everything a forward pass predicts.

    ``depth`` (B, 1, H, W) metres; ``early``: depth at strides 16, 8, 4, 2, each (B, 1,
    ceil(H/s), ceil(W/s)) metres (empty without early feedback); ``rgb`` (B, 3, H, W) in
    [0, 1] or None.
    """

    depth: torch.Tensor
    early: list[torch.Tensor] = field(default_factory=list)
    rgb: torch.Tensor | None = None


def _zero_head(cin: int, cout: int) -> nn.Conv2d:
    head = nn.Conv2d(cin, cout, 3, padding=1)
    nn.init.zeros_(head.weight)
    nn.init.zeros_(head.bias)
    return head


class DepthCompletionNet(nn.Module):
    """RGB-guided depth completion built from a :class:`ModelConfig`.

    forward(rgb, depth_fill, mask, all_outputs=False):
        rgb: (B, 3, H, W) float in [0, 1].
        depth_fill: (B, 1, H, W) float metres, the input depth (filled as ``cfg.fill``; 0 where
            unknown).
        mask: (B, 1, H, W) float, 1 where the measured depth was valid.
    Returns the depth (B, 1, H, W) metres, never negative, or a :class:`NetOutput` with
    ``all_outputs``. Any H, W (padded to the encoder's stride 32 internally).
    """

    stride = 32

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = ENCODERS[cfg.encoder](tuple(cfg.inputs), cfg.encoder_weights, cfg.width)
        info: EncoderInfo = self.encoder.info
        self.in_channels = sum(INPUT_CHANNELS[i] for i in cfg.inputs)
        cin = info.bottom_channels
        levels, early = [], []
        for k, cout in zip(range(4, -1, -1), cfg.decoder_widths(), strict=True):
            levels.append(DecoderLevel(cfg.upsampling, cin, info.skip_channels[k], cout, cfg.unet))
            if cfg.early_feedback and k > 0:
                early.append(_zero_head(cout, 1))
            cin = cout
        self.levels = nn.ModuleList(levels)
        self.early_heads = nn.ModuleList(early)
        self.head = _zero_head(cin, 1)
        if not cfg.residual and not cfg.depth_centre:
            with torch.no_grad():
                self.head.bias.fill_(cfg.init_depth_m / cfg.depth_unit_m)
                for head in self.early_heads:
                    head.bias.fill_(cfg.init_depth_m / cfg.depth_unit_m)
        self.rgb_head = nn.Conv2d(cin, 3, 3, padding=1) if cfg.rgb_head else None
        self.register_buffer("rgb_mean", torch.tensor(RGB_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("rgb_std", torch.tensor(RGB_STD).view(1, 3, 1, 1), persistent=False)
        if cfg.norm == "group":
            batch_to_group_norm(self)

    def _depth(self, raw: torch.Tensor, base: torch.Tensor | None) -> torch.Tensor:
        out = raw * self.cfg.depth_unit_m
        if base is not None:
            out = base + out
        return F.softplus(out, beta=SOFTPLUS_BETA, threshold=20.0)

    def input_tensor(
        self, rgb: torch.Tensor, depth_fill: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The encoder's input (B, C, H, W), channels ``cfg.inputs`` in order (RGB normalised
        with ImageNet statistics, depth centred and in ``depth_unit_m``), and the per-sample
        centre (B, 1, 1, 1) metres (None without ``depth_centre``)."""
        cfg = self.cfg
        centre = None
        depth_in = depth_fill / cfg.depth_unit_m
        if cfg.depth_centre:
            known = (depth_fill > 0).to(depth_fill.dtype)
            count = known.sum(dim=(2, 3), keepdim=True).clamp(min=1.0)
            centre = (depth_fill * known).sum(dim=(2, 3), keepdim=True) / count
            depth_in = (depth_fill - centre) / cfg.depth_unit_m * known
        named = {"rgb": (rgb - self.rgb_mean) / self.rgb_std, "depth": depth_in, "mask": mask}
        return torch.cat([named[i] for i in cfg.inputs], dim=1), centre

    def forward(
        self,
        rgb: torch.Tensor,
        depth_fill: torch.Tensor,
        mask: torch.Tensor,
        all_outputs: bool = False,
    ) -> torch.Tensor | NetOutput:
        if rgb.ndim != 4 or rgb.shape[1] != 3:
            raise ValueError(f"rgb must be (B, 3, H, W), got {tuple(rgb.shape)}")
        if depth_fill.shape != (rgb.shape[0], 1, *rgb.shape[2:]) or mask.shape != depth_fill.shape:
            raise ValueError(
                f"depth_fill and mask must be (B, 1, H, W) like rgb, got "
                f"{tuple(depth_fill.shape)} and {tuple(mask.shape)}"
            )
        cfg = self.cfg
        h, w = rgb.shape[2:]
        x, centre = self.input_tensor(rgb, depth_fill, mask)
        ph, pw = (-h) % self.stride, (-w) % self.stride
        fill = depth_fill
        if ph or pw:
            x = F.pad(x, (0, pw, 0, ph), mode="replicate")
            fill = F.pad(depth_fill, (0, pw, 0, ph), mode="replicate")
        enc = self.encoder(x, with_indices=cfg.upsampling == "unpool")
        y = enc.bottom
        early = []
        heads = iter(self.early_heads)
        for k, level in zip(range(4, -1, -1), self.levels, strict=True):
            y = level(y, enc.skips[k], enc.indices[k])
            if cfg.early_feedback and k > 0 and all_outputs:
                s = 2**k
                base = F.avg_pool2d(fill, s) if cfg.residual else centre
                d = self._depth(next(heads)(y), base)
                early.append(d[:, :, : math.ceil(h / s), : math.ceil(w / s)])
        depth = self._depth(self.head(y)[:, :, :h, :w], depth_fill if cfg.residual else centre)
        if not all_outputs:
            return depth
        rgb_out = None
        if self.rgb_head is not None:
            rgb_out = torch.sigmoid(self.rgb_head(y)[:, :, :h, :w])
        return NetOutput(depth, early, rgb_out)


def batch_to_group_norm(module: nn.Module) -> nn.Module:
    """Replace every BatchNorm2d of ``module`` in place by a GroupNorm over up to 32 groups,
    keeping its affine weight and bias (e.g. from pretrained weights)."""
    for name, child in module.named_children():
        if isinstance(child, nn.BatchNorm2d):
            c = child.num_features
            gn = nn.GroupNorm(math.gcd(32, c), c, eps=child.eps)
            with torch.no_grad():
                gn.weight.copy_(child.weight)
                gn.bias.copy_(child.bias)
            setattr(module, name, gn)
        else:
            batch_to_group_norm(child)
    return module


def count_parameters(net: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in net.parameters() if p.requires_grad)
