"""The loss config: criterion, weights of the terms, the holes' share of the prediction term."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

CRITERIA = ("l1", "l2", "huber", "berhu", "rhuber")
"""Names accepted by :attr:`LossConfig.criterion`."""

MAD_TO_SIGMA = 1.4826
"""1 / Phi^-1(3/4): the median absolute deviation times this estimates a Gaussian's sigma."""

MIN_BERHU_C_M = 1e-6
"""Floor of berHu's threshold, so that a batch with zero error does not divide by zero."""


@dataclass(frozen=True)
class LossConfig:
    """The training loss: which terms, their weights, and the per-pixel criterion."""

    criterion: str = "l1"
    """Per-pixel penalty of an error, one of ``l1``, ``l2``, ``huber``, ``berhu``, ``rhuber``.
    Applies to the prediction, gradient and early-feedback terms (see :func:`criterion`)."""

    huber_delta_m: float = 0.01
    """Huber threshold in metres: quadratic below, linear above (e.g. 0.002: errors below the
    sensor's millimetre noise are squared, so noise pulls little, larger ones count as L1)."""

    berhu_c: float = 0.2
    """berHu threshold as a fraction of the batch's largest absolute error over valid ground
    truth (Laina et al. 2016 use 1/5)."""

    rhuber_k: float = 1.345
    """RHuber tuning constant: the Huber threshold is this many robust standard deviations
    (1.4826 MAD) of the batch's errors. 1.345 is the usual 95 % efficiency constant."""

    rhuber_min_delta_m: float = 1e-4
    """Floor of RHuber's threshold in metres, for batches whose errors are (nearly) equal."""

    w_pred: float = 1.0
    """Weight of the prediction term: criterion of (prediction - ground truth) per pixel."""

    w_grad: float = 0.0
    """Weight of the gradient term: criterion of the difference between the prediction's and
    the ground truth's forward differences, over neighbour pairs both with ground truth."""

    w_smooth: float = 0.0
    """Weight of the smoothness term: mean of the prediction's |d_xx| + |d_yy| (metres, like the
    prediction term, so the ratio of the two does not depend on the depth unit) over pixels
    whose whole 5-point stencil has ground truth."""

    w_early: float = 0.0
    """Weight of the early-feedback term: criterion of coarse decoder outputs against the
    block mean of valid ground truth, averaged over scales."""

    w_rgb: float = 0.0
    """Weight of the auxiliary RGB reconstruction term: L1 of predicted against input RGB at
    pixels with depth ground truth."""

    w_base: float = 0.0
    """Weight of the base term: the prediction term (same criterion, hole share and part
    weight) of the base the residual is added to, before the correction, for a choice of
    fills (``model.fill`` ``a|b...``): their gated or softmax mix on its own. It teaches the
    choice to pick the fill nearest the truth by itself, not only in combination with the
    correction (needs a residual network with a choice of fills)."""

    hole_share: float | None = 0.5
    """Share in [0, 1] of the prediction term carried by the holes (``batch["mask"] == 0``
    with ground truth); the valid-input pixels carry the rest: ``s * mean_holes + (1 - s) *
    mean_valid``, each mean over its own pixels of the batch, so the share holds whatever the
    fraction of holes. A batch without holes (or without valid-input pixels) uses the other
    mean alone. None = the paper's plain masked mean, weighted by ``hole_weight``."""

    per_domain: bool = True
    """With ``hole_share`` set: take the share within each domain of a batch (the samples'
    ``domain_id``) and weigh each domain's term by its number of samples, so that a source's
    sampling weight is its share of the prediction term. Pooled over the batch instead, the
    domain with the most hole pixels takes the holes' share (a NYUv2 frame sparsified to a
    third holes against a sensor frame's tenth). One domain per batch: no difference."""

    hole_weight: float = 1.0
    """With ``hole_share: null`` only: weight of pixels whose measured depth is missing,
    relative to measured pixels, in the plain masked mean (1 = the paper's)."""

    part_weight: float = 1.0
    """Weight of pixels on a part (``batch["parts"] == 1``: instance id > 0) relative to other
    pixels, within each mean of the prediction term (1 = all alike)."""

    def __post_init__(self) -> None:
        if self.criterion not in CRITERIA:
            raise ValueError(
                f"unknown loss criterion {self.criterion!r}; known: {', '.join(CRITERIA)}"
            )
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("criterion", "per_domain") or (f.name == "hole_share" and value is None):
                continue
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"LossConfig.{f.name} must be finite and >= 0, got {value}")
        for name in ("huber_delta_m", "berhu_c", "rhuber_k", "rhuber_min_delta_m"):
            if getattr(self, name) <= 0:
                raise ValueError(f"LossConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.hole_share is not None:
            if self.hole_share > 1:
                raise ValueError(
                    f"LossConfig.hole_share is a share in [0, 1], got {self.hole_share}"
                )
            if self.hole_weight != 1.0:
                raise ValueError(
                    "LossConfig: hole_weight applies to the plain masked mean only; with "
                    f"hole_share {self.hole_share} set hole_weight to 1 (or hole_share to null)"
                )
        if self.berhu_c > 1:
            raise ValueError(f"LossConfig.berhu_c is a fraction in (0, 1], got {self.berhu_c}")
        if not any(w > 0 for w in self.weights().values()):
            raise ValueError("LossConfig: all term weights are 0, the loss would be constant")

    def weights(self) -> dict[str, float]:
        """The weight of each term by name (``pred``, ``grad``, ``smooth``, ``early``, ``rgb``,
        ``base``)."""
        return {
            "pred": self.w_pred,
            "grad": self.w_grad,
            "smooth": self.w_smooth,
            "early": self.w_early,
            "rgb": self.w_rgb,
            "base": self.w_base,
        }
