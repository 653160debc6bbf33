"""Procedural industrial parts in real dimensions (metres), made with trimesh + manifold3d.

Each family is a function ``params -> trimesh.Trimesh`` registered in :data:`PART_FAMILIES`
with the ranges its parameters are drawn from (:data:`PART_RANGES`). Meshes are watertight,
in metres, with their own frame at the centre of their bounding box. Building is
deterministic: the same parameters give the same mesh.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

Params = dict[str, float]


def _difference(a: trimesh.Trimesh, *cutters: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.difference([a, *cutters], engine="manifold")


def _union(*parts: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.union(list(parts), engine="manifold")


def _cylinder(radius: float, height: float, sections: int = 48) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=radius, height=height, sections=sections)


def l_bracket(p: Params) -> trimesh.Trimesh:
    """An L angle bracket: two plates of ``width`` x ``leg`` x ``thickness``, with a hole each."""
    w, leg, t, hole = p["width"], p["leg"], p["thickness"], p["hole_d"]
    base = trimesh.creation.box((leg, w, t))
    base.apply_translation((leg / 2, 0, t / 2))
    wall = trimesh.creation.box((t, w, leg))
    wall.apply_translation((t / 2, 0, leg / 2))
    body = _union(base, wall)
    h1 = _cylinder(hole / 2, 3 * t)
    h1.apply_translation((t + (leg - t) / 2, 0, t / 2))
    h2 = _cylinder(hole / 2, 3 * t)
    h2.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    h2.apply_translation((t / 2, 0, t + (leg - t) / 2))
    return _difference(body, h1, h2)


def hex_nut(p: Params) -> trimesh.Trimesh:
    """A hex nut: across-flats ``s``, height ``m``, bore ``d``."""
    s, m, d = p["across_flats"], p["height"], p["bore_d"]
    hexagon = trimesh.creation.cylinder(radius=s / np.sqrt(3.0), height=m, sections=6)
    return _difference(hexagon, _cylinder(d / 2, 2 * m))


def washer(p: Params) -> trimesh.Trimesh:
    """A flat washer (also a bearing-ring blank): outer/inner diameter, thickness."""
    return trimesh.creation.annulus(
        r_min=p["inner_d"] / 2, r_max=p["outer_d"] / 2, height=p["thickness"], sections=64
    )


def flange(p: Params) -> trimesh.Trimesh:
    """A flat flange: disc with a bore, a raised hub and a circle of ``bolts`` bolt holes."""
    od, bore, t = p["outer_d"], p["bore_d"], p["thickness"]
    hub_d, hub_h = p["hub_d"], p["hub_h"]
    disc = _cylinder(od / 2, t, 64)
    hub = _cylinder(hub_d / 2, hub_h, 64)
    hub.apply_translation((0, 0, (t + hub_h) / 2))
    body = _union(disc, hub)
    cutters = [_cylinder(bore / 2, 4 * (t + hub_h))]
    n = int(round(p["bolts"]))
    bc = (od / 2 + hub_d / 2) / 2
    for k in range(n):
        a = 2 * np.pi * k / n
        c = _cylinder(p["bolt_d"] / 2, 3 * t, 24)
        c.apply_translation((bc * np.cos(a), bc * np.sin(a), 0))
        cutters.append(c)
    return _difference(body, *cutters)


def shaft(p: Params) -> trimesh.Trimesh:
    """A stepped shaft: a long cylinder with a shorter, thicker collar."""
    d, length = p["diameter"], p["length"]
    collar_d, collar_l = p["collar_d"], p["collar_l"]
    body = _cylinder(d / 2, length, 48)
    collar = _cylinder(collar_d / 2, collar_l, 48)
    collar.apply_translation((0, 0, length / 4))
    return _union(body, collar)


def box(p: Params) -> trimesh.Trimesh:
    """A rectangular block ``size_x`` x ``size_y`` x ``size_z`` (test targets, gauge blocks)."""
    return trimesh.creation.box((p["size_x"], p["size_y"], p["size_z"]))


PART_FAMILIES: dict[str, Callable[[Params], trimesh.Trimesh]] = {
    "box": box,
    "l_bracket": l_bracket,
    "hex_nut": hex_nut,
    "washer": washer,
    "flange": flange,
    "shaft": shaft,
}

# Parameter ranges (min, max), metres unless named otherwise; sampled uniformly.
PART_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "box": {"size_x": (0.03, 0.1), "size_y": (0.03, 0.1), "size_z": (0.02, 0.06)},
    "l_bracket": {
        "width": (0.03, 0.08),
        "leg": (0.04, 0.10),
        "thickness": (0.004, 0.008),
        "hole_d": (0.006, 0.012),
    },
    "hex_nut": {"across_flats": (0.024, 0.055), "height": (0.012, 0.035), "bore_d": (0.012, 0.03)},
    "washer": {"outer_d": (0.04, 0.10), "inner_d": (0.015, 0.035), "thickness": (0.003, 0.008)},
    "flange": {
        "outer_d": (0.08, 0.14),
        "bore_d": (0.02, 0.035),
        "thickness": (0.008, 0.015),
        "hub_d": (0.045, 0.06),
        "hub_h": (0.01, 0.025),
        "bolts": (4, 8),
        "bolt_d": (0.006, 0.010),
    },
    "shaft": {
        "diameter": (0.012, 0.03),
        "length": (0.08, 0.16),
        "collar_d": (0.035, 0.05),
        "collar_l": (0.01, 0.02),
    },
}


def sample_params(kind: str, rng: np.random.Generator) -> Params:
    """Draw the parameters of family ``kind`` uniformly within :data:`PART_RANGES`."""
    if kind not in PART_RANGES:
        raise KeyError(f"unknown part family {kind!r} (known: {sorted(PART_RANGES)})")
    p = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in PART_RANGES[kind].items()}
    if "bolts" in p:
        p["bolts"] = float(round(p["bolts"]))
    # Keep bores inside their parts whatever the draw.
    if kind == "hex_nut":
        p["bore_d"] = min(p["bore_d"], 0.7 * p["across_flats"])
    if kind == "washer":
        p["inner_d"] = min(p["inner_d"], 0.6 * p["outer_d"])
    return p


def build_part(kind: str, params: Params) -> trimesh.Trimesh:
    """Build a part, centred on its bounding box; raises if the result is not watertight."""
    if kind not in PART_FAMILIES:
        raise KeyError(f"unknown part family {kind!r} (known: {sorted(PART_FAMILIES)})")
    mesh = PART_FAMILIES[kind](params)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    if not mesh.is_watertight or mesh.volume <= 0:
        raise ValueError(f"part {kind} with {params} is not a watertight solid")
    return mesh
