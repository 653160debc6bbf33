"""Sheet-metal and plate families: U bracket, channel, hole plate, hinge (manifold3d)."""

from __future__ import annotations

import manifold3d
import numpy as np
import trimesh

from synth.parts.family import Params, PartFamily
from synth.parts.geometry import (
    block,
    circle,
    rect,
    rod,
    rounded,
    subtract_all,
    to_trimesh,
    union_all,
)


def u_bracket(p: Params) -> trimesh.Trimesh:
    """A U bracket: a base plate and two upright legs, a hole in the base and through both legs.

    Parameters: ``width`` (along the fold lines), ``span`` (clear distance between the legs),
    ``height`` (overall, base included), ``thickness``, ``hole_d``.
    Constraint: ``hole_d <= 0.6 * min(width, span, height - thickness)``.
    """
    w, span, h, t, hole = p["width"], p["span"], p["height"], p["thickness"], p["hole_d"]
    outer = block((span + 2 * t, w, h), (0, 0, h / 2))
    inner = block((span, 2 * w, h), (0, 0, t + h / 2))
    leg_z = t + (h - t) / 2
    holes = [
        rod(hole / 2, 3 * t, "z", (0, 0, t / 2), 32),
        rod(hole / 2, span + 4 * t, "x", (0, 0, leg_z), 32),
    ]
    return to_trimesh(subtract_all(outer - inner, holes))


def _constrain_u_bracket(p: Params) -> None:
    p["hole_d"] = min(p["hole_d"], 0.6 * min(p["width"], p["span"], p["height"] - p["thickness"]))


def channel(p: Params) -> trimesh.Trimesh:
    """A sheet-metal channel: a web and two flanges with bend radii, optional inward lips.

    The section (web along x, flanges up along y) is extruded along z by ``length``.
    Parameters: ``length``, ``web`` (outer width), ``flange`` (outer height), ``thickness``,
    ``bend_r`` (inner bend radius), ``lip`` (outer width of an inward return at each flange
    top; 0 for a plain U channel).
    Constraints: ``web >= 2 * (bend_r + thickness) + 6 mm``,
    ``flange >= 2 * thickness + bend_r + 4 mm``; ``lip`` below ``2 * thickness`` becomes 0 (a U
    channel), otherwise ``lip <= web / 2 - 3 mm`` (a C channel).
    """
    length, web, fl = p["length"], p["web"], p["flange"]
    t, r, lip = p["thickness"], p["bend_r"], p["lip"]
    tall = fl + 2 * (r + t)
    outer = rounded(rect(0, 0, web, tall), r + t) ^ rect(0, 0, web, fl)
    inner = rounded(rect(t, t, web - t, tall + t), r)
    section = outer - inner
    if lip > 0:
        section = section + rect(0, fl - t, lip, fl) + rect(web - lip, fl - t, web, fl)
    section = section.simplify(1e-7)
    return to_trimesh(manifold3d.Manifold.extrude(section, length))


def _constrain_channel(p: Params) -> None:
    t, r = p["thickness"], p["bend_r"]
    p["web"] = max(p["web"], 2 * (r + t) + 0.006)
    p["flange"] = max(p["flange"], 2 * t + r + 0.004)
    p["lip"] = 0.0 if p["lip"] < 2 * t else min(p["lip"], p["web"] / 2 - 0.003)


def hole_plate(p: Params) -> trimesh.Trimesh:
    """A flat plate with rounded corners and a grid of through holes.

    Parameters: ``size_x``, ``size_y``, ``thickness``, ``hole_d``, ``holes_x`` and ``holes_y``
    (counts; a single hole in a direction is centred), ``margin`` (plate edge to the outer
    hole centres), ``corner_r``.
    Constraints: ``margin >= hole_d / 2 + 3 mm``; hole counts reduced until the hole pitch is at
    least ``hole_d + 2 mm``; ``corner_r <= margin - hole_d / 2 - 1 mm``.
    """
    sx, sy, t = p["size_x"], p["size_y"], p["thickness"]
    hole, margin = p["hole_d"], p["margin"]
    nx, ny = int(round(p["holes_x"])), int(round(p["holes_y"]))
    plate = rounded(rect(-sx / 2, -sy / 2, sx / 2, sy / 2), p["corner_r"])

    def centres(size: float, n: int) -> np.ndarray:
        return np.zeros(1) if n <= 1 else np.linspace(-size / 2 + margin, size / 2 - margin, n)

    holes = [
        circle(hole / 2, 32).translate((x, y)) for x in centres(sx, nx) for y in centres(sy, ny)
    ]
    section = plate - manifold3d.CrossSection.batch_boolean(holes, manifold3d.OpType.Add)
    return to_trimesh(manifold3d.Manifold.extrude(section, t))


