"""Classical depth completers: contract, accuracy on synthetic surfaces, and the known traps."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.linalg

from model.completers import (
    COMPLETERS,
    FILLS,
    Completer,
    check_fill,
    colorization_fill,
    fill_channels,
    fill_depth,
    fill_stack,
    get_completer,
    ip_basic_fill,
    joint_bilateral_fill,
    nearest_fill,
    telea_fill,
)
from model.completers.base import resize_depth_area
from model.completers.colorization import dissection_order
from model.network.config import ModelConfig

NAMES = [
    "input",
    "nearest",
    "telea",
    "ip_basic",
    "colorization",
    "colorization_half",
    "joint_bilateral",
]
FILLING = [n for n in NAMES if n != "input"]
KEEPS_VALID = [n for n in NAMES if n != "ip_basic"]  # IP-Basic blurs measured pixels


def disks(h: int, w: int, centres_radii) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    out = np.zeros((h, w), bool)
    for cy, cx, r in centres_radii:
        out |= (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
    return out


def tilted_plane(h: int = 48, w: int = 64) -> np.ndarray:
    """(H, W) float32 m: a plane at ~1 m, 1 mm/px along x and 0.5 mm/px along y."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    return (0.95 + 0.001 * xx + 0.0005 * yy).astype(np.float32)


@pytest.fixture
def plane_scene():
    """rgb (noisy uniform grey), gt, raw (small round holes, ~8% of pixels), holes mask."""
    rng = np.random.default_rng(0)
    gt = tilted_plane()
    holes = disks(*gt.shape, [(10, 12, 3), (30, 40, 4), (20, 55, 2), (38, 10, 3)])
    rgb = np.clip(rng.normal(128, 3, (*gt.shape, 3)), 0, 255).astype(np.uint8)
    raw = np.where(holes, 0.0, gt).astype(np.float32)
    return rgb, gt, raw, holes


@pytest.fixture
def step_scene():
    """Two levels (0.8 m left, 1.0 m right) with a matching colour edge at x = 32 and a
    full-height hole band x in [20, 36) straddling it, closer to the right side."""
    rng = np.random.default_rng(1)
    h, w, edge = 40, 64, 32
    xx = np.mgrid[0:h, 0:w][1]
    gt = np.where(xx < edge, 0.8, 1.0).astype(np.float32)
    rgb = np.where((xx < edge)[..., None], 50, 200).astype(np.float64)
    rgb = np.clip(rgb + rng.normal(0, 2, (h, w, 3)), 0, 255).astype(np.uint8)
    holes = (xx >= 20) & (xx < 36)
    raw = np.where(holes, 0.0, gt).astype(np.float32)
    return rgb, gt, raw, holes


def run(name: str, rgb, raw, **params) -> np.ndarray:
    completer = get_completer(name, **params)
    return completer.complete(rgb, raw, None)


# --------------------------------------------------------------------------- contract


@pytest.mark.parametrize("name", NAMES)
def test_output_contract(name, plane_scene):
    rgb, _, raw, _ = plane_scene
    out = run(name, rgb, raw)
    assert out.shape == raw.shape and out.dtype == np.float32
    assert np.isfinite(out).all() and (out >= 0).all()


@pytest.mark.parametrize("name", NAMES)
def test_all_invalid_gives_zeros(name):
    rgb = np.full((16, 20, 3), 90, np.uint8)
    out = run(name, rgb, np.zeros((16, 20), np.float32))
    assert out.shape == (16, 20) and out.dtype == np.float32 and not out.any()


@pytest.mark.parametrize("name", KEEPS_VALID)
def test_valid_pixels_kept_exactly(name, plane_scene):
    rgb, _, raw, holes = plane_scene
    out = run(name, rgb, raw)
    np.testing.assert_array_equal(out[~holes], raw[~holes])


def test_nan_and_negative_inputs_are_invalid(plane_scene):
    rgb, _, raw, holes = plane_scene
    raw = raw.copy()
    raw[0, 0], raw[0, 1] = np.nan, -1.0
    for name in FILLING:
        out = run(name, rgb, raw)
        assert np.isfinite(out).all() and (out >= 0).all(), name


