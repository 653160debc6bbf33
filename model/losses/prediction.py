"""The prediction term: the criteria (L1, L2, Huber, berHu, robust Huber) and their masked means
over holes and measured pixels."""

from __future__ import annotations

import math

import torch

from model.losses.config import CRITERIA, MAD_TO_SIGMA, MIN_BERHU_C_M, LossConfig


def huber(a: torch.Tensor, delta: torch.Tensor | float) -> torch.Tensor:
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
        out = huber(a, cfg.huber_delta_m)
    elif cfg.criterion == "berhu":
        c = (cfg.berhu_c * a.detach().amax()).clamp(min=MIN_BERHU_C_M)
        out = torch.where(a <= c, a, (a * a + c * c) / (2 * c))
    elif cfg.criterion == "rhuber":
        d = torch.where(valid, e.detach(), torch.full_like(e, math.nan))
        mad = torch.nanmedian((d - torch.nanmedian(d)).abs())
        delta = torch.nan_to_num(cfg.rhuber_k * MAD_TO_SIGMA * mad, nan=0.0)
        out = huber(a, delta.clamp(min=cfg.rhuber_min_delta_m))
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


def check_tensor(
    name: str, t: torch.Tensor, channels: int, hw: tuple[int, ...] | None = None
) -> None:
    """Raise unless ``t`` is (B, channels, H, W), with (H, W) == ``hw`` when given."""
    if t.ndim != 4 or t.shape[1] != channels or (hw is not None and tuple(t.shape[2:]) != hw):
        want = f"(B, {channels}, {hw[0]}, {hw[1]})" if hw else f"(B, {channels}, H, W)"
        raise ValueError(f"{name}: expected shape {want}, got {tuple(t.shape)}")


def _shared_mean(
    per_pixel: torch.Tensor,
    hole: torch.Tensor,
    measured: torch.Tensor,
    weight: torch.Tensor | None,
    share: float,
) -> torch.Tensor:
    """``share * mean over hole + (1 - share) * mean over measured``; the share is 1 / 0 where
    there are only holes / only measured pixels (decided on the device: no host sync)."""
    has_hole, has_measured = hole.any(), measured.any()
    s = torch.where(
        has_hole & has_measured,
        torch.tensor(share, dtype=per_pixel.dtype, device=per_pixel.device),
        has_hole.to(per_pixel.dtype),
    )
    return s * masked_mean(per_pixel, hole, weight) + (1 - s) * masked_mean(
        per_pixel, measured, weight
    )


def prediction_loss(
    cfg: LossConfig,
    depth: torch.Tensor,
    gt: torch.Tensor,
    mask: torch.Tensor | None = None,
    parts: torch.Tensor | None = None,
    domains: torch.Tensor | None = None,
) -> torch.Tensor:
    """The criterion of ``depth - gt`` over pixels with ``gt > 0``, as :class:`LossConfig`
    says: with ``hole_share`` s, ``s * mean_holes + (1 - s) * mean_valid``; else the plain mean,
    holes weighted ``hole_weight``.

    ``depth``, ``gt`` (B, 1, H, W) metres; ``mask`` (B, 1, H, W), 1 where the measured input
    depth was valid (needed unless ``hole_share`` is None and ``hole_weight`` is 1); ``parts``
    (B, 1, H, W), 1 on parts (needed when ``part_weight != 1``); ``domains`` (B,) int, the
    domain of each sample (the batch's ``domain_id``): with ``per_domain`` and ``hole_share``
    the shared mean is taken within each domain of the batch and the domains' terms are
    weighted by their numbers of samples (one domain: the same value as without). E.g. L1,
    pred [1, 1], gt [2, 4], mask [1, 0]: hole_share 0.5 gives 0.5 * 3 + 0.5 * 1 = 2;
    hole_share None with hole_weight 3 gives (1 * 1 + 3 * 3) / (1 + 3) = 2.5.
    """
    check_tensor("depth", depth, 1, tuple(gt.shape[2:]))
    check_tensor("depth_gt", gt, 1)
    valid = gt > 0
    if mask is not None:
        check_tensor("mask", mask, 1, tuple(gt.shape[2:]))
    weight = None
    if cfg.part_weight != 1.0:
        if parts is None:
            raise ValueError("prediction_loss: part_weight != 1 needs the parts mask")
        check_tensor("parts", parts, 1, tuple(gt.shape[2:]))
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
    if cfg.per_domain and domains is not None:
        if domains.shape != gt.shape[:1]:
            raise ValueError(
                f"domains: expected shape ({gt.shape[0]},), got {tuple(domains.shape)}"
            )
        groups = torch.unique(domains)
        if len(groups) > 1:
            total = per_pixel.new_zeros(())
            for g in groups:
                rows = (domains == g).view(-1, 1, 1, 1)
                term = _shared_mean(per_pixel, hole & rows, measured & rows, weight, cfg.hole_share)
                total = total + term * (rows.sum() / domains.numel()).to(depth.dtype)
            return total
    return _shared_mean(per_pixel, hole, measured, weight, cfg.hole_share)
