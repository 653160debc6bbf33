"""The other terms (gradient, smoothness, early feedback, RGB reconstruction) and the total
:func:`completion_loss`."""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F

from model.losses.config import LossConfig
from model.losses.prediction import check_tensor, criterion, masked_mean, prediction_loss


def _diffs(t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Forward differences along x (B, C, H, W-1) and y (B, C, H-1, W)."""
    return t[..., :, 1:] - t[..., :, :-1], t[..., 1:, :] - t[..., :-1, :]


def gradient_loss(cfg: LossConfig, depth: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Mean criterion of (grad depth - grad gt) over horizontal and vertical neighbour pairs
    whose two ground-truth pixels are valid.

    ``depth``, ``gt`` (B, 1, H, W) metres; the gradient is the forward difference, metres per
    pixel. Both directions are pooled into one mean (the criterion's batch statistics too).
    """
    check_tensor("depth", depth, 1, tuple(gt.shape[2:]))
    check_tensor("depth_gt", gt, 1)
    v = gt > 0
    px, py = _diffs(depth)
    gx, gy = _diffs(gt)
    err = torch.cat([(px - gx).flatten(), (py - gy).flatten()])
    valid = torch.cat(
        [(v[..., :, 1:] & v[..., :, :-1]).flatten(), (v[..., 1:, :] & v[..., :-1, :]).flatten()]
    )
    return masked_mean(criterion(cfg, err, valid), valid)


def smoothness_loss(depth: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Mean of the prediction's |d_xx| + |d_yy| (metres: second differences per pixel^2) over
    interior pixels whose 5-point stencil (the pixel and its 4 neighbours) all have ``gt > 0``.

    ``depth``, ``gt`` (B, 1, H, W) metres. In metres like the L1 prediction term, so the ratio
    of the two terms (and the meaning of ``w_smooth``) does not change with the depth unit, as
    the squared form (m^2) did: 0.01 on m^2 was ~0.1 % of the loss. The paper's l_s is this
    plain mean (L1) whatever ``cfg.criterion``.
    """
    check_tensor("depth", depth, 1, tuple(gt.shape[2:]))
    check_tensor("depth_gt", gt, 1)
    c = depth[..., 1:-1, 1:-1]
    dxx = depth[..., 1:-1, :-2] - 2 * c + depth[..., 1:-1, 2:]
    dyy = depth[..., :-2, 1:-1] - 2 * c + depth[..., 2:, 1:-1]
    v = gt > 0
    valid = (
        v[..., 1:-1, 1:-1]
        & v[..., 1:-1, :-2]
        & v[..., 1:-1, 2:]
        & v[..., :-2, 1:-1]
        & v[..., 2:, 1:-1]
    )
    return masked_mean(dxx.abs() + dyy.abs(), valid)


def early_stride(hw: tuple[int, int], coarse_hw: tuple[int, int]) -> int:
    """The smallest power of two s with (ceil(H / s), ceil(W / s)) == ``coarse_hw``."""
    s = 1
    while s <= 2 * max(hw):
        if (-(-hw[0] // s), -(-hw[1] // s)) == tuple(coarse_hw):
            return s
        s *= 2
    raise ValueError(
        f"early output of size {tuple(coarse_hw)} is not (ceil(H/s), ceil(W/s)) of the "
        f"prediction's {tuple(hw)} for any power of two s"
    )


def block_mean_gt(gt: torch.Tensor, s: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Ground truth at stride ``s``: the mean of the valid (> 0) pixels of each s x s block.

    ``gt`` (B, 1, H, W) metres, zero-padded at the bottom and right to a multiple of ``s``.
    Returns the coarse ground truth (B, 1, ceil(H/s), ceil(W/s)) metres (0 where a block has
    no valid pixel) and its validity (bool, same shape).
    """
    b, _, h, w = gt.shape
    hs, ws = -(-h // s), -(-w // s)
    v = (gt > 0).to(gt.dtype)
    pad = (0, ws * s - w, 0, hs * s - h)
    total = F.pad(gt * v, pad).reshape(b, 1, hs, s, ws, s).sum(dim=(3, 5))
    count = F.pad(v, pad).reshape(b, 1, hs, s, ws, s).sum(dim=(3, 5))
    valid = count > 0
    return torch.where(valid, total / count.clamp(min=1), torch.zeros_like(total)), valid


def early_feedback_loss(
    cfg: LossConfig, early: Sequence[torch.Tensor], gt: torch.Tensor
) -> torch.Tensor:
    """Mean over scales of the mean criterion of each coarse prediction against
    :func:`block_mean_gt`, over cells with valid ground truth.

    ``early``: coarse depth predictions, each (B, 1, ceil(H/s), ceil(W/s)) metres for a power
    of two stride s (inferred by :func:`early_stride`); ``gt`` (B, 1, H, W) metres.
    """
    check_tensor("depth_gt", gt, 1)
    if len(early) == 0:
        raise ValueError("early_feedback_loss: no early outputs given")
    terms = []
    for i, e in enumerate(early):
        check_tensor(f"early[{i}]", e, 1)
        if e.shape[0] != gt.shape[0]:
            raise ValueError(f"early[{i}]: batch {e.shape[0]}, ground truth {gt.shape[0]}")
        s = early_stride(tuple(gt.shape[2:]), tuple(e.shape[2:]))
        g, valid = block_mean_gt(gt.to(e.dtype), s)
        terms.append(masked_mean(criterion(cfg, e - g, valid), valid))
    return torch.stack(terms).mean()


def rgb_loss(rgb_pred: torch.Tensor, rgb: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Mean |rgb_pred - rgb| over the 3 channels of pixels with depth ground truth (gt > 0).

    ``rgb_pred``, ``rgb`` (B, 3, H, W) in [0, 1]; ``gt`` (B, 1, H, W) metres. Always L1: the
    criterion's thresholds are in metres.
    """
    check_tensor("depth_gt", gt, 1)
    check_tensor("rgb", rgb, 3, tuple(gt.shape[2:]))
    check_tensor("rgb prediction", rgb_pred, 3, tuple(gt.shape[2:]))
    valid = gt > 0
    return masked_mean((rgb_pred - rgb).abs(), valid)


def completion_loss(
    cfg: LossConfig,
    batch: dict[str, torch.Tensor],
    depth: torch.Tensor,
    early: Sequence[torch.Tensor] = (),
    rgb: torch.Tensor | None = None,
    base: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The configured loss: the weighted total and the unweighted terms by name.

    ``batch``: ``"depth_gt"`` (B, 1, H, W) metres, 0 where there is no ground truth;
    ``"mask"`` (B, 1, H, W), 1 where the measured input depth was valid (needed with
    ``cfg.hole_share`` or ``cfg.hole_weight != 1``); ``"parts"`` (B, 1, H, W), 1 on parts
    (needed when ``cfg.part_weight != 1``); ``"rgb"`` (B, 3, H, W) in [0, 1] (needed when
    ``cfg.w_rgb > 0``); ``"domain_id"`` (B,) int, optional (``cfg.per_domain``).
    ``depth`` (B, 1, H, W) metres: the prediction. ``early``: coarse
    depth predictions (see :func:`early_feedback_loss`), needed when ``cfg.w_early > 0``.
    ``rgb`` (B, 3, H, W): the predicted RGB, needed when ``cfg.w_rgb > 0``. ``base`` (B, 1, H, W)
    metres: the residual's base before the correction (:class:`model.network.net.NetOutput`),
    needed when ``cfg.w_base > 0``. Outputs of terms of weight 0 are not used.

    The terms (keys ``pred``, ``grad``, ``smooth``, ``early``, ``rgb``, ``base``; only those
    with weight > 0) are scalar tensors still attached to the graph. Zero, with a gradient
    path, when no pixel of the batch has ground truth.

    >>> gt = torch.tensor([[[[2.0, 4.0]]]])
    >>> batch = {"depth_gt": gt, "mask": torch.ones_like(gt)}
    >>> total, terms = completion_loss(LossConfig(), batch, torch.ones(1, 1, 1, 2))
    >>> float(total), list(terms)
    (2.0, ['pred'])
    """
    if "depth_gt" not in batch:
        raise ValueError("completion_loss: batch has no 'depth_gt'")
    gt = batch["depth_gt"]
    check_tensor("depth_gt", gt, 1)
    check_tensor("depth", depth, 1, tuple(gt.shape[2:]))
    if cfg.w_early > 0 and len(early) == 0:
        raise ValueError(
            "completion_loss: w_early > 0 but no early outputs were given (pass early=...)"
        )
    if cfg.w_rgb > 0:
        if rgb is None:
            raise ValueError(
                "completion_loss: w_rgb > 0 but no RGB prediction was given (pass rgb=...)"
            )
        if "rgb" not in batch:
            raise ValueError("completion_loss: w_rgb > 0 but batch has no 'rgb'")
    if cfg.w_base > 0:
        if base is None:
            raise ValueError(
                "completion_loss: w_base > 0 but no base was given (pass base=...; a residual "
                "network with a choice of fills has one)"
            )
        check_tensor("base", base, 1, tuple(gt.shape[2:]))
    if (cfg.hole_share is not None or cfg.hole_weight != 1.0) and "mask" not in batch:
        raise ValueError("completion_loss: hole_share or hole_weight needs batch['mask']")
    if cfg.part_weight != 1.0 and "parts" not in batch:
        raise ValueError("completion_loss: part_weight != 1 needs batch['parts']")

    terms: dict[str, torch.Tensor] = {}
    if cfg.w_pred > 0:
        terms["pred"] = prediction_loss(
            cfg, depth, gt, batch.get("mask"), batch.get("parts"), batch.get("domain_id")
        )
    if cfg.w_grad > 0:
        terms["grad"] = gradient_loss(cfg, depth, gt)
    if cfg.w_smooth > 0:
        terms["smooth"] = smoothness_loss(depth, gt)
    if cfg.w_early > 0:
        terms["early"] = early_feedback_loss(cfg, early, gt)
    if cfg.w_rgb > 0:
        assert rgb is not None
        terms["rgb"] = rgb_loss(rgb, batch["rgb"].to(rgb.dtype), gt)
    if cfg.w_base > 0:
        assert base is not None
        terms["base"] = prediction_loss(
            cfg, base, gt, batch.get("mask"), batch.get("parts"), batch.get("domain_id")
        )
    weights = cfg.weights()
    total = sum((weights[k] * v for k, v in terms.items()), start=depth.new_zeros(()))
    return total, terms
