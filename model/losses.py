"""Training losses, each masked by the validity of the ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class LossConfig:
    """The training loss: masked L1 over valid ground truth."""

    hole_weight: float = 1.0
    """Weight of pixels whose measured depth is missing, relative to measured pixels (1 = the
    paper's plain masked L1)."""


def masked_l1(
    pred: torch.Tensor, gt: torch.Tensor, weight: torch.Tensor | None = None
) -> torch.Tensor:
    """Weighted mean |pred - gt| over pixels where ``gt > 0``; (B, 1, H, W) metres -> metres.

    ``weight`` (B, 1, H, W), default 1. Zero (with a gradient path) when no pixel of the
    batch has ground truth.
    """
    if pred.shape != gt.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and gt {tuple(gt.shape)} differ in shape")
    m = (gt > 0).to(pred.dtype)
    if weight is not None:
        m = m * weight
    return ((pred - gt).abs() * m).sum() / m.sum().clamp(min=1e-12 if weight is not None else 1.0)


def completion_loss(
    cfg: LossConfig, pred: torch.Tensor, batch: dict[str, torch.Tensor]
) -> torch.Tensor:
    """The configured loss of a prediction (B, 1, H, W) metres against ``batch["depth_gt"]``."""
    weight = None
    if cfg.hole_weight != 1.0:
        weight = 1.0 + (cfg.hole_weight - 1.0) * (1.0 - batch["mask"])
    return masked_l1(pred, batch["depth_gt"], weight)
