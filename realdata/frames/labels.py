"""A frame's labels: which objects its scene holds and the names of its material ids.

Producers store them in the frame's manifest line (``frames.jsonl``, key ``labels``), so that
consumers (object splits, per-material metrics) read them from the frame format alone::

    {"objects": ["bracket_v2", "washer"], "materials": {"1": "steel", "10": "white"}}

``objects``: the sorted distinct objects of the scene (a part family's name, or the CAD file's
name without suffix); ``materials``: material id (the ``material`` pass's value, as a string)
-> name. A capture without such knowledge has ``{}``. :func:`scene_labels` makes them from a
scene description (``scene.json``, a ``SceneSpec.to_dict()``); :func:`frame_labels` reads a
record's, falling back to its scene's ``scene.json`` for datasets written before the
manifest carried labels.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path

from realdata.frames.io import FrameError
from realdata.frames.records import FrameRecord


def scene_labels(desc: Mapping) -> dict:
    """The labels of a scene description (a ``SceneSpec.to_dict()``; see the module).

    A description without objects or materials (a real capture) gives ``{}`` or only the key
    it has. Raises ValueError for a malformed object or one material id with two names.
    """
    out: dict = {}
    objects = set()
    for obj in desc.get("objects", ()):
        try:
            mesh = obj["mesh"]
            kind = str(mesh["kind"])
        except (KeyError, TypeError) as err:
            raise ValueError(f"object without a mesh kind: {err!r}") from err
        objects.add(Path(str(mesh.get("path", ""))).stem if kind == "cad" else kind)
    if objects:
        out["objects"] = sorted(objects)
    materials = []
    table = desc.get("table")
    if isinstance(table, Mapping) and "material" in table:
        materials.append(table["material"])
    materials += [o["material"] for o in desc.get("objects", ()) if "material" in o]
    names: dict[str, str] = {}
    for m in materials:
        mid, name = str(int(m["material_id"])), str(m["name"])
        if names.setdefault(mid, name) != name:
            raise ValueError(f"material id {mid} is named both {names[mid]!r} and {name!r}")
    if names:
        out["materials"] = dict(sorted(names.items(), key=lambda kv: int(kv[0])))
    return out


def material_names(labels: Mapping) -> dict[int, str]:
    """Material id -> name of a frame's labels (``{}`` without materials)."""
    return {int(k): str(v) for k, v in labels.get("materials", {}).items()}


def frame_labels(root: str | Path, record: FrameRecord, cache: dict | None = None) -> dict:
    """The labels of ``record`` of the dataset at ``root``: its own, or (a dataset written
    before the manifest carried labels) those of ``scenes/<scene>/scene.json``; ``{}`` when
    neither has any. ``cache`` (scene -> labels) spares re-reading a scene's description.
    Raises FrameError naming a ``scene.json`` that is not a valid description."""
    if record.labels:
        return record.labels
    cache = {} if cache is None else cache
    if record.scene not in cache:
        path = Path(root) / "scenes" / record.scene / "scene.json"
        labels: dict = {}
        if path.is_file():
            try:
                labels = scene_labels(json.loads(path.read_text()))
            except (json.JSONDecodeError, ValueError, KeyError, TypeError, AttributeError) as err:
                raise FrameError(path, f"not a scene description with labels: {err!r}") from err
        cache[record.scene] = labels
    return cache[record.scene]


def scene_objects(root: str | Path, records: Iterable[FrameRecord]) -> dict[str, tuple[str, ...]]:
    """Scene -> the sorted objects of its frames (:func:`frame_labels`), for object splits."""
    cache: dict = {}
    out: dict[str, set[str]] = {}
    for rec in records:
        out.setdefault(rec.scene, set()).update(frame_labels(root, rec, cache).get("objects", ()))
    return {scene: tuple(sorted(objs)) for scene, objs in out.items()}
