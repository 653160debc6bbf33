"""Stereo matching, disparity to depth and registration on images with known answers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from realdata.camera import Intrinsics
from synth.artifacts.stereo_matching import (
    MatchConfig,
    disparity_to_depth,
    match_disparity,
    register_depth,
)


def _pair(d: float, h: int = 120, w: int = 200, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A rectified pair of a fronto-parallel textured plane at disparity ``d`` pixels:
    right(u) = left(u + d)."""
    rng = np.random.default_rng(seed)
    tex = rng.random((h * 4, (w + 80) * 4)).astype(np.float32)
    tex = cv2.GaussianBlur(tex, (0, 0), 4.0)
    tex = cv2.resize(tex, (w + 80, h), interpolation=cv2.INTER_AREA)
    tex = (tex - tex.mean()) / tex.std() * 40 + 128
    u = np.tile(np.arange(w, dtype=np.float32), (h, 1))
    v = np.tile(np.arange(h, dtype=np.float32)[:, None], (1, w))
    left = cv2.remap(tex, u + 40, v, cv2.INTER_CUBIC)
    right = cv2.remap(tex, u + 40 + d, v, cv2.INTER_CUBIC)
    return (np.clip(left, 0, 255).astype(np.uint8), np.clip(right, 0, 255).astype(np.uint8))


@pytest.mark.parametrize("d", [12.3, 24.5, 37.8])
def test_subpixel_refinement_removes_sgbm_pixel_locking(d):
    left, right = _pair(d)
    inner = (slice(10, -10), slice(60, -10))
    errs = {}
    for it in (0, 1):
        disp = match_disparity(left, right, MatchConfig(num_disparities=64, refine_iterations=it))
        got = disp[inner]
        assert (got > 0).mean() > 0.99
        errs[it] = float(np.sqrt(np.mean((got[got > 0] - d) ** 2)))
    assert errs[1] < 0.1, errs
    assert errs[1] < errs[0], errs


def test_band_without_a_match_in_the_right_image_is_invalid():
    d = 30.0
    left, right = _pair(d)
    disp = match_disparity(left, right, MatchConfig(num_disparities=64))
    # Left pixels u < d see what lies left of the right image's edge.
    assert (disp[:, :20] > 0).mean() < 0.05
    assert (disp[:, 60:] > 0).mean() > 0.99


def test_texture_threshold_invalidates_flat_regions():
    left, right = _pair(20.0)
    left[:, 100:160] = 128
    right[:, 80:140] = 128
    disp = match_disparity(left, right, MatchConfig(num_disparities=64))
    assert (disp[10:-10, 110:150] > 0).mean() < 0.05
    assert (disp[10:-10, 50:90] > 0).mean() > 0.95


def test_disparity_to_depth_formula_limits_and_units():
    disp = np.array([[0.0, 10.0, 1.0, 100.0]], np.float32)
    z = disparity_to_depth(
        disp, fx=500.0, baseline_m=0.05, min_depth_m=0.3, max_depth_m=10.0, depth_unit_m=0.001
    )
    # 500 * 0.05 / 10 = 2.5 m; d = 1 -> 25 m (beyond max); d = 100 -> 0.25 m (too near).
    np.testing.assert_allclose(z, [[0.0, 2.5, 0.0, 0.0]])
    z = disparity_to_depth(np.array([[33.0]]), fx=500.0, baseline_m=0.05, depth_unit_m=0.001)
    assert z[0, 0] == pytest.approx(0.758, abs=1e-6)  # 0.757575... rounded to 1 mm


def test_config_rejects_bad_disparity_count():
    with pytest.raises(ValueError, match="multiple of 16"):
        MatchConfig(num_disparities=100)


K = Intrinsics(fx=100.0, fy=100.0, cx=39.5, cy=29.5, width=80, height=60)


def test_registration_into_the_same_camera_is_the_identity():
    depth = np.full((60, 80), 1.25, np.float32)
    depth[10:20, 10:30] = 0.0
    out = register_depth(depth, K, K, np.eye(4))
    np.testing.assert_allclose(out, depth, atol=1e-6)


def test_registration_to_a_finer_camera_leaves_no_gaps():
    depth = np.full((60, 80), 1.0, np.float32)
    fine = K.resized(240, 180)
    out = register_depth(depth, K, fine, np.eye(4))
    assert (out > 0).all()


def test_registration_keeps_the_nearest_surface_and_opens_disocclusion_holes():
    # A box at 0.5 m in front of a wall at 2 m, seen from a camera 5 cm to the right.
    depth = np.full((60, 80), 2.0, np.float32)
    depth[20:40, 30:50] = 0.5
    T = np.eye(4)
    T[0, 3] = -0.05  # points move left in a camera 5 cm to the right
    out = register_depth(depth, K, K, T)
    # The box moves by fx * 0.05 / 0.5 = 10 px, the wall by 2.5 px.
    assert np.allclose(out[25:35, 22:38], 0.5)
    # Behind the box's trailing edge the wall was hidden from the source camera: a hole.
    holes = out[25:35, 38:46] == 0
    assert holes.mean() > 0.5
    # Where the box overlaps the wall's pixels, the box (nearer) wins.
    assert np.all(out[25:35, 21:38] <= 0.5 + 1e-6)
