"""RealSense post-processing: spatial edge-preserving filter and hole filling."""

from __future__ import annotations

import numpy as np
import pytest

from synth.artifacts.postprocess import (
    HOLE_FILLING_MODES,
    PostprocessConfig,
    delta_m_from_realsense,
    hole_filling,
    postprocess,
    spatial_filter,
)

DELTA_M = PostprocessConfig().spatial_delta_m


def _noisy(depth: np.ndarray, sigma_m: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (depth + rng.normal(0.0, sigma_m, depth.shape)).astype(np.float32)


# Straightforward scalar transcriptions of librealsense's loops, to check the vectorised code.


def _ref_pass(x: np.ndarray, alpha: float, thr: float) -> np.ndarray:
    y = x.copy()
    for i in range(1, len(x)):
        if x[i] > 0 and x[i - 1] > 0 and abs(x[i] - x[i - 1]) < thr:
            y[i] = alpha * x[i] + (1 - alpha) * y[i - 1]
    return y


def _ref_spatial(depth: np.ndarray, alpha: float, delta_m: float, iterations: int) -> np.ndarray:
    disp = np.where(depth > 0, 1.0 / np.where(depth > 0, depth, 1.0), 0.0)
    for _ in range(iterations):
        for r in range(disp.shape[0]):
            disp[r] = _ref_pass(disp[r], alpha, delta_m)
            disp[r] = _ref_pass(disp[r][::-1], alpha, delta_m)[::-1]
        for c in range(disp.shape[1]):
            disp[:, c] = _ref_pass(disp[:, c], alpha, delta_m)
            disp[:, c] = _ref_pass(disp[:, c][::-1], alpha, delta_m)[::-1]
    return np.where(disp > 0, 1.0 / np.where(disp > 0, disp, 1.0), 0.0)


def _ref_holes(depth: np.ndarray, mode: str) -> np.ndarray:
    p = depth.astype(np.float64).copy()
    h, w = p.shape
    if mode == "fill_from_left":
        for j in range(h):
            for i in range(1, w):
                if p[j, i] == 0:
                    p[j, i] = p[j, i - 1]
        return p
    for j in range(1, h - 1):
        for i in range(1, w):
            if p[j, i] != 0:
                continue
            tmp = p[j - 1, i]
            for q in (p[j - 1, i - 1], p[j, i - 1], p[j + 1, i - 1], p[j + 1, i]):
                if mode == "farthest_from_around" and q > tmp:
                    tmp = q
                if mode == "nearest_from_around" and q != 0 and q < tmp:
                    tmp = q
            p[j, i] = tmp
    return p


def _random_scene(seed: int, shape=(14, 17), hole_frac=0.3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = np.full(shape, 1.0)
    d[:, shape[1] // 2 :] = 1.3
    d[shape[0] // 3 : 2 * shape[0] // 3, 2:6] = 0.6
    d = _noisy(d, 0.004, seed)
    d[rng.random(shape) < hole_frac] = 0.0
    return d


def test_spatial_reduces_noise_on_a_flat_plane():
    z = np.full((60, 80), 1.0)
    raw = _noisy(z, 0.003)
    out = spatial_filter(raw, 0.5, DELTA_M, 2)
    assert out.dtype == np.float32 and out.shape == raw.shape
    assert out.std() < 0.4 * raw.std()
    assert abs(out.mean() - 1.0) < 5e-4


@pytest.mark.parametrize("axis", [0, 1])
def test_spatial_preserves_a_10cm_step(axis):
    z = np.full((50, 60), 1.0)
    z[:, 30:] = 1.1
    if axis == 0:
        z = z.T.copy()
    raw = _noisy(z, 0.003, seed=1)
    out = spatial_filter(raw, 0.5, DELTA_M, 2)
    if axis == 0:
        out, z = out.T, z.T
    near, far = out[:, :28], out[:, 32:]
    assert abs(near.mean() - 1.0) < 1e-3 and abs(far.mean() - 1.1) < 1e-3
    # the columns 2 px from the step keep their side's depth, no mixing
    assert abs(out[:, 28].mean() - 1.0) < 1.5e-3 and abs(out[:, 32].mean() - 1.1) < 1.5e-3
    assert np.abs(out - z).max() < 0.02
    assert out.std(axis=0)[5:25].mean() < 0.5 * raw.std(axis=0)[5:25].mean()


def test_spatial_keeps_holes_as_holes():
    rng = np.random.default_rng(2)
    raw = _noisy(np.full((40, 50), 0.8), 0.003, seed=2)
    raw[rng.random(raw.shape) < 0.2] = 0.0
    raw[10:20, 10:20] = 0.0
    out = spatial_filter(raw, 0.5, DELTA_M, 2)
    np.testing.assert_array_equal(out == 0, raw == 0)


@pytest.mark.parametrize(("alpha", "iterations", "seed"), [(0.5, 2, 3), (0.3, 1, 4), (0.8, 3, 5)])
def test_spatial_matches_the_scalar_recursion(alpha, iterations, seed):
    raw = _random_scene(seed, hole_frac=0.15)
    delta = 0.01  # 1/z jumps of 0.005 (noise) are smoothed, 0.23 (step) are not
    out = spatial_filter(raw, alpha, delta, iterations)
    ref = _ref_spatial(raw.astype(np.float64), alpha, delta, iterations)
    np.testing.assert_allclose(out, ref, rtol=1e-6, atol=0)


def test_spatial_alpha_one_changes_nothing():
    raw = _random_scene(6)
    np.testing.assert_array_equal(spatial_filter(raw, 1.0, DELTA_M, 2), raw)


def test_fill_from_left_takes_the_value_on_the_left():
    d = np.array([[0.0, 1.0, 0.0, 0.0, 2.0, 0.0], [0.0, 0.0, 3.0, 0.0, 0.0, 0.0]], np.float32)
    out = hole_filling(d, "fill_from_left")
    want = [[0.0, 1.0, 1.0, 1.0, 2.0, 2.0], [0.0, 0.0, 3.0, 3.0, 3.0, 3.0]]
    np.testing.assert_array_equal(out, want)


def _object_edge():
    """Foreground 0.5 m on the left, background 1.0 m on the right; hole on the edge."""
    d = np.full((8, 12), 1.0, np.float32)
    d[:, :6] = 0.5
    d[3:6, 6:8] = 0.0  # lost band on the background side of the object's edge
    d[5, 3:6] = 0.0
    return d


def test_farthest_fills_with_the_background_nearest_with_the_foreground():
    d = _object_edge()
    far = hole_filling(d, "farthest_from_around")
    near = hole_filling(d, "nearest_from_around")
    np.testing.assert_array_equal(far[3:6, 6], 1.0)
    np.testing.assert_array_equal(near[3:6, 6:8], 0.5)
    assert (far > 0).all() and (near > 0).all()


def test_horizontal_edge_band():
    d = np.full((9, 7), 1.0, np.float32)
    d[:4] = 0.5
    d[4, :] = 0.0
    far = hole_filling(d, "farthest_from_around")
    near = hole_filling(d, "nearest_from_around")
    np.testing.assert_array_equal(far[4, 1:], 1.0)
    np.testing.assert_array_equal(near[4, 1:], 0.5)
    assert far[4, 0] == 0 and near[4, 0] == 0  # librealsense never fills the first column


@pytest.mark.parametrize("mode", HOLE_FILLING_MODES[1:])
@pytest.mark.parametrize("seed", [7, 8, 9])
def test_hole_filling_matches_librealsense_loops(mode, seed):
    d = _random_scene(seed, hole_frac=0.45)
    np.testing.assert_array_equal(hole_filling(d, mode), _ref_holes(d, mode).astype(np.float32))


def test_nearest_needs_a_valid_up_neighbour():
    d = np.full((5, 6), 1.0, np.float32)
    d[0:3, 3] = 0.0  # top row is never filled, so (1, 3) and (2, 3) have a hole above
    near = hole_filling(d, "nearest_from_around")
    far = hole_filling(d, "farthest_from_around")
    assert near[1, 3] == 0 and near[2, 3] == 0
    assert far[1, 3] == 1.0 and far[2, 3] == 1.0 and far[0, 3] == 0


def test_fully_invalid_image_stays_invalid():
    d = np.zeros((6, 9), np.float32)
    for mode in HOLE_FILLING_MODES:
        np.testing.assert_array_equal(hole_filling(d, mode), d)
    np.testing.assert_array_equal(spatial_filter(d, 0.5, DELTA_M, 2), d)
    cfg = PostprocessConfig(spatial=True, hole_filling="farthest_from_around")
    np.testing.assert_array_equal(postprocess(d, cfg), d)


def test_none_is_the_identity():
    d = _random_scene(10)
    np.testing.assert_array_equal(hole_filling(d, "none"), d)
    np.testing.assert_array_equal(postprocess(d, PostprocessConfig()), d)


def test_postprocess_is_spatial_then_hole_filling():
    d = _random_scene(11, shape=(20, 24))
    cfg = PostprocessConfig(spatial=True, spatial_delta_m=0.01, hole_filling="nearest_from_around")
    want = hole_filling(spatial_filter(d, 0.5, 0.01, 2), "nearest_from_around")
    np.testing.assert_array_equal(postprocess(d, cfg), want)


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="hole_filling"):
        PostprocessConfig(hole_filling="fill_from_right")
    with pytest.raises(ValueError):
        hole_filling(np.ones((3, 3), np.float32), "median")
    with pytest.raises(ValueError):
        PostprocessConfig(spatial_alpha=0.0)
    with pytest.raises(ValueError):
        PostprocessConfig(spatial_delta_m=-0.01)
    with pytest.raises(ValueError):
        PostprocessConfig(spatial_iterations=0)


def test_default_delta_is_librealsense_default_on_a_d415_at_640x360():
    assert delta_m_from_realsense(20, 887.8 / 2, 0.05478) == pytest.approx(DELTA_M, rel=2e-3)
