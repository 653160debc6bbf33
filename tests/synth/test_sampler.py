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


def test_room_is_drawn_last_and_only_when_asked_for():
    """``room.probability`` 0 draws nothing (scenes and their JSON as before); 1 adds a floor
    below the table and four walls that enclose every camera and light by 0.3 m, and leaves
    the rest of the scene as it was; in capture-protocol mode too."""
    import dataclasses

    from synth.sampler import ProtocolConfig, RoomConfig

    base = SceneConfig()
    room = RoomConfig(probability=1.0, floor_drop_m=(0.7, 0.9), wall_gap_m=(0.2, 1.5))
    for cfg in (base, dataclasses.replace(base, protocol=ProtocolConfig(enabled=True))):
        for k in range(3):
            a = sample_scene(cfg, 5, k)
            assert a.backdrop == () and "backdrop" not in a.to_dict()
            b = sample_scene(dataclasses.replace(cfg, room=room), 5, k)
            assert dataclasses.replace(b, backdrop=()) == a
            assert SceneSpec.from_json(b.to_json()) == b
            floor, *walls = b.backdrop
            assert len(walls) == 4
            top = floor.centre[2] + floor.size[2] / 2
            assert -0.9 <= top <= -0.7
            lo_x = walls[0].centre[0] + walls[0].size[0] / 2  # inner faces
            hi_x = walls[1].centre[0] - walls[1].size[0] / 2
            lo_y = walls[2].centre[1] + walls[2].size[1] / 2
            hi_y = walls[3].centre[1] - walls[3].size[1] / 2
            tx, ty = np.array(cfg.table_size_m) / 2
            assert lo_x <= -tx - 0.2 and hi_x >= tx + 0.2 and lo_y <= -ty - 0.2 and hi_y >= ty + 0.2
            pts = [np.asarray(v.T_world_cam)[:3, 3] for v in b.views]
            pts += [np.asarray(li.position) for li in b.lights]
            for x, y, z in pts:
                assert lo_x + 0.3 - 1e-9 <= x <= hi_x - 0.3 + 1e-9
                assert lo_y + 0.3 - 1e-9 <= y <= hi_y - 0.3 + 1e-9
                assert z <= walls[0].centre[2] + walls[0].size[2] / 2 - 0.3 + 1e-9
    half = dataclasses.replace(base, room=RoomConfig(probability=0.5))
    assert 0 < sum(bool(sample_scene(half, 1, k).backdrop) for k in range(20)) < 20
    with pytest.raises(ValueError, match="room.probability"):
        RoomConfig(probability=1.5)


def test_room_furniture_stands_on_the_floor_against_a_wall_clear_of_table_and_cameras():
    """``room.furniture``: boxes drawn after the walls (floor and walls as without them), each
    on the floor, its back on a wall's inner face, 5 cm clear of the table and 0.3 m of every
    camera and light; a box with no room left is skipped."""
    import dataclasses

    from synth.sampler import RoomConfig

    walls_only = RoomConfig(probability=1.0, wall_gap_m=(0.2, 1.5))
    base = dataclasses.replace(SceneConfig(), room=walls_only)
    furnished = dataclasses.replace(base, room=dataclasses.replace(walls_only, furniture=(3, 6)))
    counts = []
    for k in range(8):
        a, b = sample_scene(base, 7, k), sample_scene(furnished, 7, k)
        assert b.backdrop[:5] == a.backdrop and dataclasses.replace(b, backdrop=a.backdrop) == a
        assert SceneSpec.from_json(b.to_json()) == b
        floor, *walls = a.backdrop
        floor_top = floor.centre[2] + floor.size[2] / 2
        faces = [
            walls[0].centre[0] + walls[0].size[0] / 2,
            walls[1].centre[0] - walls[1].size[0] / 2,
            walls[2].centre[1] + walls[2].size[1] / 2,
            walls[3].centre[1] - walls[3].size[1] / 2,
        ]
        tx, ty = np.array(base.table_size_m) / 2
        pts = [np.asarray(v.T_world_cam)[:3, 3] for v in b.views]
        pts += [np.asarray(li.position) for li in b.lights]
        counts.append(len(b.backdrop) - 5)
        assert 0 <= counts[-1] <= 6
        for box in b.backdrop[5:]:
            lo = np.array(box.centre) - np.array(box.size) / 2
            hi = np.array(box.centre) + np.array(box.size) / 2
            assert lo[2] == pytest.approx(floor_top)
            against = [abs(lo[0] - faces[0]), abs(hi[0] - faces[1])]
            against += [abs(lo[1] - faces[2]), abs(hi[1] - faces[3])]
            assert min(against) < 1e-9
            assert faces[0] - 1e-9 <= lo[0] and hi[0] <= faces[1] + 1e-9
            assert faces[2] - 1e-9 <= lo[1] and hi[1] <= faces[3] + 1e-9
            gap_to_table = max(lo[0] - tx, -tx - hi[0], lo[1] - ty, -ty - hi[1])
            assert gap_to_table >= 0.05 - 1e-9
            for p in pts:  # Chebyshev distance from the box
                assert np.max(np.maximum(lo - p, p - hi)) >= 0.3 - 1e-9
    assert sum(counts) >= 8 * 3 // 2  # most drawn boxes find room
    with pytest.raises(ValueError, match="room.furniture must be"):
        RoomConfig(furniture=(3, 1))
    with pytest.raises(ValueError, match="room.furniture_size_m depth"):
        RoomConfig(furniture_size_m=((0.3, 1.2), (0.0, 0.6), (0.3, 1.8)))
