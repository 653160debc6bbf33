"""A frame's labels (objects, material names): made from a scene description, carried by the
manifest, read back with a fallback to scene.json for datasets written without them."""

from __future__ import annotations

import json

import pytest

from realdata.frames import (
    FrameError,
    frame_labels,
    material_names,
    read_manifest,
    scene_labels,
    scene_objects,
    write_scene_json,
)
from realdata.toy import make_toy_dataset


def _mat(name: str, mid: int) -> dict:
    return {"name": name, "material_id": mid, "base_color": [0.5, 0.5, 0.5], "metallic": 1.0}


def _obj(kind: str, material: dict, path: str = "") -> dict:
    return {
        "instance_id": 1,
        "mesh": {"kind": kind, "params": {}, "path": path},
        "material": material,
    }


def test_scene_labels_name_objects_and_materials():
    desc = {
        "table": {"material": _mat("white", 10)},
        "objects": [
            _obj("washer", _mat("steel", 1)),
            _obj("cad", _mat("steel", 1), "cad/bracket_v2.stl"),
            _obj("washer", _mat("chrome", 3)),
        ],
    }
    labels = scene_labels(desc)
    assert labels == {
        "objects": ["bracket_v2", "washer"],
        "materials": {"1": "steel", "3": "chrome", "10": "white"},
    }
    assert material_names(labels) == {1: "steel", 3: "chrome", 10: "white"}
    assert scene_labels({"scene_id": "capture"}) == {} and material_names({}) == {}
    desc["objects"].append(_obj("shaft", _mat("aluminium", 1)))
    with pytest.raises(ValueError, match="material id 1 is named both"):
        scene_labels(desc)
    with pytest.raises(ValueError, match="mesh kind"):
        scene_labels({"objects": [{"instance_id": 1}]})


def test_manifest_labels_round_trip_and_win_over_scene_json(tmp_path):
    root = make_toy_dataset(tmp_path / "toy", scenes=2, views=2, seed=1)
    recs = read_manifest(root)
    assert all(r.labels == {} for r in recs)  # the toy writes none
    assert "labels" not in (root / "frames.jsonl").read_text()  # older manifests read unchanged
    # Without labels in the manifest: the scene description's (datasets written before).
    write_scene_json(root, recs[0].scene, {"objects": [_obj("gear", _mat("steel", 1))]})
    cache: dict = {}
    assert frame_labels(root, recs[0], cache) == {
        "objects": ["gear"],
        "materials": {"1": "steel"},
    }
    assert recs[0].scene in cache
    assert scene_objects(root, recs) == {recs[0].scene: ("gear",), recs[-1].scene: ()}
    # With labels in the manifest: they are read back and take precedence.
    lines = (root / "frames.jsonl").read_text().splitlines()
    d = json.loads(lines[0])
    d["labels"] = {"objects": ["flange"]}
    (root / "frames.jsonl").write_text("\n".join([json.dumps(d), *lines[1:]]) + "\n")
    rec = read_manifest(root)[0]
    assert rec.labels == {"objects": ["flange"]} and frame_labels(root, rec) == rec.labels
    assert json.loads(rec.to_json())["labels"] == {"objects": ["flange"]}
    # A broken description is named.
    (root / "scenes" / recs[-1].scene / "scene.json").write_text("{not json")
    with pytest.raises(FrameError, match="scene.json"):
        frame_labels(root, recs[-1])
