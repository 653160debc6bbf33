"""Turned, cut and bent families: hex bolt, spur gear, keyed shaft, pipe elbow and tee,
bearing ring, hex key (manifold3d)."""

from __future__ import annotations

import manifold3d
import numpy as np
import trimesh

from synth.parts.family import Params, PartFamily
from synth.parts.geometry import (
    bent_bar,
    circle,
    circle_points,
    hexagon,
    hexagon_points,
    polygon,
    rect,
    rod,
    to_trimesh,
)


def hex_bolt(p: Params) -> trimesh.Trimesh:
    """A hex-head bolt: chamfered hex head, a shank with a grooved (ring-thread) end.

    Parameters: ``shank_d`` (nominal diameter), ``length`` (under the head), ``across_flats``
    and ``head_h`` of the head. The thread pitch is ``0.15 * shank_d`` (about ISO coarse), the
    thread length ``min(2 * shank_d + 6 mm, length - 0.5 * shank_d)``.
    Constraints: ``across_flats >= 1.5 * shank_d``, ``head_h >= 0.5 * shank_d``,
    ``length >= 2 * shank_d``.
    """
    d, length, s, k = p["shank_d"], p["length"], p["across_flats"], p["head_h"]
    r = d / 2
    pitch = 0.15 * d
    depth = 0.6 * pitch
    thread_l = min(2 * d + 0.006, length - 0.5 * d)
    n = max(1, int(thread_l / pitch))
    profile = [(0.0, 0.0)]
    for i in range(n):
        profile += [(r - depth, i * pitch), (r, (i + 0.5) * pitch)]
    profile += [(r - depth, n * pitch), (r, (n + 0.5) * pitch)]
    top = length + k / 2  # the shank runs into the head
    profile += [(r, top), (0.0, top)]
    shank = manifold3d.Manifold.revolve(polygon(profile), 48)
    rc = s / np.sqrt(3.0)
    r_top = 0.475 * s
    dz = (rc - r_top) * np.tan(np.radians(30.0))
    prism = manifold3d.Manifold.extrude(hexagon(s), k).translate((0, 0, length))
    chamfer = manifold3d.Manifold.revolve(
        polygon(
            [(0, length), (rc + 1e-4, length), (rc + 1e-4, length + k - dz), (r_top, length + k)]
            + [(0, length + k)]
        ),
        48,
    )
    # Half a segment off the hexagon's corners, so that no edge of the cone meets a corner edge
    # of the prism exactly (that leaves nanometre slivers).
    head = prism ^ chamfer.rotate((0.0, 0.0, 3.75))
    return to_trimesh(shank + head)


def _constrain_hex_bolt(p: Params) -> None:
    d = p["shank_d"]
    p["across_flats"] = max(p["across_flats"], 1.5 * d)
    p["head_h"] = max(p["head_h"], 0.5 * d)
    p["length"] = max(p["length"], 2 * d)


def _gear_outline(module: float, teeth: int, pressure_deg: float = 20.0, flank_pts: int = 6):
    """(N, 2) outline of an involute spur gear (standard addendum 1 m, dedendum 1.25 m)."""
    z = teeth
    r = module * z / 2
    ra, rf = r + module, r - 1.25 * module
    alpha = np.radians(pressure_deg)
    rb = r * np.cos(alpha)

    def inv(a):
        return np.tan(a) - a

    def psi(rho):  # half angular thickness of a tooth at radius rho >= rb
        return np.pi / (2 * z) + inv(alpha) - inv(np.arccos(np.clip(rb / rho, -1.0, 1.0)))

    r0 = max(rf, rb)
    rhos = np.linspace(r0, ra, flank_pts)
    flank = [(rho, psi(rho)) for rho in rhos]
    if rf < rb:
        flank = [(rf, psi(rb)), *flank]
    pts = []
    for i in range(z):
        c = 2 * np.pi * i / z
        for rho, ps in flank:  # leading flank, going up
            pts.append((rho, c - ps))
        tip = psi(ra)
        for a in np.linspace(-tip, tip, 4)[1:-1]:
            pts.append((ra, c + a))
        for rho, ps in flank[::-1]:  # trailing flank, going down
            pts.append((rho, c + ps))
        gap0, gap1 = c + flank[0][1], c + 2 * np.pi / z - flank[0][1]
        for a in np.linspace(gap0, gap1, 4)[1:-1]:
            pts.append((rf, a))
    rho, ang = np.array(pts).T
    return np.column_stack([rho * np.cos(ang), rho * np.sin(ang)])


def spur_gear(p: Params) -> trimesh.Trimesh:
    """A spur gear: involute teeth (20 degree pressure angle), a bore with a keyway.

    Parameters: ``module`` (pitch diameter / teeth), ``teeth`` (count), ``face_width``,
    ``bore_d``. The keyway is ``bore_d / 4`` wide and ``bore_d / 8`` deep.
    Constraint: ``bore_d <= 0.6 * root diameter`` (``module * (teeth - 2.5)``).
    """
    m, z, b, bore = p["module"], int(round(p["teeth"])), p["face_width"], p["bore_d"]
    outline = polygon(_gear_outline(m, z))
    key = rect(-bore / 8, 0.0, bore / 8, bore / 2 + bore / 8)
    section = outline - (circle(bore / 2, 48) + key)
    return to_trimesh(manifold3d.Manifold.extrude(section, b))


