"""The first six families (``box`` a test target): trimesh primitives and booleans. Their
draws and constraints are what the earliest datasets (the demo) were made with, so they stay
exactly as they were: no rounding of counts beyond ``bolts``."""

from __future__ import annotations

import numpy as np
import trimesh

from synth.parts.family import Params, PartFamily
from synth.parts.geometry import cylinder, difference, union


def box(p: Params) -> trimesh.Trimesh:
    """A rectangular block ``size_x`` x ``size_y`` x ``size_z`` (test targets, gauge blocks)."""
    return trimesh.creation.box((p["size_x"], p["size_y"], p["size_z"]))


def l_bracket(p: Params) -> trimesh.Trimesh:
    """An L angle bracket: two plates of ``width`` x ``leg`` x ``thickness``, with a hole each."""
    w, leg, t, hole = p["width"], p["leg"], p["thickness"], p["hole_d"]
    base = trimesh.creation.box((leg, w, t))
    base.apply_translation((leg / 2, 0, t / 2))
    wall = trimesh.creation.box((t, w, leg))
    wall.apply_translation((t / 2, 0, leg / 2))
    body = union(base, wall)
    h1 = cylinder(hole / 2, 3 * t)
    h1.apply_translation((t + (leg - t) / 2, 0, t / 2))
    h2 = cylinder(hole / 2, 3 * t)
    h2.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    h2.apply_translation((t / 2, 0, t + (leg - t) / 2))
    return difference(body, h1, h2)


def hex_nut(p: Params) -> trimesh.Trimesh:
    """A hex nut: across-flats ``s``, height ``m``, bore ``d``."""
    s, m, d = p["across_flats"], p["height"], p["bore_d"]
    hexagon = trimesh.creation.cylinder(radius=s / np.sqrt(3.0), height=m, sections=6)
    return difference(hexagon, cylinder(d / 2, 2 * m))


def _constrain_hex_nut(p: Params) -> None:
    p["bore_d"] = min(p["bore_d"], 0.7 * p["across_flats"])


def washer(p: Params) -> trimesh.Trimesh:
    """A flat washer (also a bearing-ring blank): outer/inner diameter, thickness."""
    return trimesh.creation.annulus(
        r_min=p["inner_d"] / 2, r_max=p["outer_d"] / 2, height=p["thickness"], sections=64
    )


def _constrain_washer(p: Params) -> None:
    p["inner_d"] = min(p["inner_d"], 0.6 * p["outer_d"])


def flange(p: Params) -> trimesh.Trimesh:
    """A flat flange: disc with a bore, a raised hub and a circle of ``bolts`` bolt holes."""
    od, bore, t = p["outer_d"], p["bore_d"], p["thickness"]
    hub_d, hub_h = p["hub_d"], p["hub_h"]
    disc = cylinder(od / 2, t, 64)
    hub = cylinder(hub_d / 2, hub_h, 64)
    hub.apply_translation((0, 0, (t + hub_h) / 2))
    body = union(disc, hub)
    cutters = [cylinder(bore / 2, 4 * (t + hub_h))]
    n = int(round(p["bolts"]))
    bc = (od / 2 + hub_d / 2) / 2
    for k in range(n):
        a = 2 * np.pi * k / n
        c = cylinder(p["bolt_d"] / 2, 3 * t, 24)
        c.apply_translation((bc * np.cos(a), bc * np.sin(a), 0))
        cutters.append(c)
    return difference(body, *cutters)


def _constrain_flange(p: Params) -> None:
    p["bolts"] = float(round(p["bolts"]))


def shaft(p: Params) -> trimesh.Trimesh:
    """A stepped shaft: a long cylinder with a shorter, thicker collar."""
    d, length = p["diameter"], p["length"]
    collar_d, collar_l = p["collar_d"], p["collar_l"]
    body = cylinder(d / 2, length, 48)
    collar = cylinder(collar_d / 2, collar_l, 48)
    collar.apply_translation((0, 0, length / 4))
    return union(body, collar)


FAMILIES = (
    PartFamily(
        "box",
        box,
        {"size_x": (0.03, 0.1), "size_y": (0.03, 0.1), "size_z": (0.02, 0.06)},
        round_counts=False,
    ),
    PartFamily(
        "l_bracket",
        l_bracket,
        {
            "width": (0.03, 0.08),
            "leg": (0.04, 0.10),
            "thickness": (0.004, 0.008),
            "hole_d": (0.006, 0.012),
        },
        round_counts=False,
    ),
    PartFamily(
        "hex_nut",
        hex_nut,
        {"across_flats": (0.024, 0.055), "height": (0.012, 0.035), "bore_d": (0.012, 0.03)},
        constrain=_constrain_hex_nut,
        round_counts=False,
    ),
    PartFamily(
        "washer",
        washer,
        {"outer_d": (0.04, 0.10), "inner_d": (0.015, 0.035), "thickness": (0.003, 0.008)},
        constrain=_constrain_washer,
        round_counts=False,
    ),
    PartFamily(
        "flange",
        flange,
        {
            "outer_d": (0.08, 0.14),
            "bore_d": (0.02, 0.035),
            "thickness": (0.008, 0.015),
            "hub_d": (0.045, 0.06),
            "hub_h": (0.01, 0.025),
            "bolts": (4, 8),
            "bolt_d": (0.006, 0.010),
        },
        constrain=_constrain_flange,
        round_counts=False,
    ),
    PartFamily(
        "shaft",
        shaft,
        {
            "diameter": (0.012, 0.03),
            "length": (0.08, 0.16),
            "collar_d": (0.035, 0.05),
            "collar_l": (0.01, 0.02),
        },
        round_counts=False,
    ),
)
"""This module's families, each with its builder, parameter ranges and constraints."""
