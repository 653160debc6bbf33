"""Training losses, each masked by the validity of the ground truth."""

from __future__ import annotations

import torch


def masked_l1(pred: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Mean |pred - gt| over pixels where ``gt > 0``; (B, 1, H, W) metres -> scalar metres.

    Zero (with a gradient path) when no pixel of the batch has ground truth.
    """
    if pred.shape != gt.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and gt {tuple(gt.shape)} differ in shape")
    m = (gt > 0).to(pred.dtype)
    return ((pred - gt).abs() * m).sum() / m.sum().clamp(min=1.0)
