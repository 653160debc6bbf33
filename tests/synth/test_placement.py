"""Placement: piles of parts that touch support and never interpenetrate; the capture protocol."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from synth.parts import build_mesh, sample_params
from synth.placement import (
    PartsConfig,
    _vertical_hits,
    free_spot,
    overlap_volume,
    place_parts,
    probe_points,
    resting_pose,
)
from synth.sampler import ProtocolConfig, SceneConfig, sample_scene
from synth.scenes import MeshSpec, matrix4

FAMILIES = ("l_bracket", "hex_nut", "washer", "flange", "shaft")


def world_meshes(placed):
    out = []
    for spec, T in placed:
        m = build_mesh(spec)
        m.apply_transform(np.asarray(T))
        out.append(m)
    return out


def vertical_gap(a, b) -> float:
    """Smallest vertical distance between a (above) and b (below), along rays both ways."""
    down = _vertical_hits(b, probe_points(a), up=False)
    up = _vertical_hits(a, probe_points(b), up=True)
    return float(min(down.min(), up.min()))


@pytest.mark.parametrize("seed", [0, 2])
def test_a_pile_touches_support_and_does_not_interpenetrate(seed):
    cfg = PartsConfig(families=FAMILIES, count=(6, 6), clutter=1.0)
    placed = place_parts(cfg, np.random.default_rng(seed))
    assert len(placed) == 6  # pile parts are never left out
    meshes = world_meshes(placed)
    for i in range(6):
        for j in range(i + 1, 6):
            assert overlap_volume(meshes[i], meshes[j]) < 1e-9
    for i, m in enumerate(meshes):
        lowest = m.bounds[0, 2]
        assert lowest > -1e-6  # never below the table
        if lowest > 1e-6:  # not on the table: resting on another part, within 1 mm
            assert min(vertical_gap(m, o) for j, o in enumerate(meshes) if j != i) < 1e-3
    assert max(m.bounds[0, 2] for m in meshes) > 1e-3  # a pile, not a spread


def test_clutter_zero_is_the_spread_placement_of_before():
    cfg = PartsConfig(families=FAMILIES, count=(3, 6), spread_m=0.14)
    for seed in range(3):
        placed = place_parts(cfg, np.random.default_rng(seed))
        # The placement before piles: choice, params, stable pose, free spot, per part.
        rng = np.random.default_rng(seed)
        n = int(rng.integers(3, 7))
        circles, old = [], []
        for _ in range(n):
            kind = FAMILIES[int(rng.integers(len(FAMILIES)))]
            spec = MeshSpec(kind, sample_params(kind, rng))
            mesh = build_mesh(spec)
            T = resting_pose(mesh, rng)
            radius = float(
                np.linalg.norm(trimesh.transform_points(mesh.vertices, T)[:, :2], axis=1).max()
            )
            c = free_spot(radius, circles, cfg.spread_m, rng)
            if c is None:
                continue
            circles.append((c, radius))
            T = T.copy()
            T[:2, 3] += c
            old.append((spec, matrix4(T)))
        assert placed == old
        assert all(abs(m.bounds[0, 2]) < 1e-6 for m in world_meshes(placed))


def test_clutter_out_of_range_is_an_error():
    with pytest.raises(ValueError, match="clutter"):
        PartsConfig(clutter=1.5)


def protocol_config(**parts) -> SceneConfig:
    return SceneConfig(
        parts=PartsConfig(families=FAMILIES, count=(3, 4), **parts),
        protocol=ProtocolConfig(enabled=True, poses=4),
    )


def test_protocol_groups_share_objects_and_views_and_differ_in_poses():
    cfg = protocol_config()
    specs = [sample_scene(cfg, 0, k) for k in range(5)]
    first = specs[0]
    for s in specs[1:4]:
        assert [(o.mesh, o.material) for o in s.objects] == [
            (o.mesh, o.material) for o in first.objects
        ]
        assert s.views == first.views and s.table == first.table and s.lights == first.lights
        assert [o.T_world_obj for o in s.objects] != [o.T_world_obj for o in first.objects]
    assert len({tuple(o.T_world_obj for o in s.objects) for s in specs[:4]}) == 4
    assert [s.scene_id for s in specs] == [f"scene_{k:06d}" for k in range(5)]
    nxt = specs[4]  # a new group: other objects, other rig
    assert [o.mesh for o in nxt.objects] != [o.mesh for o in first.objects]
    assert nxt.views != first.views
    assert sample_scene(cfg, 0, 2) == specs[2]  # determinism
    for s in specs:
        meshes = world_meshes([(o.mesh, o.T_world_obj) for o in s.objects])
        assert all(abs(m.bounds[0, 2]) < 1e-6 for m in meshes)


def test_protocol_off_by_default_keeps_scenes():
    cfg = SceneConfig(parts=PartsConfig(families=FAMILIES, count=(3, 4)))
    on = dataclasses.replace(cfg, protocol=ProtocolConfig(enabled=False, poses=4))
    assert sample_scene(cfg, 1, 5) == sample_scene(on, 1, 5)