def _constrain_spur_gear(p: Params) -> None:
    p["bore_d"] = min(p["bore_d"], 0.6 * p["module"] * (p["teeth"] - 2.5))


def keyed_shaft(p: Params) -> trimesh.Trimesh:
    """A plain shaft with chamfered ends and an end-milled keyway (a slot with round ends).

    Parameters: ``diameter``, ``length``, keyway ``key_w`` (width), ``key_depth`` and ``key_l``
    (overall slot length). The chamfers are ``0.05 * diameter``; the slot ends a tenth of the
    length from one end.
    Constraints: ``key_w <= 0.3 * diameter``, ``key_depth <= 0.18 * diameter``,
    ``1.5 * key_w <= key_l <= 0.5 * length``.
    """
    d, length = p["diameter"], p["length"]
    kw, kd, kl = p["key_w"], p["key_depth"], p["key_l"]
    r, c = d / 2, 0.05 * d
    profile = [(0, 0), (r - c, 0), (r, c), (r, length - c), (r - c, length), (0, length)]
    # Turned by half a facet: the slot's mid-plane y = 0 then meets facets, not an edge.
    body = manifold3d.Manifold.revolve(polygon(profile), 48).rotate((0.0, 0.0, 3.75))
    z0 = 0.9 * length - kl / 2  # the slot ends a tenth of the length from the top end
    half = (kl - kw) / 2
    h = kd + 0.004
    ends = [rod(kw / 2, h, "x", (r - kd + h / 2, 0, z0 + s * half), 24) for s in (-1, 1)]
    slot = manifold3d.Manifold.batch_hull(ends)
    return to_trimesh(body - slot)


def _constrain_keyed_shaft(p: Params) -> None:
    d = p["diameter"]
    p["key_w"] = min(p["key_w"], 0.3 * d)
    p["key_depth"] = min(p["key_depth"], 0.18 * d)
    p["key_l"] = max(min(p["key_l"], 0.5 * p["length"]), 1.5 * p["key_w"])


def pipe_elbow(p: Params) -> trimesh.Trimesh:
    """A pipe elbow: a tube bent by ``bend_deg`` (45 or 90) with short straight ends.

    Parameters: ``outer_d``, ``wall``, ``bend_r`` (centreline bend radius), ``stub_l`` (length
    of each straight end), ``bend_deg``.
    Constraints: ``wall <= 0.2 * outer_d``, ``bend_r >= outer_d``; ``bend_deg`` is snapped to
    45 or 90 (the standard fittings).
    """
    od, wall, bend_r = p["outer_d"], p["wall"], p["bend_r"]
    section = [circle_points(od / 2, 48), circle_points(od / 2 - wall, 48)[::-1]]
    return bent_bar(section, bend_r, p["bend_deg"], p["stub_l"], p["stub_l"], 96)


def _constrain_pipe_elbow(p: Params) -> None:
    p["wall"] = min(p["wall"], 0.2 * p["outer_d"])
    p["bend_r"] = max(p["bend_r"], p["outer_d"])
    p["bend_deg"] = 45.0 if p["bend_deg"] < 67.5 else 90.0


def pipe_tee(p: Params) -> trimesh.Trimesh:
    """A pipe tee: a straight run (along x) and a perpendicular branch, both hollow.

    Parameters: ``outer_d`` and ``run_l`` of the run, ``branch_d`` (outer) and ``branch_l``
    (from the run's axis to the branch end) of the branch, one ``wall`` thickness.
    Constraints: ``branch_d <= outer_d``, ``wall <= 0.2 * branch_d``,
    ``run_l >= branch_d + 10 mm``, ``branch_l >= 0.5 * outer_d + 10 mm``.
    """
    od, bd, wall = p["outer_d"], p["branch_d"], p["wall"]
    run_l, branch_l = p["run_l"], p["branch_l"]
    outer = rod(od / 2, run_l, "x", segments=48) + rod(
        bd / 2, branch_l, "z", (0, 0, branch_l / 2), 48
    )
    inner = rod(od / 2 - wall, run_l + 0.01, "x", segments=48) + rod(
        bd / 2 - wall, branch_l + 0.01, "z", (0, 0, branch_l / 2), 48
    )
    return to_trimesh(outer - inner)


def _constrain_pipe_tee(p: Params) -> None:
    p["branch_d"] = min(p["branch_d"], p["outer_d"])
    p["wall"] = min(p["wall"], 0.2 * p["branch_d"])
    p["run_l"] = max(p["run_l"], p["branch_d"] + 0.01)
    p["branch_l"] = max(p["branch_l"], 0.5 * p["outer_d"] + 0.01)


