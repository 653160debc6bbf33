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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import torch
import torch.nn.functional as F

CRITERIA = ("l1", "l2", "huber", "berhu", "rhuber")
"""Names accepted by :attr:`LossConfig.criterion`."""

_MAD_TO_SIGMA = 1.4826
"""1 / Phi^-1(3/4): the median absolute deviation times this estimates a Gaussian's sigma."""

_MIN_BERHU_C_M = 1e-6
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

    hole_share: float | None = 0.5
    """Share in [0, 1] of the prediction term carried by the holes (``batch["mask"] == 0``
    with ground truth); the valid-input pixels carry the rest: ``s * mean_holes + (1 - s) *
    mean_valid``, each mean over its own pixels of the batch, so the share holds whatever the
    fraction of holes. A batch without holes (or without valid-input pixels) uses the other
    mean alone. None = the paper's plain masked mean, weighted by ``hole_weight``."""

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
            if f.name == "criterion" or (f.name == "hole_share" and value is None):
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
        """The weight of each term by name (``pred``, ``grad``, ``smooth``, ``early``, ``rgb``)."""
        return {
            "pred": self.w_pred,
            "grad": self.w_grad,
            "smooth": self.w_smooth,
            "early": self.w_early,
            "rgb": self.w_rgb,
        }


def _huber(a: torch.Tensor, delta: torch.Tensor | float) -> torch.Tensor:
    """Huber of absolute errors ``a`` scaled by 1/delta: a^2/(2 delta) below delta, a - delta/2
    above, so that it has L1's units and slope (``torch.nn.functional.smooth_l1_loss``)."""
    return torch.where(a <= delta, a * a / (2 * delta), a - delta / 2)


def criterion(
    cfg: LossConfig, err: torch.Tensor, valid: torch.Tensor | None = None
) -> torch.Tensor:
    """The per-element penalty ``cfg.criterion`` of errors ``err`` (any shape, metres).

    ``valid`` (bool, broadcastable to ``err``; default all) marks the elements that count:
    the batch statistics of ``berhu`` and ``rhuber`` are taken over them only, and the
    result is 0, with zero gradient, elsewhere. With ``a = |err|``:

    - ``l1``: a (m).
    - ``l2``: a^2 (m^2).
    - ``huber``: a^2 / (2 delta) if a <= delta else a - delta / 2 (m), delta =
      ``huber_delta_m``; this is the classic Huber divided by delta, with L1's units.
    - ``berhu`` (reverse Huber, Laina et al., 3DV 2016, eq. 1): a if a <= c else
      (a^2 + c^2) / (2 c) (m), c = ``berhu_c`` * max over the valid errors of the batch.
    - ``rhuber``: the ``huber`` form with an adaptive threshold delta = max(``rhuber_k`` *
      1.4826 * MAD, ``rhuber_min_delta_m``), MAD = median(|err - median(err)|) over the
      valid errors of the batch (lower median for an even count).

    The thresholds c and delta are batch statistics treated as constants (no gradient flows
    through them).

    NOTE ``rhuber``: the definition of RHuber in Irie, Kawanishi, Kashino, "Robust learning
    for deep monocular depth estimation", ICIP 2019 (the paper's reference) could not be
    found; this is the closest documented robust Huber, Huber's M-estimator with its
    threshold set from a MAD scale estimate (Huber 1981, "Robust Statistics"; MATLAB
    ``robustfit``'s ``huber`` weight with tuning constant 1.345), made a loss on one batch.
    """
    if valid is None:
        valid = torch.ones_like(err, dtype=torch.bool)
    valid = torch.broadcast_to(valid, err.shape)
    e = torch.where(valid, err, torch.zeros_like(err))
    a = e.abs()
    if cfg.criterion == "l1":
        out = a
    elif cfg.criterion == "l2":
        out = a * a
    elif cfg.criterion == "huber":
        out = _huber(a, cfg.huber_delta_m)
    elif cfg.criterion == "berhu":
        c = (cfg.berhu_c * a.detach().amax()).clamp(min=_MIN_BERHU_C_M)
        out = torch.where(a <= c, a, (a * a + c * c) / (2 * c))
    elif cfg.criterion == "rhuber":
        d = torch.where(valid, e.detach(), torch.full_like(e, math.nan))
        mad = torch.nanmedian((d - torch.nanmedian(d)).abs())
        delta = torch.nan_to_num(cfg.rhuber_k * _MAD_TO_SIGMA * mad, nan=0.0)
        out = _huber(a, delta.clamp(min=cfg.rhuber_min_delta_m))
    else:  # unreachable: LossConfig validates the name
        raise ValueError(f"unknown loss criterion {cfg.criterion!r}; known: {CRITERIA}")
    return torch.where(valid, out, torch.zeros_like(out))


