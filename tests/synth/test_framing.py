"""Scenes framed on the parts: the rig's ``target: parts`` and the pile presets."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from realdata.config import ConfigError, from_dict, load_config
from realdata.frames import load_frame, read_manifest
from synth.parts import PART_FAMILIES, build_mesh
from synth.placement import PartsConfig
from synth.render import SynthConfig
from synth.rigs import RigConfig
from synth.sampler import SceneConfig, part_spheres, parts_centre, sample_scene

ROOT = Path(__file__).resolve().parents[2]
PILE = ROOT / "configs" / "synth" / "pile.yaml"
HELDOUT = ROOT / "configs" / "synth" / "pile_heldout.yaml"
FAMILIES = ("l_bracket", "hex_nut", "washer", "flange", "shaft")


def test_target_parts_moves_only_the_views_onto_the_parts_centroid():
    cfg = SceneConfig(
        parts=PartsConfig(families=FAMILIES, count=(4, 6), clutter=1.0),
        rig=RigConfig(target_jitter_m=0.0),
    )
    aimed = dataclasses.replace(cfg, rig=dataclasses.replace(cfg.rig, target="parts"))
    table, parts = sample_scene(cfg, 0, 1), sample_scene(aimed, 0, 1)
    assert dataclasses.replace(parts, views=table.views) == table  # nothing else moved
    centre = parts_centre(parts.objects)
    assert centre[2] > 0.005  # a heap's middle, above the table
    for vt, vp in zip(table.views, parts.views, strict=True):
        Tt, Tp = np.asarray(vt.T_world_cam), np.asarray(vp.T_world_cam)
        # The same direction and distance, from the centroid instead of the table centre.
        np.testing.assert_allclose(Tp[:3, 3] - centre, Tt[:3, 3], atol=1e-9)
        np.testing.assert_allclose(Tp[:3, :3], Tt[:3, :3], atol=1e-9)


def test_target_parts_needs_the_capture_protocol_off():
    with pytest.raises(ConfigError, match="rig.target 'parts' needs protocol.enabled false"):
        from_dict(SceneConfig, {"rig": {"target": "parts"}, "protocol": {"enabled": True}}, "t")
    with pytest.raises(ConfigError, match="target"):
        from_dict(SceneConfig, {"rig": {"target": "pile"}}, "t")


def test_pile_presets_differ_only_in_disjoint_families_that_cover_the_industrial_ones():
    pile, held = load_config(SynthConfig, PILE), load_config(SynthConfig, HELDOUT)
    train, test = set(pile.scene.parts.families), set(held.scene.parts.families)
    assert not train & test
    assert train | test == set(PART_FAMILIES) - {"box"}
    assert len(test) == 4
    parts = dataclasses.replace(held.scene.parts, families=pile.scene.parts.families)
    scene = dataclasses.replace(held.scene, parts=parts)
    assert dataclasses.replace(held, name=pile.name, scene=scene) == pile


def test_pile_scenes_have_their_part_count_and_views_aimed_at_the_heap():
    cfg = load_config(SynthConfig, PILE).scene
    lo, hi = cfg.parts.count
    for k in range(2):
        spec = sample_scene(cfg, 0, k)
        assert lo <= len(spec.objects) <= hi
        tops = []
        for obj in spec.objects:
            mesh = build_mesh(obj.mesh).copy()
            mesh.apply_transform(np.asarray(obj.T_world_obj))
            tops.append(mesh.bounds[1, 2])
        assert sum(t > 0.05 for t in tops) >= 3  # parts on parts: a heap, not a spread
        centre = parts_centre(spec.objects)
        for view in spec.views:
            T = np.asarray(view.T_world_cam)
            offset = centre - T[:3, 3]
            dist = np.linalg.norm(offset)
            jitter = np.sqrt(2) * cfg.rig.target_jitter_m
            assert cfg.rig.distance_m[0] - jitter <= dist <= 1.0  # backed off, never nearer
            # every part's bounding sphere clears the minimum range (sensor's 0.3 m)
            for c, r in part_spheres(spec.objects):
                assert np.linalg.norm(T[:3, 3] - c) - r >= cfg.rig.min_range_m - 1e-6
            assert T[2, 3] > max(tops)  # above the whole heap
            # The centroid is on the optical axis, up to the look-at jitter.
            assert np.degrees(np.arccos(offset @ T[:3, 2] / dist)) < 5.0


@pytest.mark.blender
def test_synth_render_of_the_pile_preset_is_mostly_parts(tmp_path):
    out = tmp_path / "pile"
    tiny = ["scene.rig.width=64", "scene.rig.height=36", "render.samples=2", "render.denoise=false"]
    proc = subprocess.run(
        [str(Path(sys.executable).parent / "synth"), "render", "--config", str(PILE),
         "--out", str(out), "--scenes", "1", "--seed", "0", "--workers", "1", "--set", *tiny],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["frames"] == 4
    shares = []
    for rec in read_manifest(out):
        frame = load_frame(out, rec, extras=("instance",))
        valid = frame.depth_gt > 0
        assert valid.mean() > 0.5
        shares.append((valid & (frame.extras["instance"] > 0)).sum() / valid.sum())
    # bench/results/framing.md measures the preset over many scenes at 320x180; this scene's
    # four views average about 0.4 there.
    assert np.mean(shares) >= 0.3 and min(shares) > 0.15, shares


def test_min_range_moves_only_the_distance_of_views_that_come_too_near():
    from synth.rigs import clear_distance

    target, up = np.zeros(3), np.array([0.0, 0.0, 1.0])
    sphere = [(np.array([0.0, 0.0, 0.1]), 0.05)]  # top at 0.15 m
    assert clear_distance(target, up, 0.6, sphere, 0.33) == 0.6  # already clear
    d = clear_distance(target, up, 0.3, sphere, 0.33)
    assert d == pytest.approx(0.1 + 0.05 + 0.33, abs=1e-5)
    cfg = load_config(SynthConfig, PILE).scene
    off = dataclasses.replace(cfg, rig=dataclasses.replace(cfg.rig, min_range_m=0.0))
    a, b = sample_scene(cfg, 0, 0), sample_scene(off, 0, 0)
    assert a.objects == b.objects and a.lights == b.lights
    for va, vb in zip(a.views, b.views, strict=True):
        Ta, Tb = np.asarray(va.T_world_cam), np.asarray(vb.T_world_cam)
        np.testing.assert_allclose(Ta[:3, :3], Tb[:3, :3], atol=1e-9)  # same line of sight
        centre = parts_centre(a.objects)
        assert np.linalg.norm(Ta[:3, 3] - centre) >= np.linalg.norm(Tb[:3, 3] - centre) - 1e-9