def bearing_ring(p: Params) -> trimesh.Trimesh:
    """A ball-bearing race: a chamfered rectangular-section ring with a ball groove.

    Parameters: ``outer_d``, ``inner_d``, ``width`` (axial), ``ball_d`` (the groove is a
    circle of the ball's diameter sunk 0.3 ``ball_d`` into the ring), ``chamfer``, ``race``
    (0: outer ring, groove in the bore; 1: inner ring, groove on the outside).
    Constraints: ``inner_d <= outer_d - 10 mm``, ``ball_d <= min(1.2 * wall, 0.6 * width)``
    with ``wall = (outer_d - inner_d) / 2``, ``chamfer <= 0.15 * min(wall, width)``; ``race``
    is rounded to 0 or 1.
    """
    ro, ri, w = p["outer_d"] / 2, p["inner_d"] / 2, p["width"]
    bd, c = p["ball_d"], p["chamfer"]
    h = w / 2
    ring = polygon(
        [
            (ri + c, -h), (ro - c, -h), (ro, -h + c), (ro, h - c),
            (ro - c, h), (ri + c, h), (ri, h - c), (ri, -h + c),
        ]
    )  # fmt: skip
    centre = ri - 0.2 * bd if round(p["race"]) == 0 else ro + 0.2 * bd
    groove = circle(bd / 2, 32).translate((centre, 0.0))
    return to_trimesh(manifold3d.Manifold.revolve(ring - groove, 64))


def _constrain_bearing_ring(p: Params) -> None:
    p["inner_d"] = min(p["inner_d"], p["outer_d"] - 0.01)
    wall = (p["outer_d"] - p["inner_d"]) / 2
    p["ball_d"] = min(p["ball_d"], 1.2 * wall, 0.6 * p["width"])
    p["chamfer"] = min(p["chamfer"], 0.15 * min(wall, p["width"]))


def hex_key(p: Params) -> trimesh.Trimesh:
    """An L-shaped hex key (Allen key): a hex bar bent by 90 degrees.

    Parameters: ``across_flats``, ``long_l`` and ``short_l`` (each arm's overall length, from
    the outside of the bend to the tip). The centreline bend radius is ``across_flats``.
    Constraints: ``short_l >= 3 * across_flats``, ``long_l >= short_l + 2 * across_flats``.
    """
    s = p["across_flats"]
    bend_r = s
    reach = bend_r + s / np.sqrt(3.0)  # bend centre to the outside of the bend
    section = [hexagon_points(s)]
    return bent_bar(section, bend_r, 90.0, p["long_l"] - reach, p["short_l"] - reach, 48)


def _constrain_hex_key(p: Params) -> None:
    s = p["across_flats"]
    p["short_l"] = max(p["short_l"], 3 * s)
    p["long_l"] = max(p["long_l"], p["short_l"] + 2 * s)


FAMILIES = (
    PartFamily(
        "hex_bolt",
        hex_bolt,
        {
            "shank_d": (0.006, 0.02),
            "length": (0.02, 0.10),
            "across_flats": (0.01, 0.03),
            "head_h": (0.004, 0.013),
        },
        constrain=_constrain_hex_bolt,
    ),
    PartFamily(
        "spur_gear",
        spur_gear,
        {
            "module": (0.001, 0.003),
            "teeth": (12, 40),
            "face_width": (0.006, 0.025),
            "bore_d": (0.005, 0.02),
        },
        constrain=_constrain_spur_gear,
    ),
    PartFamily(
        "keyed_shaft",
        keyed_shaft,
        {
            "diameter": (0.012, 0.04),
            "length": (0.06, 0.20),
            "key_w": (0.003, 0.012),
            "key_depth": (0.002, 0.006),
            "key_l": (0.015, 0.06),
        },
        constrain=_constrain_keyed_shaft,
    ),
    PartFamily(
        "pipe_elbow",
        pipe_elbow,
        {
            "outer_d": (0.02, 0.06),
            "wall": (0.002, 0.005),
            "bend_r": (0.03, 0.09),
            "stub_l": (0.005, 0.03),
            "bend_deg": (45, 90),
        },
        constrain=_constrain_pipe_elbow,
    ),
    PartFamily(
        "pipe_tee",
        pipe_tee,
        {
            "outer_d": (0.02, 0.06),
            "wall": (0.002, 0.005),
            "run_l": (0.05, 0.15),
            "branch_d": (0.015, 0.06),
            "branch_l": (0.025, 0.08),
        },
        constrain=_constrain_pipe_tee,
    ),
    PartFamily(
        "bearing_ring",
        bearing_ring,
        {
            "outer_d": (0.03, 0.12),
            "inner_d": (0.02, 0.10),
            "width": (0.008, 0.03),
            "ball_d": (0.003, 0.015),
            "chamfer": (0.0003, 0.0015),
            "race": (0, 1),
        },
        constrain=_constrain_bearing_ring,
    ),
    PartFamily(
        "hex_key",
        hex_key,
        {
            "across_flats": (0.002, 0.012),
            "long_l": (0.04, 0.12),
            "short_l": (0.012, 0.04),
        },
        constrain=_constrain_hex_key,
    ),
)
"""This module's families, each with its builder, parameter ranges and constraints."""