def masked_mean(
    values: torch.Tensor, valid: torch.Tensor, weight: torch.Tensor | None = None
) -> torch.Tensor:
    """Weighted mean of ``values`` over the elements where ``valid``; a scalar.

    ``valid`` (bool) and ``weight`` (default 1) broadcast to ``values``. Elements outside
    ``valid`` get exactly zero gradient, even if their value is not finite. Zero (with a
    gradient path) when no element is valid.
    """
    w = torch.broadcast_to(valid, values.shape).to(values.dtype)
    if weight is not None:
        w = w * weight
    num = torch.where(w > 0, values * w, torch.zeros_like(values)).sum()
    den = w.sum()
    return num / torch.where(den > 0, den, torch.ones_like(den))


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


def _check(name: str, t: torch.Tensor, channels: int, hw: tuple[int, ...] | None = None) -> None:
    """Raise unless ``t`` is (B, channels, H, W), with (H, W) == ``hw`` when given."""
    if t.ndim != 4 or t.shape[1] != channels or (hw is not None and tuple(t.shape[2:]) != hw):
        want = f"(B, {channels}, {hw[0]}, {hw[1]})" if hw else f"(B, {channels}, H, W)"
        raise ValueError(f"{name}: expected shape {want}, got {tuple(t.shape)}")


def prediction_loss(
    cfg: LossConfig,
    depth: torch.Tensor,
    gt: torch.Tensor,
    mask: torch.Tensor | None = None,
    parts: torch.Tensor | None = None,
) -> torch.Tensor:
    """The criterion of ``depth - gt`` over pixels with ``gt > 0``, as :class:`LossConfig`
    says: with ``hole_share`` s, ``s * mean_holes + (1 - s) * mean_valid``; else the plain mean,
    holes weighted ``hole_weight``.

    ``depth``, ``gt`` (B, 1, H, W) metres; ``mask`` (B, 1, H, W), 1 where the measured input
    depth was valid (needed unless ``hole_share`` is None and ``hole_weight`` is 1); ``parts``
    (B, 1, H, W), 1 on parts (needed when ``part_weight != 1``). E.g. L1, pred [1, 1], gt
    [2, 4], mask [1, 0]: hole_share 0.5 gives 0.5 * 3 + 0.5 * 1 = 2; hole_share None with
    hole_weight 3 gives (1 * 1 + 3 * 3) / (1 + 3) = 2.5.
    """
    _check("depth", depth, 1, tuple(gt.shape[2:]))
    _check("depth_gt", gt, 1)
    valid = gt > 0
    if mask is not None:
        _check("mask", mask, 1, tuple(gt.shape[2:]))
    weight = None
    if cfg.part_weight != 1.0:
        if parts is None:
            raise ValueError("prediction_loss: part_weight != 1 needs the parts mask")
        _check("parts", parts, 1, tuple(gt.shape[2:]))
        weight = 1.0 + (cfg.part_weight - 1.0) * parts.to(depth.dtype)
    per_pixel = criterion(cfg, depth - gt, valid)
    if cfg.hole_share is None:
        if cfg.hole_weight != 1.0:
            if mask is None:
                raise ValueError("prediction_loss: hole_weight != 1 needs the measured-depth mask")
            hw = 1.0 + (cfg.hole_weight - 1.0) * (1.0 - mask.to(depth.dtype))
            weight = hw if weight is None else weight * hw
        return masked_mean(per_pixel, valid, weight)
    if mask is None:
        raise ValueError("prediction_loss: hole_share needs the measured-depth mask")
    hole = valid & (mask <= 0)
    measured = valid & (mask > 0)
    # The share, or 1 / 0 when the batch has only holes / only measured pixels (no host sync).
    has_hole, has_measured = hole.any(), measured.any()
    s = torch.where(
        has_hole & has_measured,
        torch.tensor(cfg.hole_share, dtype=depth.dtype, device=depth.device),
        has_hole.to(depth.dtype),
    )
    return s * masked_mean(per_pixel, hole, weight) + (1 - s) * masked_mean(
        per_pixel, measured, weight
    )


