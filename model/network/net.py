""":class:`DepthCompletionNet`: inputs, encoder, decoder, residual output and heads."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import nn

from model.completers import fill_channels
from model.network.config import RGB_MEAN, RGB_STD, SOFTPLUS_BETA, ModelConfig
from model.network.decoder import DecoderLevel
from model.network.encoders import ENCODERS, INPUT_CHANNELS, EncoderInfo


@dataclass
class NetOutput:
    """Everything a forward pass predicts.

    ``depth`` (B, 1, H, W) metres; ``early``: depth at strides 16, 8, 4, 2, each (B, 1,
    ceil(H/s), ceil(W/s)) metres (empty without early feedback); ``rgb`` (B, 3, H, W) in
    [0, 1] or None; ``base`` (B, 1, H, W) metres: what a residual network adds its correction
    to (its fill, a pair's gated or a choice's softmax mix of the fills), None without a
    residual; ``weights`` (B, K, H, W): for a pair or a choice of K fills, each fill's
    per-pixel weight in that base (they sum to 1), None otherwise.
    """

    depth: torch.Tensor
    early: list[torch.Tensor] = field(default_factory=list)
    rgb: torch.Tensor | None = None
    base: torch.Tensor | None = None
    weights: torch.Tensor | None = None


def _zero_head(cin: int, cout: int) -> nn.Conv2d:
    head = nn.Conv2d(cin, cout, 3, padding=1)
    nn.init.zeros_(head.weight)
    nn.init.zeros_(head.bias)
    return head


class DepthCompletionNet(nn.Module):
    """RGB-guided depth completion built from a :class:`ModelConfig`.

    forward(rgb, depth_fill, mask, all_outputs=False):
        rgb: (B, 3, H, W) float in [0, 1].
        depth_fill: (B, K, H, W) float metres, the input depth (filled as ``cfg.fill``; 0 where
            unknown); K = 1, or the fills of a choice ``a|b`` (``a|b|c``) in order.
        mask: (B, 1, H, W) float, 1 where the measured depth was valid.
    Returns the depth (B, 1, H, W) metres, never negative, or a :class:`NetOutput` with
    ``all_outputs``. Any H, W (padded to the encoder's stride 32 internally).
    """

    stride = 32

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        build = ENCODERS.lookup(cfg.encoder)
        self.encoder = build(cfg.encoder_inputs(), cfg.encoder_weights, cfg.width)
        info: EncoderInfo = self.encoder.info
        self.in_channels = sum(INPUT_CHANNELS[i] for i in cfg.encoder_inputs())
        cin = info.bottom_channels
        levels, early = [], []
        for k, cout in zip(range(4, -1, -1), cfg.decoder_widths(), strict=True):
            levels.append(DecoderLevel(cfg.upsampling, cin, info.skip_channels[k], cout, cfg.unet))
            if cfg.early_feedback and k > 0:
                early.append(_zero_head(cout, 1))
            cin = cout
        self.levels = nn.ModuleList(levels)
        self.early_heads = nn.ModuleList(early)
        self.fill_channels = fill_channels(cfg.fill)
        # a choice of K fills: K - 1 more channels, the gate between a pair (tanh) or the
        # logits of all but the first (softmax); zero: their mean
        self.head = _zero_head(cin, self.fill_channels)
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

    def _depth(
        self, raw: torch.Tensor, base: torch.Tensor | None, unit: torch.Tensor | float
    ) -> torch.Tensor:
        out = raw * unit
        if base is not None:
            out = base + out
        return F.softplus(out, beta=SOFTPLUS_BETA, threshold=20.0)

    def input_tensor(
        self, rgb: torch.Tensor, depth_fill: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | float]:
        """The encoder's input (B, C, H, W), channels ``cfg.inputs`` in order (RGB normalised
        with ImageNet statistics, depth centred and in the depth unit, a choice of fills as their
        mean and ``spread``, each fill but the first minus the mean in the depth unit: half
        the difference of a pair), the per-sample centre
        (B, 1, 1, 1) metres (None without ``depth_centre``), and the depth unit in metres: a
        float (``depth_unit_m``), or (B, 1, 1, 1) ``depth_unit_m * centre /
        depth_reference_m`` with a reference depth (the centre clamped to at least 1 cm)."""
        cfg = self.cfg
        centre = None
        unit: torch.Tensor | float = cfg.depth_unit_m
        fills = depth_fill
        if depth_fill.shape[1] > 1:
            depth_fill = fills.mean(dim=1, keepdim=True)
        depth_in = depth_fill / unit
        if cfg.depth_centre:
            known = (depth_fill > 0).to(depth_fill.dtype)
            count = known.sum(dim=(2, 3), keepdim=True).clamp(min=1.0)
            centre = (depth_fill * known).sum(dim=(2, 3), keepdim=True) / count
            if cfg.depth_reference_m > 0:
                unit = cfg.depth_unit_m * centre.clamp(min=0.01) / cfg.depth_reference_m
            depth_in = (depth_fill - centre) / unit * known
        named = {"rgb": (rgb - self.rgb_mean) / self.rgb_std, "depth": depth_in, "mask": mask}
        if "spread" in cfg.inputs:
            if fills.shape[1] == 2:
                named["spread"] = (fills[:, 1:2] - fills[:, 0:1]) / (2 * unit)
            else:
                named["spread"] = (fills[:, 1:] - depth_fill) / unit
        return torch.cat([named[i] for i in cfg.inputs], dim=1), centre, unit

    def forward(
        self,
        rgb: torch.Tensor,
        depth_fill: torch.Tensor,
        mask: torch.Tensor,
        all_outputs: bool = False,
    ) -> torch.Tensor | NetOutput:
        if rgb.ndim != 4 or rgb.shape[1] != 3:
            raise ValueError(f"rgb must be (B, 3, H, W), got {tuple(rgb.shape)}")
        nf = self.fill_channels
        b_hw = (rgb.shape[0], 1, *rgb.shape[2:])
        if depth_fill.shape != (b_hw[0], nf, *b_hw[2:]) or mask.shape != b_hw:
            raise ValueError(
                f"depth_fill must be (B, {nf}, H, W) (fill {self.cfg.fill!r}) and mask "
                f"(B, 1, H, W) like rgb {tuple(rgb.shape)}, got {tuple(depth_fill.shape)} and "
                f"{tuple(mask.shape)}"
            )
        cfg = self.cfg
        h, w = rgb.shape[2:]
        x, centre, unit = self.input_tensor(rgb, depth_fill, mask)
        fills = depth_fill
        if nf > 1:
            depth_fill = fills.mean(dim=1, keepdim=True)
        ph, pw = (-h) % self.stride, (-w) % self.stride
        fill = depth_fill
        if ph or pw:
            x = F.pad(x, (0, pw, 0, ph), mode="replicate")
            fill = F.pad(depth_fill, (0, pw, 0, ph), mode="replicate")
            if rgb.is_contiguous(memory_format=torch.channels_last) and not rgb.is_contiguous():
                # replicate padding returns NCHW: back to the caller's channels-last layout,
                # else the decoder's last skip (this x) is copied into it at full size
                x = x.contiguous(memory_format=torch.channels_last)
        enc = self.encoder(x, with_indices=cfg.upsampling == "unpool")
        y = enc.bottom
        early = []
        heads = iter(self.early_heads)
        for k, level in zip(range(4, -1, -1), self.levels, strict=True):
            y = level(y, enc.skips[k], enc.indices[k])
            if cfg.early_feedback and k > 0 and all_outputs:
                s = 2**k
                base = F.avg_pool2d(fill, s) if cfg.residual else centre
                d = self._depth(next(heads)(y), base, unit)
                early.append(d[:, :, : math.ceil(h / s), : math.ceil(w / s)])
        raw = self.head(y)[:, :, :h, :w]
        base = depth_fill if cfg.residual else centre
        weights = None
        if nf == 2:  # the gate moves the base from the mean toward either fill
            gate = torch.tanh(raw[:, 1:2])
            base = base + gate * (fills[:, 1:2] - fills[:, 0:1]) / 2
            weights = torch.cat([(1 - gate) / 2, (1 + gate) / 2], dim=1)
            raw = raw[:, 0:1]
        elif nf > 2:  # softmax weights over the fills, the first's logit fixed at 0
            logits = torch.cat([torch.zeros_like(raw[:, :1]), raw[:, 1:]], dim=1)
            weights = torch.softmax(logits, dim=1)
            base = (weights * fills).sum(dim=1, keepdim=True)
            raw = raw[:, 0:1]
        depth = self._depth(raw, base, unit)
        if not all_outputs:
            return depth
        rgb_out = None
        if self.rgb_head is not None:
            rgb_out = torch.sigmoid(self.rgb_head(y)[:, :, :h, :w])
        return NetOutput(depth, early, rgb_out, base if cfg.residual else None, weights)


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