def _constrain_hole_plate(p: Params) -> None:
    hole = p["hole_d"]
    p["margin"] = max(p["margin"], hole / 2 + 0.003)
    for axis in ("x", "y"):
        room = p[f"size_{axis}"] - 2 * p["margin"]
        most = int(np.floor(room / (hole + 0.002))) + 1
        p[f"holes_{axis}"] = float(max(1, min(int(p[f"holes_{axis}"]), most)))
    p["corner_r"] = min(p["corner_r"], p["margin"] - hole / 2 - 0.001)


def hinge(p: Params) -> trimesh.Trimesh:
    """A butt hinge: two leaves with two screw holes each, alternating knuckles on a pin.

    The pin is the z axis. Parameters: ``length`` (along the pin), ``leaf_w`` (pin axis to leaf
    edge), ``thickness`` (of a leaf), ``knuckle_d``, ``knuckles`` (count, alternating between
    the leaves, 0.5 mm apart), ``open_deg`` (0 closed, 180 flat), ``hole_d``.
    Constraints: ``knuckle_d >= 2.2 * thickness``, ``hole_d <= 0.4 * (leaf_w - knuckle_d/2)``.
    """
    length, lw, t = p["length"], p["leaf_w"], p["thickness"]
    rk, n, hole = p["knuckle_d"] / 2, int(round(p["knuckles"])), p["hole_d"]
    gap = 0.0005
    seg = (length - (n - 1) * gap) / n
    spans = [(i * (seg + gap), i * (seg + gap) + seg) for i in range(n)]

    def leaf(own: list, other: list) -> manifold3d.Manifold:
        plate = block((lw, t, length), (lw / 2, rk - t / 2, length / 2))
        hx = rk + (lw - rk) / 2
        cuts = [rod(hole / 2, 3 * t, "y", (hx, rk - t / 2, z * length), 24) for z in (0.25, 0.75)]
        cuts += [
            rod(rk + gap, z1 - z0 + 2 * gap, "z", (0, 0, (z0 + z1) / 2), 32) for z0, z1 in other
        ]
        knuckles = [rod(rk, z1 - z0, "z", (0, 0, (z0 + z1) / 2), 32) for z0, z1 in own]
        return union_all([subtract_all(plate, cuts), *knuckles])

    a = leaf(spans[0::2], spans[1::2])
    b = leaf(spans[1::2], spans[0::2]).mirror((0.0, 1.0, 0.0)).rotate((0.0, 0.0, -p["open_deg"]))
    pin = rod(0.35 * p["knuckle_d"], length, "z", (0, 0, length / 2), 24)
    return to_trimesh(union_all([a, b, pin]))


def _constrain_hinge(p: Params) -> None:
    p["knuckle_d"] = max(p["knuckle_d"], 2.2 * p["thickness"])
    p["hole_d"] = min(p["hole_d"], 0.4 * (p["leaf_w"] - p["knuckle_d"] / 2))


FAMILIES = (
    PartFamily(
        "u_bracket",
        u_bracket,
        {
            "width": (0.025, 0.07),
            "span": (0.03, 0.08),
            "height": (0.03, 0.07),
            "thickness": (0.003, 0.008),
            "hole_d": (0.005, 0.012),
        },
        constrain=_constrain_u_bracket,
    ),
    PartFamily(
        "channel",
        channel,
        {
            "length": (0.05, 0.20),
            "web": (0.02, 0.06),
            "flange": (0.012, 0.04),
            "thickness": (0.0015, 0.004),
            "bend_r": (0.001, 0.004),
            "lip": (0.0, 0.012),
        },
        constrain=_constrain_channel,
    ),
    PartFamily(
        "hole_plate",
        hole_plate,
        {
            "size_x": (0.05, 0.15),
            "size_y": (0.04, 0.12),
            "thickness": (0.003, 0.012),
            "hole_d": (0.004, 0.012),
            "holes_x": (2, 6),
            "holes_y": (1, 4),
            "margin": (0.006, 0.015),
            "corner_r": (0.0005, 0.008),
        },
        constrain=_constrain_hole_plate,
    ),
    PartFamily(
        "hinge",
        hinge,
        {
            "length": (0.04, 0.10),
            "leaf_w": (0.02, 0.05),
            "thickness": (0.0015, 0.003),
            "knuckle_d": (0.005, 0.01),
            "knuckles": (3, 5),
            "open_deg": (30, 180),
            "hole_d": (0.003, 0.005),
        },
        constrain=_constrain_hinge,
    ),
)
"""This module's families, each with its builder, parameter ranges and constraints."""