def _diffs(t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Forward differences along x (B, C, H, W-1) and y (B, C, H-1, W)."""
    return t[..., :, 1:] - t[..., :, :-1], t[..., 1:, :] - t[..., :-1, :]


def gradient_loss(cfg: LossConfig, depth: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Mean criterion of (grad depth - grad gt) over horizontal and vertical neighbour pairs
    whose two ground-truth pixels are valid.

    ``depth``, ``gt`` (B, 1, H, W) metres; the gradient is the forward difference, metres per
    pixel. Both directions are pooled into one mean (the criterion's batch statistics too).
    """
    _check("depth", depth, 1, tuple(gt.shape[2:]))
    _check("depth_gt", gt, 1)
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
    _check("depth", depth, 1, tuple(gt.shape[2:]))
    _check("depth_gt", gt, 1)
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
    _check("depth_gt", gt, 1)
    if len(early) == 0:
        raise ValueError("early_feedback_loss: no early outputs given")
    terms = []
    for i, e in enumerate(early):
        _check(f"early[{i}]", e, 1)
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
    _check("depth_gt", gt, 1)
    _check("rgb", rgb, 3, tuple(gt.shape[2:]))
    _check("rgb prediction", rgb_pred, 3, tuple(gt.shape[2:]))
    valid = gt > 0
    return masked_mean((rgb_pred - rgb).abs(), valid)


def completion_loss(
    cfg: LossConfig,
    batch: dict[str, torch.Tensor],
    depth: torch.Tensor,
    early: Sequence[torch.Tensor] = (),
    rgb: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The configured loss: the weighted total and the unweighted terms by name.

    ``batch``: ``"depth_gt"`` (B, 1, H, W) metres, 0 where there is no ground truth;
    ``"mask"`` (B, 1, H, W), 1 where the measured input depth was valid (needed with
    ``cfg.hole_share`` or ``cfg.hole_weight != 1``); ``"parts"`` (B, 1, H, W), 1 on parts
    (needed when ``cfg.part_weight != 1``); ``"rgb"`` (B, 3, H, W) in [0, 1] (needed when
    ``cfg.w_rgb > 0``). ``depth`` (B, 1, H, W) metres: the prediction. ``early``: coarse
    depth predictions (see :func:`early_feedback_loss`), needed when ``cfg.w_early > 0``.
    ``rgb`` (B, 3, H, W): the predicted RGB, needed when ``cfg.w_rgb > 0``. Outputs of terms
    of weight 0 are not used.

    The terms (keys ``pred``, ``grad``, ``smooth``, ``early``, ``rgb``; only those with weight
    > 0) are scalar tensors still attached to the graph. Zero, with a gradient path, when no
    pixel of the batch has ground truth.

    >>> gt = torch.tensor([[[[2.0, 4.0]]]])
    >>> batch = {"depth_gt": gt, "mask": torch.ones_like(gt)}
    >>> total, terms = completion_loss(LossConfig(), batch, torch.ones(1, 1, 1, 2))
    >>> float(total), list(terms)
    (2.0, ['pred'])
    """
    if "depth_gt" not in batch:
        raise ValueError("completion_loss: batch has no 'depth_gt'")
    gt = batch["depth_gt"]
    _check("depth_gt", gt, 1)
    _check("depth", depth, 1, tuple(gt.shape[2:]))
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
    if (cfg.hole_share is not None or cfg.hole_weight != 1.0) and "mask" not in batch:
        raise ValueError("completion_loss: hole_share or hole_weight needs batch['mask']")
    if cfg.part_weight != 1.0 and "parts" not in batch:
        raise ValueError("completion_loss: part_weight != 1 needs batch['parts']")

    terms: dict[str, torch.Tensor] = {}
    if cfg.w_pred > 0:
        terms["pred"] = prediction_loss(cfg, depth, gt, batch.get("mask"), batch.get("parts"))
    if cfg.w_grad > 0:
        terms["grad"] = gradient_loss(cfg, depth, gt)
    if cfg.w_smooth > 0:
        terms["smooth"] = smoothness_loss(depth, gt)
    if cfg.w_early > 0:
        terms["early"] = early_feedback_loss(cfg, early, gt)
    if cfg.w_rgb > 0:
        assert rgb is not None
        terms["rgb"] = rgb_loss(rgb, batch["rgb"].to(rgb.dtype), gt)
    weights = cfg.weights()
    total = sum((weights[k] * v for k, v in terms.items()), start=depth.new_zeros(()))
    return total, terms
