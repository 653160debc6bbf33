"""The split policy of every dataset: which scenes are ``train`` and which ``val``.

Splits are by scene, or by held-out object (part family or CAD file), never by frame, so no
object of the validation split appears in training (``../shared/DESIGN.md``). Three rules,
each deterministic in its arguments:

- :func:`even_split`: an evenly spread ``val_fraction`` of the indices 0, 1, 2, ... (``synth
  render`` over scene indices, ``realdata import`` over sorted scene names);
- :func:`hashed_split`: ``val`` when a hash of (seed, scene) in [0, 1) is below
  ``val_fraction`` (NYUv2 scenes; re-splitting any dataset by scene at train time), stable
  when scenes are added;
- :func:`split_scenes` with ``by="object"``: the scenes holding any of
  :func:`held_out_objects` are ``val``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Collection, Iterable, Mapping


def even_split(index: int, val_fraction: float) -> str:
    """``val`` for an evenly spread ``val_fraction`` of indices, else ``train``."""
    return "val" if int((index + 1) * val_fraction) > int(index * val_fraction) else "train"


def hashed_split(scene: str, seed: int, val_fraction: float) -> str:
    """``val`` if a hash of (seed, scene), in [0, 1), is below ``val_fraction``; else ``train``."""
    return "val" if hash01(seed, scene) < val_fraction else "train"


def hash01(seed: int, name: str) -> float:
    digest = hashlib.sha256(f"{seed}/{name}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2.0**64


def held_out_objects(
    scene_objects: Mapping[str, Collection[str]], seed: int, val_fraction: float
) -> frozenset[str]:
    """The objects held out of training: objects in the order of a hash of (``seed``, name),
    added until the scenes holding any of them are at least ``val_fraction`` of all scenes.

    Adding a scene or an object elsewhere does not reorder the others, so held-out sets of
    growing datasets stay stable.
    """
    if not 0.0 <= val_fraction <= 1.0:
        raise ValueError(f"val_fraction must be in [0, 1], got {val_fraction}")
    objects = sorted({o for objs in scene_objects.values() for o in objs})
    held: set[str] = set()
    val = 0
    for obj in sorted(objects, key=lambda o: (hash01(seed, o), o)):
        if val >= val_fraction * len(scene_objects) or val == len(scene_objects):
            break
        held.add(obj)
        val = sum(1 for objs in scene_objects.values() if held.intersection(objs))
    return frozenset(held)


def split_scenes(
    scenes: Mapping[str, Collection[str]] | Iterable[str],
    by: str,
    seed: int = 0,
    val_fraction: float = 0.2,
) -> dict[str, str]:
    """Scene -> ``train`` or ``val``, the same for the same arguments.

    Args:
        scenes: scene names; for ``by="object"`` a mapping scene -> its object names (see
            :func:`read_scene_objects`).
        by: ``scene``: ``val`` when a hash of (seed, scene) in [0, 1) is below ``val_fraction``
            (:func:`hashed_split`); ``object``: ``val`` for the scenes holding
            any of :func:`held_out_objects`, so no held-out object is in a train scene (other
            objects of such a scene may be).
        seed: seed of the hash.
        val_fraction: share (0-1) of scenes wanted in ``val``.
    """
    if not 0.0 <= val_fraction <= 1.0:
        raise ValueError(f"val_fraction must be in [0, 1], got {val_fraction}")
    if by == "scene":
        return {s: hashed_split(s, seed, val_fraction) for s in sorted(scenes)}
    if by == "object":
        if not isinstance(scenes, Mapping):
            raise TypeError("split_scenes(by='object') needs a mapping scene -> object names")
        if scenes and not any(scenes.values()):
            raise ValueError("split by object: no scene lists any object")
        held = held_out_objects(scenes, seed, val_fraction)
        return {s: "val" if held.intersection(o) else "train" for s, o in sorted(scenes.items())}
    raise ValueError(f"unknown split_by {by!r} for split_scenes; known: ('scene', 'object')")
