"""Metrics by their written definitions, on values worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from model.completers import nearest_fill
from model.losses import masked_l1
from model.metrics import RegionMetrics, compute_metrics


def test_metrics_match_hand_computed_values():
    gt = np.array([[1.0, 2.0], [0.0, 4.0]], np.float32)  # one invalid gt pixel
    raw = np.array([[1.0, 0.0], [3.0, 0.0]], np.float32)  # holes at (0,1) and (1,1)
    pred = np.array([[1.1, 1.8], [9.0, 4.4]], np.float32)
    m = compute_metrics(pred, raw, gt)
    e = np.array([0.1, 0.2, 0.4])
    assert m["all"]["pixels"] == 3 and m["holes"]["pixels"] == 2
    assert m["all"]["MAE"] == pytest.approx(e.mean(), rel=1e-5)
    assert m["all"]["RMSE"] == pytest.approx(np.sqrt((e**2).mean()), rel=1e-5)
    assert m["all"]["Rel"] == pytest.approx(np.mean(e / [1, 2, 4]), rel=1e-5)
    assert m["holes"]["MAE"] == pytest.approx(0.3, rel=1e-5)


def test_pooling_weighs_every_pixel_alike():
    pooled = RegionMetrics()
    gt = np.ones((2, 2), np.float32)
    pooled.add(np.full((2, 2), 1.5, np.float32), gt, gt)
    gt1 = np.array([[1.0, 0, 0, 0]], np.float32)
    pooled.add(np.full((1, 4), 2.0, np.float32), gt1, gt1)
    assert pooled.result()["all"]["MAE"] == pytest.approx((4 * 0.5 + 1.0) / 5)


def test_nearest_fill_and_masked_l1():
    d = np.array([[0, 2.0, 0, 0, 5.0]], np.float32)
    np.testing.assert_array_equal(nearest_fill(d), [[2, 2, 2, 5, 5]])
    assert not nearest_fill(np.zeros((2, 2), np.float32)).any()
    import torch

    pred = torch.tensor([[[[1.0, 2.0, 3.0]]]])
    gt = torch.tensor([[[[1.5, 0.0, 2.0]]]])
    assert float(masked_l1(pred, gt)) == pytest.approx(0.75)


def test_hole_weight_weighs_pixels_without_measured_depth():
    import torch

    from model.losses import LossConfig, completion_loss

    pred = torch.tensor([[[[1.0, 1.0]]]])
    batch = {"depth_gt": torch.tensor([[[[2.0, 4.0]]]]), "mask": torch.tensor([[[[1.0, 0.0]]]])}
    assert float(completion_loss(LossConfig(), pred, batch)) == pytest.approx(2.0)
    # (1 * 1 + 3 * 3) / (1 + 3)
    assert float(completion_loss(LossConfig(hole_weight=3.0), pred, batch)) == pytest.approx(2.5)
