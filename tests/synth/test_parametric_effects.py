"""Each parameter of the parametric model, moved across its range, changes what it claims to."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from synth.artifacts.parametric import ParametricConfig, degrade, discontinuities
from synth.artifacts.postprocess import PostprocessConfig

# No effects but the one under test, unless a case says otherwise.
QUIET = ParametricConfig(
    stereo_occlusion=False,
    projector_occlusion=False,
    edge_band_px=0.0,
    flying_pixel_fraction=0.0,
    specular_dropout=0.0,
    smooth_metal_dropout=0.0,
    grazing_start_deg=89.0,
    grazing_full_deg=89.5,
    dent_weight=0.0,
    disparity_noise_px=0.0,
    blob_noise_px=0.0,
    subpixel_px=0.0,
)


def _edge_dist(depth):
    edge = discontinuities(depth, 0.04)
    return cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, 3)


def hole_rate(out, g, where=None):
    sel = g.depth > 0 if where is None else (g.depth > 0) & where
    return float((out[sel] == 0).mean())


def near_edges(out, g):
    return hole_rate(out, g, _edge_dist(g.depth) <= 3)


def band_rim(out, g):
    d = _edge_dist(g.depth)
    return hole_rate(out, g, (d > 2) & (d <= 4))


def metal_holes(out, g):
    return hole_rate(out, g, g.metallic > 0.5)


def all_holes(out, g):
    return hole_rate(out, g)


def far_errors(out, g):
    ok = (out > 0) & (g.depth > 0)
    return float((np.abs(out - g.depth)[ok] > 0.02).mean())


def error_iqr(out, g):
    ok = (out > 0) & (g.depth > 0)
    e = (out - g.depth)[ok] / g.depth[ok] ** 2
    q1, q3 = np.percentile(e, [25, 75])
    return float(q3 - q1)


def table_bias(out, g):
    ok = (out > 0) & (g.instance == 0) & (g.depth > 0)
    return float((out - g.depth)[ok].mean())


def hole_clumping(out, g):
    """P(hole at x + 2 | hole at x) over valid truth: larger for blob-shaped dropout."""
    h = (out == 0) & (g.depth > 0)
    both = h[:, 2:] & h[:, :-2]
    return float(both.sum() / max(h[:, :-2].sum(), 1))


CASES = [
    # (parameter, low, high, statistic, the statistic grows with the parameter, base changes)
    ("edge_band_px", 0.5, 3.0, near_edges, True, {}),
    ("edge_band_jitter", 0.0, 1.0, band_rim, True, {"edge_band_px": 2.0}),
    ("flying_pixel_fraction", 0.0, 1.0, far_errors, True, {"edge_band_px": 1.0}),
    ("stereo_occlusion", False, True, all_holes, True, {"occlusion_tolerance_px": 0.0}),
    ("projector_occlusion", False, True, all_holes, True, {"occlusion_tolerance_px": 0.0}),
    ("stereo_view_bounds", False, True, all_holes, True, {}),
    ("occlusion_tolerance_px", 0.0, 3.0, all_holes, False, {"stereo_occlusion": True}),
    ("specular_dropout", 0.0, 1.0, metal_holes, True, {}),
    ("specular_lobe_deg", 2.0, 25.0, metal_holes, True, {"specular_dropout": 0.9}),
    ("specular_lobe_per_roughness_deg", 0.0, 80.0, metal_holes, True, {"specular_dropout": 0.9}),
    ("smooth_metal_dropout", 0.0, 0.8, metal_holes, True, {}),
    ("smooth_metal_roughness", 0.15, 1.0, metal_holes, True, {"smooth_metal_dropout": 0.5}),
    ("grazing_start_deg", 45.0, 80.0, all_holes, False, {"grazing_full_deg": 89.0}),
    ("grazing_full_deg", 65.0, 89.0, all_holes, False, {"grazing_start_deg": 60.0}),
    ("grazing_max_dropout", 0.2, 1.0, all_holes, True, {"grazing_start_deg": 50.0}),
    ("dropout_blob_px", 0.0, 6.0, hole_clumping, True, {"smooth_metal_dropout": 0.5}),
    ("dent_weight", 0.0, 1.0, table_bias, True, {}),
    ("dent_max_roughness", 0.12, 1.0, table_bias, True, {"dent_weight": 1.0}),
    ("dent_max_distance_m", 0.02, 0.3, table_bias, True, {"dent_weight": 1.0}),
    ("disparity_noise_px", 0.02, 0.4, error_iqr, True, {}),
    ("blob_noise_px", 0.0, 0.4, error_iqr, True, {}),
    ("disparity_offset_px", -0.3, 0.3, table_bias, False, {}),
    ("subpixel_px", 0.0, 0.25, error_iqr, True, {}),
    ("min_depth_m", 0.3, 0.75, all_holes, True, {}),
    ("max_depth_m", 0.75, 3.0, all_holes, False, {}),
    ("edge_threshold_rel", 0.01, 0.2, near_edges, False, {"edge_band_px": 2.0}),
]


@pytest.mark.parametrize("name,lo,hi,stat,grows,base", CASES, ids=[c[0] for c in CASES])
def test_parameter_moves_its_statistic(artifact_scenes, name, lo, hi, stat, grows, base):
    g, sensor = artifact_scenes.passes(artifact_scenes.scene(0))
    cfg = dataclasses.replace(QUIET, **base)
    values = []
    for v in (lo, hi):
        out = degrade(g, sensor, dataclasses.replace(cfg, **{name: v}), np.random.default_rng(7))
        values.append(stat(out, g))
    assert (values[1] > values[0]) if grows else (values[1] < values[0]), (name, values)


def test_every_tunable_or_physical_parameter_has_a_case():
    names = {f.name for f in dataclasses.fields(ParametricConfig)}
    covered = {c[0] for c in CASES} | {"ir_width_px", "postprocess", "blob_noise_scale_px"}
    assert names <= covered, sorted(names - covered)


def test_noise_follows_intels_formula_and_blob_noise_is_correlated(artifact_scenes):
    g, sensor = artifact_scenes.passes(artifact_scenes.scene(0))
    cfg = dataclasses.replace(QUIET, disparity_noise_px=0.2)
    out = degrade(g, sensor, cfg, np.random.default_rng(0))
    ok = (out > 0) & (g.depth > 0)
    f_ir = sensor.intrinsics.fx * cfg.ir_width_px / sensor.intrinsics.width
    ratio = (out - g.depth)[ok] / (g.depth[ok] ** 2 * 0.2 / (f_ir * sensor.baseline_m))
    assert np.std(ratio) == pytest.approx(1.0, rel=0.15)
    # Blob noise: neighbouring errors agree; per-pixel noise: they do not.
    for kwargs, lo_corr in (({"blob_noise_px": 0.3}, 0.8), ({"disparity_noise_px": 0.3}, None)):
        out = degrade(g, sensor, dataclasses.replace(QUIET, **kwargs), np.random.default_rng(1))
        e = np.where((out > 0) & (g.depth > 0), out - g.depth, np.nan)
        a, b = e[:, :-1].ravel(), e[:, 1:].ravel()
        ok = np.isfinite(a) & np.isfinite(b)
        corr = np.corrcoef(a[ok], b[ok])[0, 1]
        assert corr > lo_corr if lo_corr else abs(corr) < 0.2, (kwargs, corr)


def test_post_processing_hole_filling_removes_holes(artifact_scenes):
    g, sensor = artifact_scenes.passes(artifact_scenes.scene(0))
    raw = degrade(g, sensor, ParametricConfig(), np.random.default_rng(0))
    cfg = ParametricConfig(
        postprocess=PostprocessConfig(spatial=True, hole_filling="farthest_from_around")
    )
    post = degrade(g, sensor, cfg, np.random.default_rng(0))
    assert hole_rate(post, g) < 0.5 * hole_rate(raw, g)