# --------------------------------------------------------------------------- accuracy

# Worst mean abs error on the holes (m) of a 1 mm/px plane with holes of radius <= 4 px.
PLANE_HOLE_MAE = {
    "nearest": 3e-3,
    "telea": 2e-3,
    "ip_basic": 4e-3,
    "colorization": 1e-3,
    "colorization_half": 1e-3,
    "joint_bilateral": 2e-3,
}


@pytest.mark.parametrize("name", FILLING)
def test_plane_holes_filled_with_small_error(name, plane_scene):
    rgb, gt, raw, holes = plane_scene
    out = run(name, rgb, raw)
    err = np.abs(out - gt)[holes]
    empty = np.abs(raw - gt)[holes]
    assert err.mean() < PLANE_HOLE_MAE[name], (name, err.mean())
    assert err.max() < 10e-3
    assert err.mean() < 0.01 * empty.mean()


@pytest.mark.parametrize("name", ["colorization", "colorization_half", "joint_bilateral"])
def test_rgb_guided_fill_respects_colour_edge(name, step_scene):
    rgb, gt, raw, holes = step_scene
    guided = np.abs(run(name, rgb, raw) - gt)[holes].mean()
    nearest = np.abs(nearest_fill(raw) - gt)[holes].mean()
    # Nearest fill takes the right side's 1.0 m for hole columns 28..31 (true 0.8 m).
    assert nearest > 0.04
    assert guided < 0.25 * nearest, (guided, nearest)


