"""Losses: hand-computed values, masking by valid ground truth, and errors."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from model.losses import (
    CRITERIA,
    LossConfig,
    block_mean_gt,
    completion_loss,
    criterion,
    early_feedback_loss,
    early_stride,
    gradient_loss,
    masked_l1,
    masked_mean,
    prediction_loss,
    rgb_loss,
    smoothness_loss,
)


def img(rows: list[list[float]]) -> torch.Tensor:
    """A (1, 1, H, W) float64 tensor."""
    return torch.tensor(rows, dtype=torch.float64)[None, None]


def values(cfg: LossConfig, err: list[float]) -> list[float]:
    return criterion(cfg, torch.tensor(err, dtype=torch.float64)).tolist()


# --- criteria ---------------------------------------------------------------------------


def test_l1_l2():
    assert values(LossConfig(criterion="l1"), [0.5, -2.0]) == pytest.approx([0.5, 2.0])
    assert values(LossConfig(criterion="l2"), [0.5, -2.0]) == pytest.approx([0.25, 4.0])


def test_huber_both_branches():
    cfg = LossConfig(criterion="huber", huber_delta_m=1.0)
    # |e| <= 1: e^2 / 2; |e| > 1: |e| - 1/2
    assert values(cfg, [0.5, -3.0, 1.0]) == pytest.approx([0.125, 2.5, 0.5])


def test_berhu_both_branches():
    cfg = LossConfig(criterion="berhu", berhu_c=0.2)
    # c = 0.2 * 10 = 2; |1| <= c: 1; |-10| > c: (100 + 4) / 4; |2| == c: 2
    assert values(cfg, [1.0, -10.0, 2.0]) == pytest.approx([1.0, 26.0, 2.0])


def test_berhu_threshold_ignores_invalid_elements():
    cfg = LossConfig(criterion="berhu", berhu_c=0.5)
    err = torch.tensor([1.0, -4.0, 100.0], dtype=torch.float64)
    valid = torch.tensor([True, True, False])
    # c = 0.5 * 4 = 2, not 50
    assert criterion(cfg, err, valid).tolist() == pytest.approx([1.0, (16 + 4) / 4, 0.0])


def test_rhuber():
    cfg = LossConfig(criterion="rhuber", rhuber_k=1.345)
    err = [1.0, 2.0, 3.0, 4.0, -100.0]
    # median 2, |e - 2| = [1, 0, 1, 2, 102], MAD = 1, delta = 1.345 * 1.4826 * 1
    delta = 1.345 * 1.4826
    # 1 <= delta: quadratic; 2 > delta = 1.994: linear
    want = [1.0 / (2 * delta), 2.0 - delta / 2, 3.0 - delta / 2, 4.0 - delta / 2, 100 - delta / 2]
    assert values(cfg, err) == pytest.approx(want)


def test_rhuber_threshold_floor():
    cfg = LossConfig(criterion="rhuber", rhuber_min_delta_m=0.5)
    # all errors equal: MAD 0, delta = floor 0.5; 0.2 <= 0.5: 0.04 / 1
    assert values(cfg, [0.2, 0.2, 0.2]) == pytest.approx([0.04] * 3)


# --- terms ------------------------------------------------------------------------------


def test_masked_mean_weighted_and_empty():
    v = torch.tensor([1.0, 2.0, math.inf], requires_grad=True)
    valid = torch.tensor([True, True, False])
    out = masked_mean(v, valid, torch.tensor([1.0, 3.0, 1.0]))
    assert out.item() == pytest.approx(7 / 4)
    out.backward()
    assert v.grad.tolist() == pytest.approx([0.25, 0.75, 0.0])
    assert float(masked_mean(torch.ones(3), torch.zeros(3, dtype=torch.bool))) == 0.0


def test_gradient_term_1x4():
    depth = img([[1.0, 2.0, 4.0, 7.0]])
    gt = img([[1.0, 1.5, 3.0, 0.0]])
    # pairs (0,1), (1,2) valid, (2,3) not: errors (1 - 0.5), (2 - 1.5)
    assert float(gradient_loss(LossConfig(criterion="l1"), depth, gt)) == pytest.approx(0.5)
    assert float(gradient_loss(LossConfig(criterion="l2"), depth, gt)) == pytest.approx(0.25)


def test_gradient_term_both_directions():
    depth = img([[0.0, 1.0], [3.0, 0.0]])
    gt = img([[1.0, 1.0], [1.0, 0.0]])
    # x pair (0,0)-(0,1): 1 - 0; y pair (0,0)-(1,0): 3 - 0; the others touch (1,1)
    assert float(gradient_loss(LossConfig(), depth, gt)) == pytest.approx(2.0)


def test_smoothness_term_3x3():
    depth = img([[0.0, 1.0, 0.0], [2.0, 1.0, 5.0], [0.0, 4.0, 0.0]])
    # centre: d_xx = 2 - 2 + 5 = 5, d_yy = 1 - 2 + 4 = 3 -> |5| + |3|
    assert float(smoothness_loss(depth, torch.ones_like(depth))) == pytest.approx(8.0)
    # corners are not in the stencil
    gt = torch.ones_like(depth)
    gt[..., 0, 0] = 0
    assert float(smoothness_loss(depth, gt)) == pytest.approx(8.0)
    gt[..., 0, 1] = 0
    assert float(smoothness_loss(depth, gt)) == 0.0


def test_smoothness_term_two_pixels():
    depth = img([[0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0]])
    gt = torch.ones_like(depth)
    # (1,1): d_xx = -2, d_yy = -2 -> 4; (1,2): d_xx = 1, d_yy = 0 -> 1
    assert float(smoothness_loss(depth, gt)) == pytest.approx(2.5)
    gt[..., 1, 3] = 0  # (1,2)'s right neighbour
    assert float(smoothness_loss(depth, gt)) == pytest.approx(4.0)


def test_smoothness_scales_with_depth_like_the_prediction_term():
    """Both terms are in metres: multiplying depths by 1000 (mm) multiplies both by 1000, so
    their ratio, and what ``w_smooth`` means, does not depend on the unit."""
    g = torch.Generator().manual_seed(3)
    gt = 1 + torch.rand(1, 1, 6, 7, generator=g, dtype=torch.float64)
    pred = 1 + torch.rand(1, 1, 6, 7, generator=g, dtype=torch.float64)
    batch = {"depth_gt": gt, "mask": torch.ones_like(gt)}
    cfg = LossConfig(w_smooth=1.0)
    _, t1 = completion_loss(cfg, batch, pred)
    _, t2 = completion_loss(cfg, {"depth_gt": gt * 1000, "mask": batch["mask"]}, pred * 1000)
    r1 = float(t1["smooth"] / t1["pred"])
    assert float(t2["smooth"] / t2["pred"]) == pytest.approx(r1) and r1 > 0.1


def test_early_stride():
    assert early_stride((5, 7), (5, 7)) == 1
    assert early_stride((5, 7), (3, 4)) == 2
    assert early_stride((5, 7), (2, 2)) == 4
    assert early_stride((5, 7), (1, 1)) == 8
    with pytest.raises(ValueError, match="power of two"):
        early_stride((5, 7), (2, 3))


def test_block_mean_gt_hand_checked():
    gt = img([[1.0, 3.0, 0.0], [0.0, 2.0, 0.0], [5.0, 0.0, 4.0]])
    g, valid = block_mean_gt(gt, 2)
    # blocks (padded to 4x4): {1,3,0,2} -> 2; {0,0} -> none; {5,0} -> 5; {4} -> 4
    assert g[0, 0].flatten().tolist() == pytest.approx([2.0, 0.0, 5.0, 4.0])
    assert valid[0, 0].tolist() == [[True, False], [True, True]]


def test_early_term_mean_over_scales():
    gt = img([[1.0, 3.0, 0.0], [0.0, 2.0, 0.0], [5.0, 0.0, 4.0]])
    e2 = img([[2.5, 9.0], [5.0, 3.0]])  # errors 0.5, (ignored), 0, 1 -> 0.5
    e4 = img([[3.0]])  # gt mean (1+3+2+5+4)/5 = 3 -> 0
    assert float(early_feedback_loss(LossConfig(), [e2], gt)) == pytest.approx(0.5)
    assert float(early_feedback_loss(LossConfig(), [e2, e4], gt)) == pytest.approx(0.25)


def test_rgb_term():
    gt = img([[1.0, 0.0]])
    rgb = torch.zeros(1, 3, 1, 2, dtype=torch.float64)
    pred = torch.tensor([0.1, 0.9, 0.2, 0.3, 0.5, 1.0], dtype=torch.float64).reshape(1, 3, 1, 2)
    assert float(rgb_loss(pred, rgb, gt)) == pytest.approx((0.1 + 0.2 + 0.5) / 3)


def test_hole_weight():
    depth = img([[1.0, 1.0]])
    batch = {"depth_gt": img([[2.0, 4.0]]), "mask": img([[1.0, 0.0]])}
    plain = LossConfig(hole_share=None)
    assert float(completion_loss(plain, batch, depth)[0]) == pytest.approx(2.0)
    # (1 * 1 + 3 * 3) / (1 + 3)
    cfg = LossConfig(hole_share=None, hole_weight=3.0)
    total, terms = completion_loss(cfg, batch, depth)
    assert float(total) == pytest.approx(2.5) and list(terms) == ["pred"]
    assert float(prediction_loss(cfg, depth, *batch.values())) == 2.5
    with pytest.raises(ValueError, match="hole_weight applies to the plain masked mean only"):
        LossConfig(hole_weight=3.0)


def test_hole_share_splits_the_term_whatever_the_pixel_counts():
    # 1 hole (error 3) among 4 measured pixels (errors 1, 1, 1, 1)
    depth = img([[1.0, 1.0, 1.0, 1.0, 1.0]])
    gt = img([[2.0, 2.0, 2.0, 2.0, 4.0]])
    mask = img([[1.0, 1.0, 1.0, 1.0, 0.0]])
    for share, want in ((0.5, 0.5 * 3 + 0.5 * 1), (0.8, 0.8 * 3 + 0.2 * 1), (0.0, 1.0)):
        assert float(prediction_loss(LossConfig(hole_share=share), depth, gt, mask)) == (
            pytest.approx(want)
        )
    # the plain mean gives the hole a fifth of the weight
    assert float(prediction_loss(LossConfig(hole_share=None), depth, gt, mask)) == 7 / 5
    # a batch without holes, or with holes only, uses the mean it has
    assert float(prediction_loss(LossConfig(), depth, gt, torch.ones_like(mask))) == 7 / 5
    assert float(prediction_loss(LossConfig(), depth, gt, torch.zeros_like(mask))) == 7 / 5
    # the gradient on the hole pixel carries the share: d/dpred of 0.5 * |err| over 1 pixel
    d = depth.clone().requires_grad_(True)
    prediction_loss(LossConfig(hole_share=0.5), d, gt, mask).backward()
    assert d.grad[0, 0, 0, 4].item() == pytest.approx(-0.5)
    assert d.grad[0, 0, 0, :4].tolist() == pytest.approx([-0.125] * 4)
    with pytest.raises(ValueError, match=r"hole_share is a share in \[0, 1\]"):
        LossConfig(hole_share=1.5)


def test_per_domain_gives_each_domain_its_sample_share_of_the_holes():
    # sample 0 (domain 0): 3 holes of error 10 and 1 measured pixel of error 1;
    # samples 1, 2 (domain 1): 1 hole of error 2 and 3 measured pixels of error 0 each
    depth = torch.zeros(3, 1, 1, 4)
    gt = torch.tensor([[10.0, 10.0, 10.0, 1.0], [2.0, 1.0, 1.0, 1.0], [2.0, 1.0, 1.0, 1.0]])
    gt = gt.view(3, 1, 1, 4)
    depth[1:, ..., 1:] = 1.0
    mask = torch.tensor([[0.0, 0.0, 0.0, 1.0], [0.0, 1.0, 1.0, 1.0], [0.0, 1.0, 1.0, 1.0]])
    mask = mask.view(3, 1, 1, 4)
    domains = torch.tensor([0, 1, 1])
    cfg = LossConfig(criterion="l1", hole_share=0.5)
    per_domain = float(prediction_loss(cfg, depth, gt, mask, domains=domains))
    # domain 0: 0.5 * 10 + 0.5 * 1; domain 1: 0.5 * 2 + 0.5 * 0; weighted 1/3, 2/3
    assert per_domain == pytest.approx((5.5 + 2 * 1.0) / 3)
    # pooled, domain 0's three holes outweigh domain 1's two: 0.5 * 34 / 5 + 0.5 * 1 / 7
    pooled = LossConfig(criterion="l1", hole_share=0.5, per_domain=False)
    assert float(prediction_loss(pooled, depth, gt, mask, domains=domains)) == pytest.approx(
        0.5 * 34 / 5 + 0.5 / 7
    )
    # one domain: exactly the pooled value, with or without the ids
    one = torch.zeros(3, dtype=torch.int64)
    assert float(prediction_loss(cfg, depth, gt, mask, domains=one)) == float(
        prediction_loss(pooled, depth, gt, mask)
    )
    # through completion_loss, from the batch's domain_id
    batch = {"depth_gt": gt, "mask": mask, "domain_id": domains}
    assert float(completion_loss(cfg, batch, depth)[0]) == pytest.approx(per_domain)
    with pytest.raises(ValueError, match="domains: expected shape"):
        prediction_loss(cfg, depth, gt, mask, domains=torch.tensor([0, 1]))


def test_part_weight_weighs_part_pixels_within_each_mean():
    depth = img([[1.0, 1.0, 1.0]])
    gt = img([[2.0, 4.0, 2.0]])  # errors 1, 3, 1
    mask = torch.ones_like(gt)
    parts = img([[0.0, 1.0, 0.0]])
    cfg = LossConfig(part_weight=3.0)
    assert float(prediction_loss(cfg, depth, gt, mask, parts)) == pytest.approx((1 + 3 * 3 + 1) / 5)
    with pytest.raises(ValueError, match="parts"):
        completion_loss(cfg, {"depth_gt": gt, "mask": mask}, depth)


def test_masked_l1_unchanged():
    pred = torch.tensor([[[[1.0, 2.0, 3.0]]]])
    gt = torch.tensor([[[[1.5, 0.0, 2.0]]]])
    assert float(masked_l1(pred, gt)) == pytest.approx(0.75)
    assert float(masked_l1(pred, gt, torch.tensor([[[[1.0, 5.0, 3.0]]]]))) == pytest.approx(
        (0.5 + 3.0) / 4
    )
    with pytest.raises(ValueError, match="differ in shape"):
        masked_l1(pred, gt[..., :2])


def test_total_is_weighted_sum_of_named_terms():
    g = torch.Generator().manual_seed(0)
    gt = 1 + torch.rand(2, 1, 6, 5, generator=g, dtype=torch.float64)
    depth = 1 + torch.rand(2, 1, 6, 5, generator=g, dtype=torch.float64)
    rgb = torch.rand(2, 3, 6, 5, generator=g, dtype=torch.float64)
    batch = {"depth_gt": gt, "mask": torch.ones_like(gt), "rgb": rgb}
    cfg = LossConfig(w_pred=1.0, w_grad=0.5, w_smooth=2.0, w_early=0.25, w_rgb=0.1, w_base=0.3)
    early = [torch.ones(2, 1, 3, 3, dtype=torch.float64)]
    base = 1 + torch.rand(2, 1, 6, 5, generator=g, dtype=torch.float64)
    total, terms = completion_loss(cfg, batch, depth, early, torch.zeros_like(rgb), base)
    assert list(terms) == ["pred", "grad", "smooth", "early", "rgb", "base"]
    want = sum(w * float(terms[k]) for k, w in cfg.weights().items())
    assert float(total) == pytest.approx(want)
    _, terms = completion_loss(LossConfig(w_pred=0.0, w_grad=1.0), batch, depth)
    assert list(terms) == ["grad"]


# --- masking: predictions where gt is invalid do not matter -----------------------------


def _masking_case(cfg: LossConfig):
    """A batch with holes in gt; predictions; the invalid-gt masks at each resolution."""
    g = torch.Generator().manual_seed(1)
    b, h, w = 2, 7, 9
    gt = 0.5 + torch.rand(b, 1, h, w, generator=g, dtype=torch.float64)
    gt[torch.rand(b, 1, h, w, generator=g) < 0.3] = 0
    gt[:, :, 4:, 4:] = 0  # a whole coarse cell at stride 2 and 4 without gt
    batch = {
        "depth_gt": gt,
        "mask": (torch.rand(b, 1, h, w, generator=g) < 0.6).double(),
        "rgb": torch.rand(b, 3, h, w, generator=g, dtype=torch.float64),
    }
    depth = 0.5 + torch.rand(b, 1, h, w, generator=g, dtype=torch.float64)
    early = [0.5 + torch.rand(b, 1, -(-h // s), -(-w // s), generator=g).double() for s in (2, 4)]
    rgb = torch.rand(b, 3, h, w, generator=g, dtype=torch.float64)
    invalid = gt <= 0
    early_invalid = [~block_mean_gt(gt, s)[1] for s in (2, 4)]
    assert all(m.any() for m in early_invalid) and invalid.any()
    return batch, depth, early, rgb, invalid, early_invalid


def grad(t: torch.Tensor) -> torch.Tensor:
    """``t.grad``, zeros if ``t`` did not take part."""
    return torch.zeros_like(t) if t.grad is None else t.grad


TERMS = {
    "pred": dict(w_pred=1.0),
    "pred_holes": dict(w_pred=1.0, hole_share=None, hole_weight=3.0),
    "pred_share": dict(w_pred=1.0, hole_share=0.7),
    "grad": dict(w_pred=0.0, w_grad=1.0),
    "smooth": dict(w_pred=0.0, w_smooth=1.0),
    "early": dict(w_pred=0.0, w_early=1.0),
    "rgb": dict(w_pred=0.0, w_rgb=1.0),
}


@pytest.mark.parametrize("crit", CRITERIA)
@pytest.mark.parametrize("term", list(TERMS))
def test_predictions_at_invalid_gt_do_not_matter(term, crit):
    cfg = LossConfig(criterion=crit, **TERMS[term])
    batch, depth, early, rgb, invalid, early_invalid = _masking_case(cfg)
    depth.requires_grad_(True)
    rgb.requires_grad_(True)
    for e in early:
        e.requires_grad_(True)
    total, _ = completion_loss(cfg, batch, depth, early, rgb)
    assert total.item() > 0
    total.backward()
    gd, gr, ge = grad(depth), grad(rgb), [grad(e) for e in early]
    assert (gd[invalid] == 0).all()
    assert (gr[invalid.expand_as(rgb)] == 0).all()
    for g, m in zip(ge, early_invalid, strict=True):
        assert (g[m] == 0).all()
    used = {"early": ge, "rgb": [gr]}.get(term, [gd[~invalid]])
    assert all(g.abs().sum() > 0 for g in used)

    with torch.no_grad():
        depth2 = torch.where(invalid, depth + 10.0, depth)
        rgb2 = torch.where(invalid, rgb + 10.0, rgb)
        early2 = [torch.where(m, e - 7.0, e) for e, m in zip(early, early_invalid, strict=True)]
        total2, _ = completion_loss(cfg, batch, depth2, early2, rgb2)
    assert total2.item() == total.item()


@pytest.mark.parametrize("crit", CRITERIA)
def test_all_invalid_gt_gives_zero_loss_with_finite_gradient(crit):
    cfg = LossConfig(criterion=crit, w_grad=1.0, w_smooth=1.0, w_early=1.0, w_rgb=1.0)
    gt = torch.zeros(1, 1, 4, 4)
    batch = {"depth_gt": gt, "mask": torch.zeros_like(gt), "rgb": torch.rand(1, 3, 4, 4)}
    depth = torch.rand(1, 1, 4, 4, requires_grad=True)
    early = [torch.rand(1, 1, 2, 2, requires_grad=True)]
    rgb = torch.rand(1, 3, 4, 4, requires_grad=True)
    total, terms = completion_loss(cfg, batch, depth, early, rgb)
    assert total.item() == 0.0 and all(t.item() == 0.0 for t in terms.values())
    total.backward()
    for t in (depth, early[0], rgb):
        assert t.grad is not None and torch.isfinite(t.grad).all() and (t.grad == 0).all()


# --- errors -----------------------------------------------------------------------------


def test_unknown_criterion_lists_known():
    with pytest.raises(ValueError, match="unknown loss criterion 'l3'.*l1, l2, huber, berhu"):
        LossConfig(criterion="l3")


@pytest.mark.parametrize(
    "field", ["w_pred", "w_grad", "w_smooth", "w_early", "w_rgb", "w_base", "hole_weight"]
)
def test_negative_weights_refused(field):
    with pytest.raises(ValueError, match=field):
        LossConfig(**{field: -0.1})


def test_bad_parameters_refused():
    with pytest.raises(ValueError, match="huber_delta_m"):
        LossConfig(huber_delta_m=0.0)
    with pytest.raises(ValueError, match="berhu_c"):
        LossConfig(berhu_c=1.5)
    with pytest.raises(ValueError, match="all term weights are 0"):
        LossConfig(w_pred=0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        LossConfig().w_pred = 2.0  # type: ignore[misc]


def test_missing_early_and_rgb_outputs():
    gt = torch.ones(1, 1, 4, 4)
    batch = {"depth_gt": gt, "mask": gt, "rgb": torch.rand(1, 3, 4, 4)}
    with pytest.raises(ValueError, match="w_early > 0 but no early outputs"):
        completion_loss(LossConfig(w_early=1.0), batch, gt)
    with pytest.raises(ValueError, match="w_rgb > 0 but no RGB prediction"):
        completion_loss(LossConfig(w_rgb=1.0), batch, gt)
    with pytest.raises(ValueError, match="w_base > 0 but no base"):
        completion_loss(LossConfig(w_base=1.0), batch, gt)
    with pytest.raises(ValueError, match=r"base: expected shape \(B, 1, 4, 4\)"):
        completion_loss(LossConfig(w_base=1.0), batch, gt, base=torch.ones(1, 1, 4, 5))


def test_base_term_is_the_prediction_term_of_the_base_and_trains_only_it():
    g = torch.Generator().manual_seed(0)
    gt = 0.5 + torch.rand(2, 1, 6, 8, generator=g)
    mask = (torch.rand(2, 1, 6, 8, generator=g) > 0.4).float()
    parts = (torch.rand(2, 1, 6, 8, generator=g) > 0.5).float()
    batch = {"depth_gt": gt, "mask": mask, "parts": parts}
    depth = (gt + 0.01 * torch.randn(2, 1, 6, 8, generator=g)).requires_grad_(True)
    base = (gt + 0.05 * torch.randn(2, 1, 6, 8, generator=g)).requires_grad_(True)
    cfg = LossConfig(criterion="huber", huber_delta_m=0.002, hole_share=0.8, part_weight=2.5)
    with_base = dataclasses.replace(cfg, w_base=0.5)
    total, terms = completion_loss(with_base, batch, depth, base=base)
    alone, _ = completion_loss(cfg, batch, base.detach())  # the base scored as a prediction
    torch.testing.assert_close(terms["base"], alone)
    torch.testing.assert_close(total, terms["pred"] + 0.5 * terms["base"])
    terms["base"].backward()
    assert depth.grad is None and base.grad.abs().sum() > 0
    plain, plain_terms = completion_loss(cfg, batch, depth, base=base)  # weight 0: unused
    assert "base" not in plain_terms and plain.item() == plain_terms["pred"].item()


def test_shapes_checked():
    gt = torch.ones(1, 1, 4, 4)
    with pytest.raises(ValueError, match=r"depth: expected shape \(B, 1, 4, 4\)"):
        completion_loss(LossConfig(), {"depth_gt": gt}, torch.ones(1, 1, 4, 5))
    with pytest.raises(ValueError, match="not .* any power of two"):
        completion_loss(
            LossConfig(w_early=1.0),
            {"depth_gt": gt, "mask": torch.ones_like(gt)},
            gt,
            [torch.ones(1, 1, 3, 3)],
        )
    with pytest.raises(ValueError, match=r"needs batch\['mask'\]"):
        completion_loss(LossConfig(hole_share=None, hole_weight=2.0), {"depth_gt": gt}, gt)
    with pytest.raises(ValueError, match=r"needs batch\['mask'\]"):
        completion_loss(LossConfig(), {"depth_gt": gt}, gt)
