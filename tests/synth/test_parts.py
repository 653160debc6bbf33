"""The procedural part library: every family valid over its ranges, documented, deterministic."""

from __future__ import annotations

import numpy as np
import pytest

import synth.parts as parts
from synth.parts import (
    PART_FAMILIES,
    PART_RANGES,
    build_mesh,
    build_part,
    constrain_params,
    sample_params,
)
from synth.scenes import MeshSpec

MAX_FACES = 20_000


def check_solid(kind: str, params: dict) -> None:
    for name, (lo, hi) in PART_RANGES[kind].items():
        assert lo - 1e-12 <= params[name] <= hi + 1e-12, (kind, name, params[name])
    mesh = build_part(kind, params)  # raises unless watertight with positive volume
    assert mesh.is_watertight and mesh.volume > 0, (kind, params)
    assert mesh.body_count == 1, (kind, params)  # one piece
    assert 0.005 < mesh.extents.max() < 0.3, (kind, params)  # real part sizes, metres
    assert mesh.extents.min() > 0.0005, (kind, params)
    assert len(mesh.faces) < MAX_FACES, (kind, len(mesh.faces))
    np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-9)  # centred


def corner(kind: str, pick) -> dict:
    """Parameters at a corner of the family's range box, after the family's constraints."""
    raw = {name: float(r[pick(i)]) for i, (name, r) in enumerate(PART_RANGES[kind].items())}
    return constrain_params(kind, raw)


def test_there_are_at_least_twelve_industrial_families_each_with_ranges():
    assert set(PART_FAMILIES) == set(PART_RANGES)
    assert len(set(PART_FAMILIES) - {"box"}) >= 12
    for kind, ranges in PART_RANGES.items():
        assert ranges, kind
        for name, (lo, hi) in ranges.items():
            assert lo <= hi, (kind, name)


@pytest.mark.parametrize("kind", sorted(PART_FAMILIES))
def test_every_family_is_a_valid_solid_over_random_draws(kind):
    rng = np.random.default_rng(123)
    for _ in range(20):
        check_solid(kind, sample_params(kind, rng))


@pytest.mark.parametrize("kind", sorted(PART_FAMILIES))
def test_every_family_is_valid_at_the_corners_of_its_ranges(kind):
    n = len(PART_RANGES[kind])
    check_solid(kind, corner(kind, lambda i: 0))  # all minima
    check_solid(kind, corner(kind, lambda i: 1))  # all maxima
    rng = np.random.default_rng(7)
    for _ in range(6):  # mixed corners
        bits = rng.integers(0, 2, n)
        check_solid(kind, corner(kind, lambda i, bits=bits: int(bits[i])))


@pytest.mark.parametrize("kind", sorted(PART_FAMILIES))
def test_same_params_give_the_same_mesh(kind):
    p = sample_params(kind, np.random.default_rng(5))
    assert sample_params(kind, np.random.default_rng(5)) == p
    a, b = build_part(kind, dict(p)), build_part(kind, dict(p))
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)


def test_draws_of_the_first_families_are_unchanged():
    # The demo dataset was drawn with these: one uniform per parameter, in range order.
    rng = np.random.default_rng(0)
    got = [sample_params(k, rng) for k in ["l_bracket", "hex_nut", "washer", "flange", "shaft"]]
    want = [
        {"width": 0.06184808436607272, "leg": 0.05618720282583222,
         "thickness": 0.004163894095744779, "hole_d": 0.006099165813171175},
        {"across_flats": 0.049211377415208445, "height": 0.0329933782773876,
         "bore_d": 0.02291944396380924},
        {"outer_d": 0.08376979365903992, "inner_d": 0.02587249982930846,
         "thickness": 0.007675362118938841},
        {"outer_d": 0.12895121324729195, "bore_d": 0.020041077502552223,
         "thickness": 0.014001829936112986, "hub_d": 0.04550378362958196,
         "hub_h": 0.020944831696449163, "bolts": 5.0, "bolt_d": 0.009452715689399547},
        {"diameter": 0.02174630196448365, "length": 0.10397695124299078,
         "collar_d": 0.04134030831796488, "collar_l": 0.01028319671145463},
    ]  # fmt: skip
    assert [list(g) for g in got] == [list(w) for w in want]  # same keys, same order
    for g, w in zip(got, want, strict=True):
        assert g == pytest.approx(w, rel=1e-12)


def test_ranges_are_documented_in_the_module_and_each_family_states_its_parameters():
    assert parts.ranges_table() in parts.__doc__
    for kind, fn in PART_FAMILIES.items():
        assert kind in parts.__doc__
        assert fn.__doc__, kind
    for kind in set(PART_FAMILIES) - {"box", "l_bracket", "hex_nut", "washer", "flange", "shaft"}:
        for name in PART_RANGES[kind]:
            assert f"``{name}``" in PART_FAMILIES[kind].__doc__, (kind, name)


def test_counts_are_whole_numbers():
    rng = np.random.default_rng(1)
    for kind in PART_FAMILIES:
        for _ in range(5):
            p = sample_params(kind, rng)
            for name in parts.COUNT_PARAMS & p.keys():
                assert p[name] == round(p[name]), (kind, name, p[name])


def test_unknown_family_is_an_error():
    with pytest.raises(KeyError, match="unknown part family 'sprocket'"):
        build_part("sprocket", {})
    with pytest.raises(KeyError, match="unknown part family 'sprocket'"):
        sample_params("sprocket", np.random.default_rng(0))
    with pytest.raises(KeyError, match="unknown part family 'sprocket'"):
        build_mesh(MeshSpec("sprocket", {}))


def test_build_mesh_builds_a_family_spec_like_build_part():
    p = sample_params("spur_gear", np.random.default_rng(2))
    a, b = build_mesh(MeshSpec("spur_gear", p)), build_part("spur_gear", p)
    np.testing.assert_array_equal(a.vertices, b.vertices)
