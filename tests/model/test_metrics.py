"""Metrics by their written definitions, on values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.metrics import (
    AVERAGES,
    DELTA_KEYS,
    METRIC_DEFINITIONS,
    METRIC_KEYS,
    REGIONS,
    MetricsAccumulator,
    RegionMetrics,
    compute_metrics,
    definitions_markdown,
    markdown_table,
)

# A 2 x 3 frame. (1, 0) has no ground truth; holes (raw <= 0) at (0, 1), (1, 1), (1, 2).
GT = np.array([[1.0, 2.0, 4.0], [0.0, 2.0, 1.0]])
RAW = np.array([[1.0, 0.0, 4.1], [5.0, 0.0, 0.0]])
PRED = np.array([[1.25, 2.15, 3.6], [7.0, 0.0, 1.02]])
# Per valid pixel, by hand:
#   (0,0) gt 1  pred 1.25  err 0.25  rel 0.25   ratio 1.25 exactly: fails every delta (strict)
#   (0,1) gt 2  pred 2.15  err 0.15  rel 0.075  ratio 1.075: passes 1.10, 1.25
#   (0,2) gt 4  pred 3.6   err 0.4   rel 0.1    ratio 1.111: passes 1.25
#   (1,1) gt 2  pred 0     err 2.0   rel 1.0    no depth: fails every delta
#   (1,2) gt 1  pred 1.02  err 0.02  rel 0.02   ratio 1.02: passes all
# Instance ids: parts at (0,0), (0,2), (1,1) among the valid pixels ((1,0) has no truth).
INST = np.array([[1, 0, 2], [3, 1, 0]], np.uint16)
EXPECTED = {
    "parts": {
        "pixels": 3,
        "MAE": 2.65 / 3,
        "RMSE": math.sqrt(4.2225 / 3),
        "Rel": 1.35 / 3,
        "delta<1.05": 0.0,
        "delta<1.10": 0.0,
        "delta<1.25": 1 / 3,
    },
    "parts_holes": {
        "pixels": 1,
        "MAE": 2.0,
        "RMSE": 2.0,
        "Rel": 1.0,
        "delta<1.05": 0.0,
        "delta<1.10": 0.0,
        "delta<1.25": 0.0,
    },
    "all": {
        "pixels": 5,
        "MAE": 2.82 / 5,
        "RMSE": math.sqrt(4.2454 / 5),
        "Rel": 1.445 / 5,
        "delta<1.05": 1 / 5,
        "delta<1.10": 2 / 5,
        "delta<1.25": 3 / 5,
    },
    "holes": {
        "pixels": 3,
        "MAE": 2.17 / 3,
        "RMSE": math.sqrt(4.0229 / 3),
        "Rel": 1.095 / 3,
        "delta<1.05": 1 / 3,
        "delta<1.10": 2 / 3,
        "delta<1.25": 2 / 3,
    },
    "valid_input": {
        "pixels": 2,
        "MAE": 0.325,
        "RMSE": math.sqrt(0.11125),
        "Rel": 0.175,
        "delta<1.05": 0.0,
        "delta<1.10": 0.0,
        "delta<1.25": 0.5,
    },
}


def assert_metrics(got: dict, expected: dict) -> None:
    for k, v in expected.items():
        assert got[k] == pytest.approx(v, rel=1e-12, abs=1e-15), k


def test_every_metric_and_region_matches_hand_computed_values():
    m = compute_metrics(PRED, RAW, GT, INST)
    assert tuple(m) == REGIONS == ("parts", "parts_holes", "all", "holes", "valid_input")
    for region in REGIONS:
        assert set(m[region]) == {*METRIC_KEYS, "pixels"}
        assert_metrics(m[region], EXPECTED[region])
    # the accumulator agrees, and without an instance pass the parts regions are empty
    acc = MetricsAccumulator()
    acc.add(PRED, RAW, GT, domain="synthetic", instance=INST)
    for region in REGIONS:
        cell = acc.result()["all"][region]
        assert_metrics({**cell["pooled"], "pixels": cell["pixels"]}, EXPECTED[region])
    m = compute_metrics(PRED, RAW, GT)
    assert m["parts"]["pixels"] == m["parts_holes"]["pixels"] == 0
    with pytest.raises(ValueError, match="instance"):
        compute_metrics(PRED, RAW, GT, INST[:, :2])


def test_float32_inputs_give_the_same_metrics():
    m = compute_metrics(
        PRED.astype(np.float32), RAW.astype(np.float32), GT.astype(np.float32), INST
    )
    for region in REGIONS:
        for k, v in EXPECTED[region].items():
            assert m[region][k] == pytest.approx(v, rel=1e-6), (region, k)


def test_delta_is_strict_and_fails_predictions_without_depth():
    gt = np.array([[1.0, 5.0, 1.0, 1.0, 2.0]])
    # ratio 1.25 as pred / gt, 1.25 as gt / pred, no depth, negative depth, just under 1.05
    pred = np.array([[1.25, 4.0, 0.0, -1.0, 2.0 * 1.0499]])
    m = compute_metrics(pred, gt, gt)["all"]
    assert m["delta<1.25"] == pytest.approx(1 / 5)
    assert m["delta<1.10"] == pytest.approx(1 / 5)
    assert m["delta<1.05"] == pytest.approx(1 / 5)
    # float64 1.10 against 1: the ratio is exactly the threshold, so it fails.
    assert compute_metrics(np.array([[1.10]]), gt[:, :1], gt[:, :1])["all"]["delta<1.10"] == 0
    # The ratio is taken of the values as given: float32(1.05) = 1.04999995 passes.
    pred32, gt32 = np.array([[1.05]], np.float32), np.array([[1.0]], np.float32)
    assert compute_metrics(pred32, gt32, gt32)["all"]["delta<1.05"] == 1.0


def test_empty_region_gives_nan_and_zero_pixels():
    gt = np.array([[1.0, 2.0]])
    m = compute_metrics(np.array([[1.0, 2.0]]), gt, gt)  # no holes
    assert m["holes"]["pixels"] == 0
    assert all(math.isnan(m["holes"][k]) for k in METRIC_KEYS)
    assert m["all"]["RMSE"] == 0.0 and m["all"]["delta<1.05"] == 1.0


def test_region_metrics_pools_every_pixel_alike():
    pooled = RegionMetrics()
    gt = np.ones((2, 2))
    pooled.add(np.full((2, 2), 1.5), gt, gt)
    gt1 = np.array([[1.0, 0, 0, 0]])
    pooled.add(np.full((1, 4), 2.0), np.zeros((1, 4)), gt1)
    r = pooled.result()
    assert r["all"]["MAE"] == pytest.approx((4 * 0.5 + 1.0) / 5)
    assert r["holes"]["pixels"] == 1 and r["holes"]["MAE"] == pytest.approx(1.0)
    assert r["valid_input"]["pixels"] == 4 and r["valid_input"]["MAE"] == pytest.approx(0.5)


# Two frames. A (synthetic): four pixels, gt 1, input everywhere, errors 0.02, 0.02, 0.02, 1.0.
# B (real): one valid pixel, gt 1, pred 1.5, a hole.
GT_A, PRED_A = np.ones((2, 2)), np.array([[1.02, 1.02], [1.02, 2.0]])
GT_B, PRED_B = np.array([[1.0, 0, 0, 0]]), np.array([[1.5, 9.0, 9.0, 9.0]])


def two_frame_result() -> dict:
    acc = MetricsAccumulator()
    acc.add(PRED_A, GT_A, GT_A, domain="synthetic")
    acc.add(PRED_B, np.zeros((1, 4)), GT_B, domain="real")
    assert acc.frames == 2
    return acc.result()


def test_pooled_and_frame_mean_differ_as_computed_by_hand():
    r = two_frame_result()["all"]["all"]
    assert r["pixels"] == 5 and r["frames"] == 2
    pooled, mean = r["pooled"], r["frame_mean"]
    # pooled: (3 * 0.02 + 1.0 + 0.5) / 5; per frame: A 1.06 / 4 = 0.265, B 0.5
    assert pooled["MAE"] == pytest.approx(1.56 / 5)
    assert mean["MAE"] == pytest.approx((0.265 + 0.5) / 2)
    assert pooled["RMSE"] == pytest.approx(math.sqrt((3 * 0.0004 + 1.0 + 0.25) / 5))
    assert mean["RMSE"] == pytest.approx((math.sqrt(1.0012 / 4) + 0.5) / 2)
    assert pooled["Rel"] == pytest.approx(1.56 / 5)  # gt is 1 everywhere
    assert mean["Rel"] == pytest.approx((0.265 + 0.5) / 2)
    # delta<1.05: A 3 of 4, B 0 of 1; delta<1.25: B's ratio 1.5 fails too
    assert pooled["delta<1.05"] == pytest.approx(3 / 5)
    assert mean["delta<1.05"] == pytest.approx((0.75 + 0.0) / 2)
    assert pooled["delta<1.25"] == pytest.approx(3 / 5)
    assert mean["delta<1.25"] == pytest.approx(0.375)


def test_frame_mean_counts_only_frames_with_pixels_in_the_region():
    r = two_frame_result()["all"]
    # Only B has holes, only A has valid input: both averages agree there, over one frame.
    assert r["holes"]["frames"] == 1 and r["holes"]["pixels"] == 1
    assert r["holes"]["frame_mean"]["MAE"] == r["holes"]["pooled"]["MAE"] == pytest.approx(0.5)
    assert r["valid_input"]["frames"] == 1 and r["valid_input"]["pixels"] == 4
    assert r["valid_input"]["frame_mean"]["MAE"] == pytest.approx(0.265)


def test_per_domain_groups():
    res = two_frame_result()
    assert list(res) == ["all", "domain:real", "domain:synthetic"]
    real, synth = res["domain:real"], res["domain:synthetic"]
    assert real["all"]["pixels"] == 1 and real["all"]["frames"] == 1
    assert real["all"]["pooled"]["MAE"] == pytest.approx(0.5)
    assert real["valid_input"]["pixels"] == 0 and real["valid_input"]["frames"] == 0
    assert all(math.isnan(v) for a in AVERAGES for v in real["valid_input"][a].values())
    assert synth["all"]["pooled"]["MAE"] == pytest.approx(0.265)
    assert synth["all"]["pooled"]["delta<1.05"] == pytest.approx(0.75)
    assert set(synth) == set(REGIONS)


def test_per_material_groups_skip_id_0_and_name_ids():
    gt = np.array([[1.0, 1.0, 2.0], [2.0, 4.0, 0.0]])
    pred = np.array([[1.1, 1.2, 2.0], [2.4, 4.0, 5.0]])
    material = np.array([[0, 1, 1], [7, 7, 3]], np.uint16)  # id 3 only where gt is invalid
    acc = MetricsAccumulator()
    names = {1: "steel", 7: "brushed_stainless"}
    acc.add(pred, np.zeros_like(gt), gt, "synthetic", material=material, material_names=names)
    res = acc.result()
    assert list(res) == ["all", "domain:synthetic", "material:steel", "material:brushed_stainless"]
    assert res["all"]["all"]["pooled"]["MAE"] == pytest.approx(0.7 / 5)  # id 0 pixel included
    steel, brushed = res["material:steel"]["holes"], res["material:brushed_stainless"]["holes"]
    assert steel["pixels"] == 2 and steel["pooled"]["MAE"] == pytest.approx(0.1)
    assert brushed["pixels"] == 2 and brushed["pooled"]["MAE"] == pytest.approx(0.2)
    assert brushed["pooled"]["RMSE"] == pytest.approx(math.sqrt(0.16 / 2))
    assert res["material:steel"]["valid_input"]["pixels"] == 0

    # Without names a material is labelled by its id; a second frame adds to the same group.
    acc = MetricsAccumulator()
    acc.add(pred, gt, gt, "real", material=material)
    acc.add(gt, gt, gt, "real", material=material)
    res = acc.result()
    assert list(res) == ["all", "domain:real", "material:1", "material:7"]
    cell = res["material:7"]["valid_input"]
    assert cell["frames"] == 2 and cell["pixels"] == 4
    assert cell["pooled"]["MAE"] == pytest.approx(0.4 / 4)
    assert cell["frame_mean"]["MAE"] == pytest.approx((0.2 + 0.0) / 2)


def test_empty_accumulator_and_frames_without_ground_truth():
    acc = MetricsAccumulator()
    acc.add(np.ones((2, 2)), np.ones((2, 2)), np.zeros((2, 2)), "real")
    res = acc.result()
    assert acc.frames == 1 and list(res) == ["all"]
    assert res["all"]["all"]["pixels"] == 0 and res["all"]["all"]["frames"] == 0
    assert math.isnan(res["all"]["all"]["pooled"]["RMSE"])
    assert math.isnan(res["all"]["all"]["frame_mean"]["RMSE"])


def test_markdown_table_is_labelled_and_formatted():
    res = two_frame_result()
    acc = MetricsAccumulator()
    acc.add(GT_A, GT_A, GT_A, domain="synthetic")  # a perfect method seen on A only
    by_method = {"nearest_fill": res, "network": acc.result()}

    md = markdown_table(by_method)
    assert md.splitlines()[0].startswith("Group `all`, pooled: ")
    header = "| method | region | pixels | RMSE mm | MAE mm | Rel | d<1.05 | d<1.10 | d<1.25 |"
    assert header in md
    assert "| nearest_fill | all | 5 | " in md
    assert (
        "| nearest_fill | holes | 1 | 500.00 | 500.00 | 0.5000 | 0.0000 | 0.0000 | 0.0000 |" in md
    )
    assert "| network | holes | 0 | n/a | n/a | n/a | n/a | n/a | n/a |" in md
    assert "| network | valid_input | 4 | 0.00 | 0.00 | 0.0000 | 1.0000 | 1.0000 | 1.0000 |" in md
    # no instance pass: the parts regions are left out
    assert len([row for row in md.splitlines() if row.startswith("| n")]) == 2 * 3
    assert "| parts" not in md

    md = markdown_table(by_method, group="domain:real", average="frame_mean")
    assert md.startswith("Group `domain:real`, frame_mean: ")
    assert "| method | region | pixels | frames | RMSE mm |" in md
    assert "| nearest_fill | holes | 1 | 1 | 500.00 | 500.00 | 0.5000 |" in md
    assert "| network | all | 0 | 0 | n/a |" in md  # the network saw no real frame

    with pytest.raises(ValueError, match="material:steel"):
        markdown_table(by_method, group="material:steel")
    with pytest.raises(ValueError, match="average"):
        markdown_table(by_method, average="median")


def test_definitions_cover_every_metric_average_and_region():
    assert set(METRIC_DEFINITIONS) == {*METRIC_KEYS, *AVERAGES}
    assert DELTA_KEYS == ("delta<1.05", "delta<1.10", "delta<1.25")
    md = definitions_markdown()
    for name in [*METRIC_KEYS, *AVERAGES, *REGIONS, "domain:<domain>", "material:<name>"]:
        assert f"`{name}`" in md, name
    assert "strict" in METRIC_DEFINITIONS["delta<1.25"]


@pytest.mark.parametrize(
    ("pred", "raw", "gt", "match"),
    [
        (np.ones((2, 3)), np.ones((2, 2)), np.ones((2, 2)), "same"),
        (np.ones((2, 2)), np.ones((2, 2)), np.ones((3, 2)), "same"),
        (np.ones((1, 2, 2)), np.ones((2, 2)), np.ones((2, 2)), r"pred: expected an \(H, W\)"),
        ([[1.0]], np.ones((1, 1)), np.ones((1, 1)), "pred"),
        (np.array([[np.nan, 1.0]]), np.ones((1, 2)), np.ones((1, 2)), "non-finite"),
        (np.ones((1, 2)), np.ones((1, 2)), np.array([[np.inf, 1.0]]), "depth_gt"),
    ],
)
def test_bad_arrays_raise_a_clear_error(pred, raw, gt, match):
    with pytest.raises(ValueError, match=match):
        compute_metrics(pred, raw, gt)
    with pytest.raises(ValueError, match=match):
        MetricsAccumulator().add(pred, raw, gt, "real")


def test_nan_prediction_without_ground_truth_is_not_scored():
    gt = np.array([[1.0, 0.0]])
    m = compute_metrics(np.array([[1.0, np.nan]]), gt, gt)
    assert m["all"]["pixels"] == 1 and m["all"]["MAE"] == 0.0


def test_bad_material_or_domain_raises():
    d = np.ones((2, 2))
    acc = MetricsAccumulator()
    with pytest.raises(ValueError, match=r"material: expected \(H, W\) ids of shape \(2, 2\)"):
        acc.add(d, d, d, "real", material=np.zeros((2, 3), np.uint16))
    with pytest.raises(ValueError, match="integer"):
        acc.add(d, d, d, "real", material=np.zeros((2, 2), np.float32))
    with pytest.raises(ValueError, match="material_names given without"):
        acc.add(d, d, d, "real", material_names={1: "steel"})
    with pytest.raises(ValueError, match="domain"):
        acc.add(d, d, d, "")
    assert acc.frames == 0 and acc.result()["all"]["all"]["pixels"] == 0
