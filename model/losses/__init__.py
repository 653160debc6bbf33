"""Training losses, each with its weight, each masked by the validity of the ground truth.

The objective of the paper ("Training", "Objective Function")::

    L = w_pred l_p(d^, d) + w_grad l_g(grad d^, grad d) + w_smooth l_s(Lap d^)
        + w_early l_e(d^_early, d) + w_rgb l_rgb(I^, I)

Ground truth depth is valid where ``gt > 0``; every term ignores, and passes exactly zero
gradient to, predictions where it has no valid ground truth. Depth tensors are (B, 1, H, W)
in metres, RGB tensors (B, 3, H, W) in [0, 1].

Where the learning signal goes: holes (valid ground truth where the measured input is
missing) are 3-7 % of the pixels, and on the valid pixels the input is already within the
sensor's noise, so a plain mean spends most of its gradient where nothing can be learned.
By default (``hole_share`` 0.5) the prediction term is the mean over the holes plus the mean
over the valid-input pixels, weighted 0.5 each, whatever their pixel counts; ``part_weight``
weighs pixels on parts (``batch["parts"]``) within each mean.

Modules: :mod:`~model.losses.config`, :mod:`~model.losses.prediction` (criteria, masked
means), :mod:`~model.losses.terms` (the other terms, the total).
"""

from model.losses.config import CRITERIA, LossConfig
from model.losses.prediction import criterion, masked_l1, masked_mean, prediction_loss
from model.losses.terms import (
    block_mean_gt,
    completion_loss,
    early_feedback_loss,
    early_stride,
    gradient_loss,
    rgb_loss,
    smoothness_loss,
)

__all__ = [
    "CRITERIA",
    "LossConfig",
    "block_mean_gt",
    "completion_loss",
    "criterion",
    "early_feedback_loss",
    "early_stride",
    "gradient_loss",
    "masked_l1",
    "masked_mean",
    "prediction_loss",
    "rgb_loss",
    "smoothness_loss",
]