def test_colorization_at_half_scale_is_the_coarse_solve_resized_back(step_scene):
    """scale 0.5: the full-scale solve of the area-resized frame, bilinear into the holes."""
    rgb, _, raw, holes = step_scene
    h, w = raw.shape
    half = colorization_fill(rgb, raw, scale=0.5)
    coarse = colorization_fill(
        cv2.resize(rgb, (w // 2, h // 2), interpolation=cv2.INTER_AREA),
        resize_depth_area(raw, (w // 2, h // 2)),
    )
    want = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR)
    np.testing.assert_allclose(half[holes], want[holes], atol=1e-6)
    np.testing.assert_array_equal(half[~holes], raw[~holes])
    assert not np.allclose(half[holes], colorization_fill(rgb, raw)[holes], atol=1e-4)
    np.testing.assert_array_equal(get_completer("colorization_half").complete(rgb, raw, None), half)
    with pytest.raises(ValueError, match="scale"):
        colorization_fill(rgb, raw, scale=0.0)


def test_nearest_fill_1d():
    d = np.array([[0, 2.0, 0, 0, 5.0]], np.float32)
    np.testing.assert_array_equal(nearest_fill(d), [[2, 2, 2, 5, 5]])


def test_joint_bilateral_fills_a_hole_wider_than_its_window():
    gt = tilted_plane(64, 96)
    holes = disks(64, 96, [(32, 48, 20)])
    rgb = np.full((64, 96, 3), 120, np.uint8)
    raw = np.where(holes, 0.0, gt).astype(np.float32)
    out = joint_bilateral_fill(rgb, raw, radius_px=2, levels=4)
    assert (out > 0).all()
    assert np.abs(out - gt)[holes].max() < 0.02


def test_joint_bilateral_last_resort_is_nearest():
    raw = np.zeros((20, 30), np.float32)
    raw[3, 4] = 0.7
    out = joint_bilateral_fill(np.zeros((20, 30, 3), np.uint8), raw, radius_px=1, levels=0)
    np.testing.assert_allclose(out, 0.7, rtol=1e-6)


# --------------------------------------------------------------------------- colorization


def toolbox_colorization(rgb: np.ndarray, depth: np.ndarray, alpha: float) -> np.ndarray:
    """Loop-for-loop port of NYU toolbox fill_depth_colorization.m (full H*W system)."""
    h, w = depth.shape
    gray = rgb.astype(np.float64) @ np.array([0.2989, 0.5870, 0.1140]) / 255.0
    known = depth > 0
    rows, cols, vals = [], [], []
    for i in range(h):
        for j in range(w):
            nbs = [
                (ii, jj)
                for ii in range(max(0, i - 1), min(i + 2, h))
                for jj in range(max(0, j - 1), min(j + 2, w))
                if (ii, jj) != (i, j)
            ]
            g = np.array([gray[p] for p in nbs])
            c_var = np.mean((np.append(g, gray[i, j]) - np.mean(np.append(g, gray[i, j]))) ** 2)
            csig = c_var * 0.6
            mgv = np.min((g - gray[i, j]) ** 2)
            csig = max(csig, -mgv / np.log(0.01), 2e-6)
            wts = np.exp(-((g - gray[i, j]) ** 2) / csig)
            wts /= wts.sum()
            for (ii, jj), wt in zip(nbs, wts, strict=True):
                rows.append(i * w + j)
                cols.append(ii * w + jj)
                vals.append(-wt)
            rows.append(i * w + j)
            cols.append(i * w + j)
            vals.append(1.0 + alpha * known[i, j])
    a = scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(h * w, h * w))
    b = (alpha * known * depth).ravel().astype(np.float64)
    x = scipy.sparse.linalg.spsolve(a.tocsc(), b).reshape(h, w)
    return np.where(known, depth, x).astype(np.float32)


def _lu_fill(ys: np.ndarray, xs: np.ndarray, order: np.ndarray) -> int:
    """Nonzeros of L + U of an 8-neighbour system on the pixels, factored in ``order``."""
    ys, xs = ys[order], xs[order]
    index = {(y, x): i for i, (y, x) in enumerate(zip(ys.tolist(), xs.tolist(), strict=True))}
    rows, cols = [], []
    for i, (y, x) in enumerate(zip(ys.tolist(), xs.tolist(), strict=True)):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                j = index.get((y + dy, x + dx))
                if j is not None:
                    rows.append(i)
                    cols.append(j)
    vals = np.where(np.array(rows) == np.array(cols), 9.0, -1.0)
    a = scipy.sparse.csc_matrix((vals, (rows, cols)), shape=(len(ys),) * 2)
    lu = scipy.sparse.linalg.splu(a, permc_spec="NATURAL", diag_pivot_thresh=0.0)
    return lu.L.nnz + lu.U.nnz


def test_dissection_order_puts_the_dividing_line_last_and_fills_in_less():
    ys, xs = np.nonzero(np.ones((20, 31), bool))
    order = dissection_order(ys, xs)
    assert sorted(order.tolist()) == list(range(20 * 31))
    # the box is wider than tall: its first dividing line is the middle column, last
    np.testing.assert_array_equal(xs[order[-20:]], 15)
    assert set(ys[order[-20:]].tolist()) == set(range(20))
    # an irregular set (a hole and the band round it): less fill than row by row
    rng = np.random.default_rng(0)
    holes = np.zeros((60, 70), np.uint8)
    for _ in range(6):
        cv2.circle(holes, (int(rng.integers(0, 70)), int(rng.integers(0, 60))), 9, 1, -1)
    ys, xs = np.nonzero(cv2.dilate(holes, np.ones((11, 11), np.uint8)))
    order = dissection_order(ys, xs)
    assert sorted(order.tolist()) == list(range(len(ys)))
    assert _lu_fill(ys, xs, order) < 0.7 * _lu_fill(ys, xs, np.arange(len(ys)))
    assert len(dissection_order(np.zeros(0, int), np.zeros(0, int))) == 0


def test_colorization_matches_the_toolbox_system():
    rng = np.random.default_rng(2)
    h, w = 14, 40
    gt = tilted_plane(h, w) + np.where(np.arange(w) < 20, 0.0, 0.1).astype(np.float32)
    rgb = np.clip(rng.normal(100, 20, (h, w, 3)), 0, 255).astype(np.uint8)
    raw = gt + rng.normal(0, 2e-3, gt.shape).astype(np.float32)
    raw[disks(h, w, [(7, 19, 4), (3, 35, 2)])] = 0
    ref = toolbox_colorization(rgb, raw, alpha=1.0)
    # A 10 px band (tol 1e-3) is exact to ~1e-3 of the valid pixels' deviations (~mm), the
    # default 5 px (tol 0.05) to 5%; a 1 px band (tol 0.5) is not.
    np.testing.assert_allclose(colorization_fill(rgb, raw, tol=1e-3), ref, atol=1e-6)
    np.testing.assert_allclose(colorization_fill(rgb, raw), ref, atol=1e-5)
    assert np.abs(colorization_fill(rgb, raw, tol=0.5) - ref).max() > 1e-4
    np.testing.assert_allclose(
        colorization_fill(rgb, raw, alpha=0.5, tol=1e-12),
        toolbox_colorization(rgb, raw, alpha=0.5),
        atol=1e-6,
    )
    # SuperLU's own minimum-degree order: the same system, the same solution
    np.testing.assert_allclose(
        colorization_fill(rgb, raw, ordering="minimum_degree"),
        colorization_fill(rgb, raw),
        atol=1e-7,
    )
    with pytest.raises(ValueError, match="ordering"):
        colorization_fill(rgb, raw, ordering="amd")


# --------------------------------------------------------------------------- traps


def test_telea_in_millimetres_avoids_float_metre_inpaint(plane_scene):
    _, gt, raw, holes = plane_scene
    mask = holes.astype(np.uint8)
    float_metres = cv2.inpaint(raw, mask, 5, cv2.INPAINT_TELEA)
    ours = telea_fill(raw, radius_px=5)
    err_float = np.abs(float_metres - gt)[holes]
    err_ours = np.abs(ours - gt)[holes]
    # cv2.inpaint on float32 metres is off by decimetres (and can go negative) on a 1 m plane.
    assert err_float.mean() > 0.1
    assert err_ours.mean() < 2e-3 and err_ours.max() < 5e-3
    # The same Telea on float32 millimetres is as good: the trap is the unit, not the dtype.
    float_mm = cv2.inpaint(raw * 1000, mask, 5, cv2.INPAINT_TELEA) / 1000
    assert np.abs(float_mm - gt)[holes].mean() < 2e-3


def test_ip_basic_small_max_depth_averages_empty_pixels_in():
    gt = tilted_plane(64, 96)
    big_hole = disks(64, 96, [(32, 48, 16)])  # wider than IP-Basic's dilations reach
    raw = np.where(big_hole, 0.0, gt).astype(np.float32)
    kitti = ip_basic_fill(raw)  # max_depth = 100
    small = ip_basic_fill(raw, max_depth=2.0)
    scaled = ip_basic_fill(raw, scale=50.0)
    # The hole's rim, filled by the dilations in both runs: the bilateral step mixes the empty
    # core (inverted 0) into the inverted ~1.0 m of the small run, pushing depth up.
    rim = (kitti > 0) & (small > 0) & big_hole
    err_kitti = np.abs(kitti - gt)[rim]
    err_small = (small - gt)[rim]
    assert rim.sum() > 100
    assert err_kitti.max() < 10e-3 and err_kitti.mean() < 4e-3
    assert err_small.mean() > 0.03 and err_small.max() > 0.2
    # ... and it "fills" empty-core pixels that the default leaves 0, with depths near 2 m.
    extra = (kitti == 0) & (small > 0)
    assert extra.any() and (small[extra] - gt[extra]).min() > 0.3
    # Scaling the input into KITTI-like numbers instead of lowering max_depth is harmless.
    np.testing.assert_allclose(scaled, kitti, atol=1e-4)


# --------------------------------------------------------------------------- registry, errors


def test_registry_names_and_fills():
    assert sorted(COMPLETERS) == sorted(NAMES)
    for name in NAMES:
        c = get_completer(name)
        assert c.name == name and isinstance(c, COMPLETERS[name])
        assert callable(c.complete)
    assert FILLS == ("none", *FILLING)
    c: Completer = get_completer("telea", radius_px=3)
    assert c.radius_px == 3


def test_fill_depth(plane_scene):
    rgb, _, raw, _ = plane_scene
    none = fill_depth("none", rgb, raw)
    np.testing.assert_array_equal(none, raw)
    assert none is not raw
    measured = raw > 0
    for name in FILLING:
        # the holes as the completer fills them, the measured pixels as measured
        want = np.where(measured, raw, run(name, rgb, raw))
        np.testing.assert_array_equal(fill_depth(name, rgb, raw), want)
    # ip_basic changes measured pixels (dilation, blur): the fill keeps them
    assert not np.array_equal(run("ip_basic", rgb, raw)[measured], raw[measured])


def test_fill_depth_mean(plane_scene):
    """``a+b`` is the pixelwise mean of the two fills in the holes, the measurement elsewhere."""
    rgb, _, raw, _ = plane_scene
    measured = raw > 0
    nn, jb = fill_depth("nearest", rgb, raw), fill_depth("joint_bilateral", rgb, raw)
    assert np.abs(nn - jb)[~measured].max() > 1e-3  # the two differ, so the mean is a test
    both = fill_depth("nearest+joint_bilateral", rgb, raw)
    assert both.dtype == np.float32
    np.testing.assert_allclose(both[~measured], 0.5 * (nn + jb)[~measured], atol=1e-6)
    np.testing.assert_array_equal(both[measured], raw[measured])
    for bad, why in [
        ("nearest+bogus", r"'bogus'"),
        ("none+nearest", "distinct filling"),
        ("nearest+nearest", "distinct filling"),
    ]:
        with pytest.raises(ValueError, match=why):
            check_fill(bad)
    pair = fill_stack("nearest|joint_bilateral", rgb, raw)
    assert pair.shape == (2, *raw.shape) and pair.dtype == np.float32
    np.testing.assert_array_equal(pair[0], nn)
    np.testing.assert_array_equal(pair[1], jb)
    np.testing.assert_array_equal(fill_depth("nearest|joint_bilateral", rgb, raw), both)
    names = ("nearest", "nearest+telea", "nearest|telea", "nearest|telea|joint_bilateral")
    assert [fill_channels(n) for n in names] == [1, 1, 2, 3]
    three = fill_stack("nearest|telea|joint_bilateral", rgb, raw)
    assert three.shape == (3, *raw.shape)
    np.testing.assert_array_equal(three[[0, 2]], pair)
    np.testing.assert_array_equal(three[1], fill_depth("telea", rgb, raw))
    for bad, why in [
        ("nearest|telea+colorization", "unknown fill"),
        ("nearest|telea|nearest", "distinct filling"),
        ("nearest|telea|colorization|ip_basic|joint_bilateral", "2 to 4 completers"),
    ]:
        with pytest.raises(ValueError, match=why):
            check_fill(bad)
    assert ModelConfig(fill="nearest+joint_bilateral").fill == "nearest+joint_bilateral"
    with pytest.raises(ValueError, match="'bogus'"):
        ModelConfig(fill="joint_bilateral+bogus")


def test_unknown_names():
    with pytest.raises(ValueError, match=r"'bogus'.*colorization.*joint_bilateral"):
        get_completer("bogus")
    with pytest.raises(ValueError, match=r"'input'.*known: none, nearest"):
        fill_depth("input", np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2), np.float32))


def test_input_validation():
    rgb = np.zeros((8, 8, 3), np.uint8)
    depth = np.zeros((8, 8), np.float32)
    with pytest.raises(ValueError, match="floating"):
        nearest_fill(np.zeros((8, 8), np.uint16))
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        telea_fill(np.zeros((8, 8, 1), np.float32))
    with pytest.raises(ValueError, match=r"\(8, 8, 3\)"):
        colorization_fill(np.zeros((8, 9, 3), np.uint8), depth)
    with pytest.raises(ValueError, match="uint8"):
        joint_bilateral_fill(rgb.astype(np.float32), depth)
    with pytest.raises(ValueError, match="blur_type"):
        ip_basic_fill(depth, blur_type="box")
    with pytest.raises(ValueError, match="alpha"):
        colorization_fill(rgb, depth, alpha=0.0)
