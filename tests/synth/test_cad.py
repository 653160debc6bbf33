"""User CAD files: loaded in their declared units, checked, cached; bad files reported by name."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

import synth.cad as cad
from realdata.config import from_dict
from synth.cad import CadError, load_cad, load_cad_part, scan_cad_folder
from synth.parts import build_mesh
from synth.scenes import MeshSpec

BOX_MM = (40.0, 20.0, 10.0)


def write_box(path: Path, size=BOX_MM, offset=(100.0, -50.0, 7.0)) -> Path:
    box = trimesh.creation.box(size)
    box.apply_translation(offset)  # off-centre: the loader centres it
    box.export(path)
    return path


def write_glb_scene(path: Path) -> Path:
    """Two nodes with transforms: a 10 mm cube at x = 30 mm and a 5 mm radius sphere at 0."""
    scene = trimesh.Scene()
    cube = trimesh.creation.box((10.0, 10.0, 10.0))
    scene.add_geometry(cube, transform=trimesh.transformations.translation_matrix((30, 0, 0)))
    scene.add_geometry(trimesh.creation.icosphere(subdivisions=2, radius=5.0))
    scene.export(path)
    return path


TETRA = "f 1 2 3\nf 1 4 2\nf 1 3 4\nf 2 4 3\n"


@pytest.fixture
def cache(tmp_path) -> Path:
    return tmp_path / "cache"


@pytest.mark.parametrize("ext", ["stl", "obj", "ply", "glb"])
def test_loads_each_format_in_mm_with_the_right_size_centred(tmp_path, cache, ext):
    mesh = load_cad(write_box(tmp_path / f"box.{ext}"), 0.001, cache_dir=cache)
    np.testing.assert_allclose(sorted(mesh.extents), sorted(np.array(BOX_MM) / 1000), rtol=1e-9)
    np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-12)
    assert mesh.is_watertight and mesh.volume > 0
    assert mesh.metadata["cad"]["watertight"] is True


def test_loads_a_file_in_metres(tmp_path, cache):
    path = write_box(tmp_path / "box_m.stl", size=(0.04, 0.02, 0.01), offset=(0, 0, 0))
    mesh = load_cad(path, 1.0, cache_dir=cache)
    np.testing.assert_allclose(mesh.extents, (0.04, 0.02, 0.01), rtol=1e-6)  # STL: float32


def test_glb_scene_is_flattened_with_its_node_transforms(tmp_path, cache):
    mesh = load_cad(write_glb_scene(tmp_path / "two.glb"), 0.001, cache_dir=cache)
    # sphere from -5 to 5 mm, cube from 25 to 35 mm along x
    np.testing.assert_allclose(mesh.extents[0], 0.040, rtol=1e-6)
    assert len(mesh.split(only_watertight=False)) == 2


def test_open_mesh_is_accepted_and_flagged(tmp_path, cache):
    box = trimesh.creation.box((20.0, 20.0, 20.0))
    box.update_faces(np.arange(10))  # drop a side
    box.export(tmp_path / "open.stl")
    part = load_cad_part(tmp_path / "open.stl", 0.001, cache_dir=cache)
    assert part.info.watertight is False and part.mesh.metadata["cad"]["watertight"] is False


def bad_files(folder: Path) -> dict[str, str]:
    """name -> a word the error must contain."""
    (folder / "empty.stl").write_bytes(b"")
    (folder / "nofaces.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    (folder / "nan.obj").write_text("v 0 0 0\nv 10 0 0\nv nan 10 0\nv 0 0 10\n" + TETRA)
    (folder / "collinear.obj").write_text("v 0 0 0\nv 10 0 0\nv 20 0 0\nv 30 0 0\n" + TETRA)
    (folder / "flat.obj").write_text("v 0 0 0\nv 10 0 0\nv 0 10 0\nv 10 10 0\nf 1 2 3\nf 2 4 3\n")
    (folder / "garbage.ply").write_bytes(b"\x00\x01 not a ply file")
    write_box(folder / "huge.stl", size=(1000.0, 1000.0, 1000.0))  # 1 km in metres
    (folder / "part.step").write_text("ISO-10303-21;\n")
    return {
        "empty.stl": "empty",
        "nofaces.obj": "empty",
        "nan.obj": "non-finite",
        "collinear.obj": "degenerate",
        "flat.obj": "degenerate",
        "garbage.ply": "cannot read",
        "huge.stl": "absurd size",
        "part.step": "unsupported",
    }


def test_each_bad_file_is_a_cad_error_naming_the_file_and_the_problem(tmp_path, cache):
    for name, problem in bad_files(tmp_path).items():
        with pytest.raises(CadError, match=re.escape(name)) as err:
            load_cad(tmp_path / name, 1.0, cache_dir=cache)
        assert problem in str(err.value), (name, str(err.value))
    assert not cache.exists() or not list(cache.iterdir())  # nothing bad was cached


def test_absurd_size_says_the_assumed_units_and_suggests_likely_ones(tmp_path, cache):
    path = write_box(tmp_path / "huge.stl", size=(1000.0, 1000.0, 1000.0))
    with pytest.raises(CadError, match=r"huge\.stl: absurd size") as err:
        load_cad(path, 1.0, cache_dir=cache)
    msg = str(err.value)
    assert "units_m=1 (m assumed)" in msg and "units_m=0.001" in msg and "mm" in msg
    # the same file declared in mm is a 1 m part
    np.testing.assert_allclose(load_cad(path, 0.001, cache_dir=cache).extents, 1.0)
    with pytest.raises(CadError, match="small.stl: absurd size"):
        load_cad(write_box(tmp_path / "small.stl", size=(1, 1, 1)), 0.001, cache_dir=cache)
    with pytest.raises(CadError, match="units_m"):
        load_cad(path, 0.0, cache_dir=cache)


def test_folder_scan_returns_the_good_parts_and_reports_every_bad_file(tmp_path, cache):
    expected_bad = bad_files(tmp_path)
    write_box(tmp_path / "b_box.stl")
    write_box(tmp_path / "a_box.obj")
    write_glb_scene(tmp_path / "c_two.glb")
    (tmp_path / "notes.txt").write_text("ignored")
    scan = scan_cad_folder(tmp_path, 0.001, cache_dir=cache)
    assert [p.path.name for p in scan.parts] == ["a_box.obj", "b_box.stl", "c_two.glb", "huge.stl"]
    bad = {path.name: msg for path, msg in scan.errors}
    assert set(bad) == set(expected_bad) - {"huge.stl"}  # 1000 mm is a plausible 1 m part
    for name, msg in bad.items():
        assert name in msg and expected_bad[name] in msg
    specs = scan.mesh_specs()  # relative to the scanned folder, with the file's hash
    assert [p.path.name for p in scan.parts] == [s.path for s in specs]
    assert [p.info.sha256 for p in scan.parts] == [s.sha256 for s in specs]
    for name in bad:
        assert name in scan.report()
    with pytest.raises(CadError, match="nowhere"):
        scan_cad_folder(tmp_path / "nowhere", 0.001)


def test_converted_mesh_is_cached_once_and_reused_without_parsing(tmp_path, cache, monkeypatch):
    path = write_box(tmp_path / "box.stl")
    first = load_cad_part(path, 0.001, cache_dir=cache)
    files = list(cache.glob("*.npz"))
    assert len(files) == 1 and first.info.sha256 in files[0].name
    mtime = files[0].stat().st_mtime_ns
    assert first.info.from_cache is False

    def no_parsing(_path):
        raise AssertionError("parsed again")

    monkeypatch.setattr(cad, "_parse", no_parsing)
    second = load_cad_part(path, 0.001, cache_dir=cache)
    assert second.info.from_cache is True
    np.testing.assert_array_equal(second.mesh.vertices, first.mesh.vertices)
    np.testing.assert_array_equal(second.mesh.faces, first.mesh.faces)
    assert second.info.watertight == first.info.watertight
    assert list(cache.glob("*.npz")) == files and files[0].stat().st_mtime_ns == mtime
    monkeypatch.undo()

    load_cad(path, 0.0254, cache_dir=cache)  # other units: another entry
    write_box(path, size=(30.0, 20.0, 10.0))  # changed file: another hash, another entry
    np.testing.assert_allclose(max(load_cad(path, 0.001, cache_dir=cache).extents), 0.03)
    assert len(list(cache.glob("*.npz"))) == 3
    assert not list(cache.glob("*.tmp"))


def test_corrupt_cache_entry_is_converted_again(tmp_path, cache):
    path = write_box(tmp_path / "box.stl")
    load_cad(path, 0.001, cache_dir=cache)
    (entry,) = cache.glob("*.npz")
    entry.write_bytes(b"not an npz")
    part = load_cad_part(path, 0.001, cache_dir=cache)
    assert part.info.from_cache is False
    np.testing.assert_allclose(sorted(part.mesh.extents), sorted(np.array(BOX_MM) / 1000))


def test_default_cache_dir_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("METALDEPTH_CACHE", str(tmp_path / "root"))
    assert cad.default_cache_dir() == tmp_path / "root" / "cad"
    load_cad(write_box(tmp_path / "box.ply"), 0.001)
    assert len(list((tmp_path / "root" / "cad").glob("*.npz"))) == 1


def test_cad_mesh_spec_builds_and_round_trips_through_json(tmp_path, monkeypatch):
    monkeypatch.setenv("METALDEPTH_CACHE", str(tmp_path / "root"))
    path = write_box(tmp_path / "box.obj")
    spec = MeshSpec(kind="cad", params={"units_m": 0.001}, path=str(path))
    assert from_dict(MeshSpec, dataclasses.asdict(spec)) == spec
    assert from_dict(MeshSpec, {"kind": "washer", "params": {}}).path == ""  # older specs
    mesh = build_mesh(spec)
    np.testing.assert_allclose(sorted(mesh.extents), sorted(np.array(BOX_MM) / 1000))
    with pytest.raises(CadError, match="units_m"):
        build_mesh(MeshSpec(kind="cad", params={}, path=str(path)))
    with pytest.raises(CadError, match="path"):
        build_mesh(MeshSpec(kind="cad", params={"units_m": 0.001}))


def test_scene_spec_with_a_cad_part_round_trips_through_json(tmp_path):
    from synth.sampler import SceneConfig, sample_scene
    from synth.scenes import SceneSpec

    scene = sample_scene(SceneConfig(), 0, 0)
    mesh = MeshSpec(kind="cad", params={"units_m": 0.001}, path=str(tmp_path / "box.stl"))
    obj = dataclasses.replace(scene.objects[0], mesh=mesh)
    scene = dataclasses.replace(scene, objects=(obj, *scene.objects[1:]))
    assert SceneSpec.from_json(scene.to_json()) == scene


def test_scene_references_cad_files_relative_to_a_root_with_their_hash(tmp_path, monkeypatch):
    """A dataset moved to another machine re-builds its CAD parts from
    $METALDEPTH_CAD_ROOT; a file whose bytes changed is refused, naming it."""
    import synth.cad
    from synth.cad import CAD_ROOT_ENV

    monkeypatch.setattr(synth.cad, "_SCANNED_ROOTS", [])  # the roots of this test alone
    monkeypatch.setenv("METALDEPTH_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "parts"
    folder.mkdir()
    write_box(folder / "box.stl")
    spec = scan_cad_folder(folder, 0.001, use_cache=False).mesh_specs()[0]
    assert spec.path == "box.stl" and len(spec.sha256) == 64
    moved = tmp_path / "elsewhere"
    folder.rename(moved)
    with pytest.raises(CadError, match="box.stl: CAD file not found under the CAD roots"):
        build_mesh(spec)
    monkeypatch.setenv(CAD_ROOT_ENV, str(moved))
    np.testing.assert_allclose(sorted(build_mesh(spec).extents), sorted(np.array(BOX_MM) / 1000))
    write_box(moved / "box.stl", size=(10.0, 10.0, 10.0))
    with pytest.raises(CadError, match="has changed since the scene was sampled"):
        build_mesh(spec)


def test_a_family_scene_json_has_no_cad_fields():
    from synth.sampler import SceneConfig, sample_scene

    d = sample_scene(SceneConfig(), 0, 0).to_dict()
    assert all("sha256" not in o["mesh"] for o in d["objects"])
