"""The seeded scene sampler: pure function of (config, seed, index), plausible scenes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from realdata.config import ConfigError, from_dict
from synth.parts import PART_FAMILIES, build_part, sample_params
from synth.sampler import SceneConfig, sample_scene
from synth.scenes import SceneSpec


def test_same_seed_and_index_give_the_same_scene_and_json_round_trips():
    cfg = SceneConfig()
    a, b = sample_scene(cfg, 3, 7), sample_scene(cfg, 3, 7)
    assert a == b
    assert SceneSpec.from_json(a.to_json()) == a
    assert sample_scene(cfg, 3, 8) != a and sample_scene(cfg, 4, 7) != a


def test_scene_has_parts_resting_on_the_table_without_overlap_and_four_views():
    cfg = SceneConfig()
    for k in range(4):
        spec = sample_scene(cfg, 0, k)
        assert len(spec.views) >= 4
        assert cfg.parts.count[0] <= len(spec.objects) <= cfg.parts.count[1]
        meshes = []
        for obj in spec.objects:
            mesh = build_part(obj.mesh.kind, obj.mesh.params)
            mesh.apply_transform(np.asarray(obj.T_world_obj))
            assert mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-6)  # resting on z = 0
            meshes.append(mesh)
        for i in range(len(meshes)):
            for j in range(i + 1, len(meshes)):
                inter = trimesh.boolean.intersection([meshes[i], meshes[j]], engine="manifold")
                assert inter.is_empty or inter.volume < 1e-12
        for v in spec.views:
            T = np.asarray(v.T_world_cam)
            assert T[2, 3] > 0.3  # above the table
            assert T[:3, 2] @ -T[:3, 3] > 0  # looking towards the table centre


@pytest.mark.parametrize("kind", sorted(PART_FAMILIES))
def test_every_part_family_is_watertight_over_its_ranges(kind):
    rng = np.random.default_rng(0)
    for _ in range(5):
        mesh = build_part(kind, sample_params(kind, rng))
        assert mesh.is_watertight and mesh.volume > 0
        assert 0.005 < mesh.extents.max() < 0.3  # real part sizes, metres


def test_unknown_family_in_config_is_an_error():
    with pytest.raises(ConfigError, match="unknown part family 'sprocket'"):
        from_dict(SceneConfig, {"parts": {"families": ["sprocket"]}}, "test.yaml")


def test_cad_folder_parts_join_the_scenes_and_bad_files_are_reported(tmp_path, capsys):
    trimesh.creation.box((40.0, 30.0, 20.0)).export(tmp_path / "block.stl")  # millimetres
    (tmp_path / "broken.stl").write_bytes(b"")
    cfg = from_dict(
        SceneConfig,
        {"parts": {"families": ["washer"], "count": [4, 4], "cad_folder": str(tmp_path)}},
        "test",
    )
    kinds = [o.mesh.kind for k in range(3) for o in sample_scene(cfg, 0, k).objects]
    assert "cad" in kinds and "washer" in kinds
    cad = next(o for k in range(3) for o in sample_scene(cfg, 0, k).objects if o.mesh.kind == "cad")
    assert cad.mesh.path.endswith("block.stl") and cad.mesh.params == {"units_m": 0.001}
    assert "broken.stl" in capsys.readouterr().err
