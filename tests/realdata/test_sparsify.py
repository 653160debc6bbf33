"""Sparsifiers: seeded, holes where the texture is flat or the depth steps, dilation by r px."""

from __future__ import annotations

import numpy as np
import pytest

from realdata.config import ConfigError, from_dict
from realdata.sparsify import (
    SparsifyConfig,
    grow_holes,
    high_gradient,
    low_texture,
    sparsify,
    uniform,
)

H, W = 40, 60


def _plane(depth_m: float = 1.0) -> np.ndarray:
    return np.full((H, W), depth_m, np.float32)


def _half_textured(rng: np.random.Generator) -> np.ndarray:
    """RGB: columns < W/2 flat grey (+-1 level of noise), columns >= W/2 random texture."""
    rgb = np.full((H, W, 3), 120, np.int16) + rng.integers(-1, 2, (H, W, 3))
    rgb[:, W // 2 :] = rng.integers(0, 256, (H, W - W // 2, 3))
    return np.clip(rgb, 0, 255).astype(np.uint8)


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_uniform_is_seeded_and_keeps_only_valid_pixels():
    depth = _plane()
    depth[:5] = 0.0  # invalid rows stay invalid
    rgb = np.zeros((H, W, 3), np.uint8)
    cfg = SparsifyConfig(kind="uniform", keep_prob=0.5)
    a, b = uniform(depth, rgb, cfg, _rng(1)), uniform(depth, rgb, cfg, _rng(1))
    c = uniform(depth, rgb, cfg, _rng(2))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.dtype == np.float32 and a.shape == (H, W)
    assert not a[:5].any()
    kept = a > 0
    np.testing.assert_array_equal(a[kept], depth[kept])
    assert 0.4 < kept[5:].mean() < 0.6
    exact = sparsify(depth, rgb, SparsifyConfig(kind="uniform", num_samples=100), _rng(3))
    assert np.count_nonzero(exact) == 100


def test_low_texture_holes_lie_in_the_flat_region():
    rgb = _half_textured(_rng(0))
    cfg = SparsifyConfig(kind="low_texture", texture_window_px=5, dilate_px=0)
    out = low_texture(_plane(), rgb, cfg, _rng(0))
    holes = out == 0
    assert holes[:, : W // 2 - 2].all()  # flat, farther than half a window from texture
    assert not holes[:, W // 2 - 2 :].any()  # the texture and what its window reaches
    np.testing.assert_array_equal(low_texture(_plane(), rgb, cfg, _rng(9)), out)  # no randomness


def test_high_gradient_holes_lie_along_a_depth_step_not_on_a_slanted_plane():
    step = _plane(1.0)
    step[:, 30:] = 1.5
    rgb = np.zeros((H, W, 3), np.uint8)
    cfg = SparsifyConfig(kind="high_gradient", dilate_px=0)
    holes = high_gradient(step, rgb, cfg, _rng(0)) == 0
    cols = np.flatnonzero(holes.any(axis=0))
    np.testing.assert_array_equal(cols, [29, 30])  # the two pixels beside the step
    assert holes[:, 29].all() and holes[:, 30].all()
    slanted = (1.0 + 0.005 * np.arange(W, dtype=np.float32))[None, :].repeat(H, 0)
    assert (high_gradient(slanted, rgb, cfg, _rng(0)) > 0).all()


@pytest.mark.parametrize("r", [1, 3])
def test_dilation_grows_holes_by_the_stated_pixels(r):
    step = _plane(1.0)
    step[:, 30:] = 1.5
    rgb = np.zeros((H, W, 3), np.uint8)
    grown = high_gradient(step, rgb, SparsifyConfig(kind="high_gradient", dilate_px=r), _rng(0))
    cols = np.flatnonzero((grown == 0).any(axis=0))
    np.testing.assert_array_equal(cols, np.arange(29 - r, 31 + r))
    # low texture: the grown holes are exactly the holes dilated by a (2r+1) square
    tex = _half_textured(_rng(0))
    base = low_texture(_plane(), tex, SparsifyConfig(kind="low_texture", dilate_px=0), _rng(0))
    more = low_texture(_plane(), tex, SparsifyConfig(kind="low_texture", dilate_px=r), _rng(0))
    h0, h1 = base == 0, more == 0
    np.testing.assert_array_equal(h1, grow_holes(h0, r))
    assert np.flatnonzero(h1.any(0)).max() == np.flatnonzero(h0.any(0)).max() + r
    # a negative dilation shrinks holes by |r| (grows the kept region)
    shrunk = grow_holes(h0, -r)
    assert np.flatnonzero(shrunk.any(0)).max() == np.flatnonzero(h0.any(0)).max() - r
    assert shrunk[:, 0].all()  # the image border does not erode holes


def test_combined_is_the_union_plus_seeded_dropout():
    rgb = _half_textured(_rng(0))
    depth = _plane(1.0)
    depth[:, 45:] = 1.5
    cfg = SparsifyConfig(kind="combined", keep_prob=0.7, dilate_px=1, texture_window_px=5)
    a = sparsify(depth, rgb, cfg, _rng(5))
    np.testing.assert_array_equal(a, sparsify(depth, rgb, cfg, _rng(5)))
    assert not np.array_equal(a, sparsify(depth, rgb, cfg, _rng(6)))
    structured = (low_texture(depth, rgb, cfg, _rng(0)) == 0) | (
        high_gradient(depth, rgb, cfg, _rng(0)) == 0
    )
    assert not a[structured].any()
    left = ~structured
    assert 0.55 < (a[left] > 0).mean() < 0.85


def test_config_is_checked():
    with pytest.raises(ConfigError, match="keep_prob"):
        from_dict(SparsifyConfig, {"keep_prob": 1.5}, "s.yaml")
    with pytest.raises(ConfigError, match="not one of"):
        from_dict(SparsifyConfig, {"kind": "stereo"}, "s.yaml")
    with pytest.raises(ConfigError, match="odd"):
        from_dict(SparsifyConfig, {"texture_window_px": 4}, "s.yaml")
