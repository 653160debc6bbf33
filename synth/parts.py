"""Procedural industrial parts in real dimensions (metres), made with trimesh + manifold3d.

Each family is a function ``params -> trimesh.Trimesh`` registered in :data:`PART_FAMILIES`
with the ranges its parameters are drawn from (:data:`PART_RANGES`). Meshes are watertight,
in metres, with their own frame at the centre of their bounding box. Building is
deterministic: the same parameters give the same mesh.

:func:`sample_params` draws each parameter uniformly in its range, then
:func:`constrain_params` rounds counts and clamps dependent sizes (each family's docstring
states its constraints) so that every draw builds a valid solid. :func:`build_mesh` builds a
:class:`~synth.scenes.MeshSpec`: a family, or a user CAD file (``kind="cad"``, see
:mod:`synth.cad`).

Families (``box`` is a test target; the others are industrial parts):

    box           rectangular block
    l_bracket     L angle bracket, a hole in each plate
    u_bracket     U bracket, a hole in the base and through both legs
    hex_nut       hex nut
    hex_bolt      hex-head bolt, chamfered head, ring-grooved thread
    washer        flat washer
    flange        flat flange with a hub and a bolt circle
    shaft         stepped shaft with a collar
    keyed_shaft   chamfered shaft with an end-milled keyway
    spur_gear     involute spur gear with a keyed bore
    pipe_elbow    45 or 90 degree tube bend with straight ends
    pipe_tee      tube tee, equal or reducing branch
    channel       sheet-metal U or C (lipped) channel with bend radii
    hole_plate    plate with rounded corners and a grid of holes
    bearing_ring  ball-bearing race (inner or outer ring) with a groove and chamfers
    hinge         butt hinge: two leaves with screw holes, knuckles, pin
    hex_key       L-shaped hex key

Parameter ranges (uniform draws before the constraints; lengths in metres, angles in degrees,
counts are whole numbers stored as floats). This table is :func:`ranges_table`, checked
against :data:`PART_RANGES` by the tests:

    family        parameter          min     max  unit
    bearing_ring  outer_d           0.03    0.12  m
    bearing_ring  inner_d           0.02     0.1  m
    bearing_ring  width            0.008    0.03  m
    bearing_ring  ball_d           0.003   0.015  m
    bearing_ring  chamfer         0.0003  0.0015  m
    bearing_ring  race                 0       1  count
    box           size_x            0.03     0.1  m
    box           size_y            0.03     0.1  m
    box           size_z            0.02    0.06  m
    channel       length            0.05     0.2  m
    channel       web               0.02    0.06  m
    channel       flange           0.012    0.04  m
    channel       thickness       0.0015   0.004  m
    channel       bend_r           0.001   0.004  m
    channel       lip                  0   0.012  m
    flange        outer_d           0.08    0.14  m
    flange        bore_d            0.02   0.035  m
    flange        thickness        0.008   0.015  m
    flange        hub_d            0.045    0.06  m
    flange        hub_h             0.01   0.025  m
    flange        bolts                4       8  count
    flange        bolt_d           0.006    0.01  m
    hex_bolt      shank_d          0.006    0.02  m
    hex_bolt      length            0.02     0.1  m
    hex_bolt      across_flats      0.01    0.03  m
    hex_bolt      head_h           0.004   0.013  m
    hex_key       across_flats     0.002   0.012  m
    hex_key       long_l            0.04    0.12  m
    hex_key       short_l          0.012    0.04  m
    hex_nut       across_flats     0.024   0.055  m
    hex_nut       height           0.012   0.035  m
    hex_nut       bore_d           0.012    0.03  m
    hinge         length            0.04     0.1  m
    hinge         leaf_w            0.02    0.05  m
    hinge         thickness       0.0015   0.003  m
    hinge         knuckle_d        0.005    0.01  m
    hinge         knuckles             3       5  count
    hinge         open_deg            30     180  deg
    hinge         hole_d           0.003   0.005  m
    hole_plate    size_x            0.05    0.15  m
    hole_plate    size_y            0.04    0.12  m
    hole_plate    thickness        0.003   0.012  m
    hole_plate    hole_d           0.004   0.012  m
    hole_plate    holes_x              2       6  count
    hole_plate    holes_y              1       4  count
    hole_plate    margin           0.006   0.015  m
    hole_plate    corner_r        0.0005   0.008  m
    keyed_shaft   diameter         0.012    0.04  m
    keyed_shaft   length            0.06     0.2  m
    keyed_shaft   key_w            0.003   0.012  m
    keyed_shaft   key_depth        0.002   0.006  m
    keyed_shaft   key_l            0.015    0.06  m
    l_bracket     width             0.03    0.08  m
    l_bracket     leg               0.04     0.1  m
    l_bracket     thickness        0.004   0.008  m
    l_bracket     hole_d           0.006   0.012  m
    pipe_elbow    outer_d           0.02    0.06  m
    pipe_elbow    wall             0.002   0.005  m
    pipe_elbow    bend_r            0.03    0.09  m
    pipe_elbow    stub_l           0.005    0.03  m
    pipe_elbow    bend_deg            45      90  deg
    pipe_tee      outer_d           0.02    0.06  m
    pipe_tee      wall             0.002   0.005  m
    pipe_tee      run_l             0.05    0.15  m
    pipe_tee      branch_d         0.015    0.06  m
    pipe_tee      branch_l         0.025    0.08  m
    shaft         diameter         0.012    0.03  m
    shaft         length            0.08    0.16  m
    shaft         collar_d         0.035    0.05  m
    shaft         collar_l          0.01    0.02  m
    spur_gear     module           0.001   0.003  m
    spur_gear     teeth               12      40  count
    spur_gear     face_width       0.006   0.025  m
    spur_gear     bore_d           0.005    0.02  m
    u_bracket     width            0.025    0.07  m
    u_bracket     span              0.03    0.08  m
    u_bracket     height            0.03    0.07  m
    u_bracket     thickness        0.003   0.008  m
    u_bracket     hole_d           0.005   0.012  m
    washer        outer_d           0.04     0.1  m
    washer        inner_d          0.015   0.035  m
    washer        thickness        0.003   0.008  m
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import manifold3d
import numpy as np
import trimesh

if TYPE_CHECKING:
    from synth.scenes import MeshSpec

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


# --- manifold3d helpers for the families below --------------------------------------------
#
# The families below build with manifold3d directly (2D cross-sections extruded or revolved,
# booleans on Manifold) and convert once at the end: fewer round trips through trimesh, and
# every intermediate solid is a valid manifold by construction.


def _to_trimesh(solid: manifold3d.Manifold) -> trimesh.Trimesh:
    """A manifold3d solid as a trimesh mesh (float64 vertices, int64 faces)."""
    status = solid.status()
    if status != manifold3d.Error.NoError:
        raise ValueError(f"manifold3d failed: {status}")
    to_mesh = getattr(solid, "to_mesh64", solid.to_mesh)
    out = to_mesh()
    vertices = np.asarray(out.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(out.tri_verts, dtype=np.int64)
    # process=False: manifold3d's output is manifold by vertex index; trimesh's merging of
    # vertices closer than 1e-8 m would fuse the ends of sliver edges and break that.
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def _polygon(points) -> manifold3d.CrossSection:
    """A simple polygon from (N, 2) points, either winding."""
    pts = np.asarray(points, dtype=np.float64)
    x, y = pts[:, 0], pts[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) < 0:
        pts = pts[::-1]
    return manifold3d.CrossSection([pts])


def _circle(radius: float, segments: int = 48) -> manifold3d.CrossSection:
    return manifold3d.CrossSection.circle(radius, segments)


def _rect(x0: float, y0: float, x1: float, y1: float) -> manifold3d.CrossSection:
    return manifold3d.CrossSection.square((x1 - x0, y1 - y0)).translate((x0, y0))


def _rounded(section: manifold3d.CrossSection, radius: float, segments: int = 32):
    """Round the convex corners of ``section`` with ``radius`` (an opening: shrink, regrow)."""
    rnd = manifold3d.JoinType.Round
    out = section.offset(-radius, rnd, 2.0, segments).offset(radius, rnd, 2.0, segments)
    return out.simplify(1e-7)  # offsetting leaves sub-micron edges: slivers once extruded


def _box(size, centre=(0.0, 0.0, 0.0)) -> manifold3d.Manifold:
    return manifold3d.Manifold.cube(tuple(size), True).translate(tuple(centre))


def _rod(radius: float, length: float, axis: str = "z", centre=(0.0, 0.0, 0.0), segments=48):
    """A cylinder along ``axis`` (x, y or z) centred on ``centre``."""
    rod = manifold3d.Manifold.cylinder(length, radius, -1.0, segments, True)
    if axis == "x":
        rod = rod.rotate((0.0, 90.0, 0.0))
    elif axis == "y":
        rod = rod.rotate((90.0, 0.0, 0.0))
    return rod.translate(tuple(centre))


def _union_all(solids) -> manifold3d.Manifold:
    return manifold3d.Manifold.batch_boolean(list(solids), manifold3d.OpType.Add)


def _subtract_all(body: manifold3d.Manifold, cutters) -> manifold3d.Manifold:
    cutters = list(cutters)
    if not cutters:
        return body
    return manifold3d.Manifold.batch_boolean([body, *cutters], manifold3d.OpType.Subtract)


def _bent_bar(
    contours: list[np.ndarray],
    bend_r: float,
    bend_deg: float,
    leg_a: float,
    leg_b: float,
    segments: int = 48,
) -> trimesh.Trimesh:
    """A bar of constant cross-section bent by ``bend_deg`` about the z axis, swept exactly.

    ``contours`` are the section's (N, 2) polygons in (u, v): the outline counter-clockwise,
    holes clockwise. The section's origin runs on a circle of radius ``bend_r`` in the xy plane
    (u radial, v along z), with straight legs of ``leg_a`` (before angle 0, along -y) and
    ``leg_b`` (after ``bend_deg``, along the tangent). ``segments`` is the bend's resolution
    per full turn.

    One sweep, no booleans: the legs share their rings of vertices with the bend. (A union of a
    revolve and two extrusions leaves duplicate vertices where the faces meet at angles that
    are not multiples of 90 degrees, because the two sides' sines and cosines differ by an ulp.)
    """
    pts = np.concatenate(contours)
    u, v = pts[:, :1], pts[:, 1:]
    phi = np.radians(bend_deg)
    n_arc = max(3, int(np.ceil(segments * bend_deg / 360.0)))
    e_z = np.array([0.0, 0.0, 1.0])

    def ring(theta: float, s: float) -> np.ndarray:
        e_r = np.array([np.cos(theta), np.sin(theta), 0.0])
        e_t = np.array([-np.sin(theta), np.cos(theta), 0.0])
        return (bend_r + u) * e_r + v * e_z + s * e_t

    rings = [ring(0.0, -leg_a)] if leg_a > 0 else []
    rings += [ring(theta, 0.0) for theta in np.linspace(0.0, phi, n_arc + 1)]
    if leg_b > 0:
        rings.append(ring(phi, leg_b))
    m = len(pts)
    faces = []
    start = 0
    for c in contours:  # walls: the section's normal u x v points back along the path
        i = start + np.arange(len(c))
        j = start + (np.arange(len(c)) + 1) % len(c)
        for k in range(len(rings) - 1):
            a, b = k * m, (k + 1) * m
            faces += [
                np.column_stack([a + i, b + j, a + j]),
                np.column_stack([a + i, b + i, b + j]),
            ]
        start += len(c)
    caps = np.asarray(manifold3d.triangulate([np.asarray(c, np.float64) for c in contours]))
    faces += [caps, caps[:, ::-1] + (len(rings) - 1) * m]
    return trimesh.Trimesh(np.concatenate(rings), np.concatenate(faces), process=False)


def _circle_points(radius: float, segments: int) -> np.ndarray:
    """(segments, 2) counter-clockwise points of a circle."""
    a = 2 * np.pi * np.arange(segments) / segments
    return radius * np.column_stack([np.cos(a), np.sin(a)])


def _hexagon_points(across_flats: float) -> np.ndarray:
    """(6, 2) counter-clockwise corners of a regular hexagon, a corner on +x."""
    return _circle_points(across_flats / np.sqrt(3.0), 6)


def _hexagon(across_flats: float) -> manifold3d.CrossSection:
    """A regular hexagon centred on the origin, a corner on +x."""
    return _polygon(_hexagon_points(across_flats))


# --- more families ----------------------------------------------------------------------------


def u_bracket(p: Params) -> trimesh.Trimesh:
    """A U bracket: a base plate and two upright legs, a hole in the base and through both legs.

    Parameters: ``width`` (along the fold lines), ``span`` (clear distance between the legs),
    ``height`` (overall, base included), ``thickness``, ``hole_d``.
    Constraint: ``hole_d <= 0.6 * min(width, span, height - thickness)``.
    """
    w, span, h, t, hole = p["width"], p["span"], p["height"], p["thickness"], p["hole_d"]
    outer = _box((span + 2 * t, w, h), (0, 0, h / 2))
    inner = _box((span, 2 * w, h), (0, 0, t + h / 2))
    leg_z = t + (h - t) / 2
    holes = [
        _rod(hole / 2, 3 * t, "z", (0, 0, t / 2), 32),
        _rod(hole / 2, span + 4 * t, "x", (0, 0, leg_z), 32),
    ]
    return _to_trimesh(_subtract_all(outer - inner, holes))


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
    shank = manifold3d.Manifold.revolve(_polygon(profile), 48)
    rc = s / np.sqrt(3.0)
    r_top = 0.475 * s
    dz = (rc - r_top) * np.tan(np.radians(30.0))
    prism = manifold3d.Manifold.extrude(_hexagon(s), k).translate((0, 0, length))
    chamfer = manifold3d.Manifold.revolve(
        _polygon(
            [(0, length), (rc + 1e-4, length), (rc + 1e-4, length + k - dz), (r_top, length + k)]
            + [(0, length + k)]
        ),
        48,
    )
    # Half a segment off the hexagon's corners, so that no edge of the cone meets a corner edge
    # of the prism exactly (that leaves nanometre slivers).
    head = prism ^ chamfer.rotate((0.0, 0.0, 3.75))
    return _to_trimesh(shank + head)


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
    outline = _polygon(_gear_outline(m, z))
    key = _rect(-bore / 8, 0.0, bore / 8, bore / 2 + bore / 8)
    section = outline - (_circle(bore / 2, 48) + key)
    return _to_trimesh(manifold3d.Manifold.extrude(section, b))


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
    body = manifold3d.Manifold.revolve(_polygon(profile), 48).rotate((0.0, 0.0, 3.75))
    z0 = 0.9 * length - kl / 2  # the slot ends a tenth of the length from the top end
    half = (kl - kw) / 2
    h = kd + 0.004
    ends = [_rod(kw / 2, h, "x", (r - kd + h / 2, 0, z0 + s * half), 24) for s in (-1, 1)]
    slot = manifold3d.Manifold.batch_hull(ends)
    return _to_trimesh(body - slot)


def pipe_elbow(p: Params) -> trimesh.Trimesh:
    """A pipe elbow: a tube bent by ``bend_deg`` (45 or 90) with short straight ends.

    Parameters: ``outer_d``, ``wall``, ``bend_r`` (centreline bend radius), ``stub_l`` (length
    of each straight end), ``bend_deg``.
    Constraints: ``wall <= 0.2 * outer_d``, ``bend_r >= outer_d``; ``bend_deg`` is snapped to
    45 or 90 (the standard fittings).
    """
    od, wall, bend_r = p["outer_d"], p["wall"], p["bend_r"]
    section = [_circle_points(od / 2, 48), _circle_points(od / 2 - wall, 48)[::-1]]
    return _bent_bar(section, bend_r, p["bend_deg"], p["stub_l"], p["stub_l"], 96)


def pipe_tee(p: Params) -> trimesh.Trimesh:
    """A pipe tee: a straight run (along x) and a perpendicular branch, both hollow.

    Parameters: ``outer_d`` and ``run_l`` of the run, ``branch_d`` (outer) and ``branch_l``
    (from the run's axis to the branch end) of the branch, one ``wall`` thickness.
    Constraints: ``branch_d <= outer_d``, ``wall <= 0.2 * branch_d``,
    ``run_l >= branch_d + 10 mm``, ``branch_l >= 0.5 * outer_d + 10 mm``.
    """
    od, bd, wall = p["outer_d"], p["branch_d"], p["wall"]
    run_l, branch_l = p["run_l"], p["branch_l"]
    outer = _rod(od / 2, run_l, "x", segments=48) + _rod(
        bd / 2, branch_l, "z", (0, 0, branch_l / 2), 48
    )
    inner = _rod(od / 2 - wall, run_l + 0.01, "x", segments=48) + _rod(
        bd / 2 - wall, branch_l + 0.01, "z", (0, 0, branch_l / 2), 48
    )
    return _to_trimesh(outer - inner)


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
    outer = _rounded(_rect(0, 0, web, tall), r + t) ^ _rect(0, 0, web, fl)
    inner = _rounded(_rect(t, t, web - t, tall + t), r)
    section = outer - inner
    if lip > 0:
        section = section + _rect(0, fl - t, lip, fl) + _rect(web - lip, fl - t, web, fl)
    section = section.simplify(1e-7)
    return _to_trimesh(manifold3d.Manifold.extrude(section, length))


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
    plate = _rounded(_rect(-sx / 2, -sy / 2, sx / 2, sy / 2), p["corner_r"])

    def centres(size: float, n: int) -> np.ndarray:
        return np.zeros(1) if n <= 1 else np.linspace(-size / 2 + margin, size / 2 - margin, n)

    holes = [
        _circle(hole / 2, 32).translate((x, y)) for x in centres(sx, nx) for y in centres(sy, ny)
    ]
    section = plate - manifold3d.CrossSection.batch_boolean(holes, manifold3d.OpType.Add)
    return _to_trimesh(manifold3d.Manifold.extrude(section, t))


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
    ring = _polygon(
        [
            (ri + c, -h), (ro - c, -h), (ro, -h + c), (ro, h - c),
            (ro - c, h), (ri + c, h), (ri, h - c), (ri, -h + c),
        ]
    )  # fmt: skip
    centre = ri - 0.2 * bd if round(p["race"]) == 0 else ro + 0.2 * bd
    groove = _circle(bd / 2, 32).translate((centre, 0.0))
    return _to_trimesh(manifold3d.Manifold.revolve(ring - groove, 64))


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
        plate = _box((lw, t, length), (lw / 2, rk - t / 2, length / 2))
        hx = rk + (lw - rk) / 2
        cuts = [_rod(hole / 2, 3 * t, "y", (hx, rk - t / 2, z * length), 24) for z in (0.25, 0.75)]
        cuts += [
            _rod(rk + gap, z1 - z0 + 2 * gap, "z", (0, 0, (z0 + z1) / 2), 32) for z0, z1 in other
        ]
        knuckles = [_rod(rk, z1 - z0, "z", (0, 0, (z0 + z1) / 2), 32) for z0, z1 in own]
        return _union_all([_subtract_all(plate, cuts), *knuckles])

    a = leaf(spans[0::2], spans[1::2])
    b = leaf(spans[1::2], spans[0::2]).mirror((0.0, 1.0, 0.0)).rotate((0.0, 0.0, -p["open_deg"]))
    pin = _rod(0.35 * p["knuckle_d"], length, "z", (0, 0, length / 2), 24)
    return _to_trimesh(_union_all([a, b, pin]))


def hex_key(p: Params) -> trimesh.Trimesh:
    """An L-shaped hex key (Allen key): a hex bar bent by 90 degrees.

    Parameters: ``across_flats``, ``long_l`` and ``short_l`` (each arm's overall length, from
    the outside of the bend to the tip). The centreline bend radius is ``across_flats``.
    Constraints: ``short_l >= 3 * across_flats``, ``long_l >= short_l + 2 * across_flats``.
    """
    s = p["across_flats"]
    bend_r = s
    reach = bend_r + s / np.sqrt(3.0)  # bend centre to the outside of the bend
    section = [_hexagon_points(s)]
    return _bent_bar(section, bend_r, 90.0, p["long_l"] - reach, p["short_l"] - reach, 48)


PART_FAMILIES: dict[str, Callable[[Params], trimesh.Trimesh]] = {
    "box": box,
    "l_bracket": l_bracket,
    "hex_nut": hex_nut,
    "washer": washer,
    "flange": flange,
    "shaft": shaft,
    "u_bracket": u_bracket,
    "hex_bolt": hex_bolt,
    "spur_gear": spur_gear,
    "keyed_shaft": keyed_shaft,
    "pipe_elbow": pipe_elbow,
    "pipe_tee": pipe_tee,
    "channel": channel,
    "hole_plate": hole_plate,
    "bearing_ring": bearing_ring,
    "hinge": hinge,
    "hex_key": hex_key,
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
    "u_bracket": {
        "width": (0.025, 0.07),
        "span": (0.03, 0.08),
        "height": (0.03, 0.07),
        "thickness": (0.003, 0.008),
        "hole_d": (0.005, 0.012),
    },
    "hex_bolt": {
        "shank_d": (0.006, 0.02),
        "length": (0.02, 0.10),
        "across_flats": (0.01, 0.03),
        "head_h": (0.004, 0.013),
    },
    "spur_gear": {
        "module": (0.001, 0.003),
        "teeth": (12, 40),
        "face_width": (0.006, 0.025),
        "bore_d": (0.005, 0.02),
    },
    "keyed_shaft": {
        "diameter": (0.012, 0.04),
        "length": (0.06, 0.20),
        "key_w": (0.003, 0.012),
        "key_depth": (0.002, 0.006),
        "key_l": (0.015, 0.06),
    },
    "pipe_elbow": {
        "outer_d": (0.02, 0.06),
        "wall": (0.002, 0.005),
        "bend_r": (0.03, 0.09),
        "stub_l": (0.005, 0.03),
        "bend_deg": (45, 90),
    },
    "pipe_tee": {
        "outer_d": (0.02, 0.06),
        "wall": (0.002, 0.005),
        "run_l": (0.05, 0.15),
        "branch_d": (0.015, 0.06),
        "branch_l": (0.025, 0.08),
    },
    "channel": {
        "length": (0.05, 0.20),
        "web": (0.02, 0.06),
        "flange": (0.012, 0.04),
        "thickness": (0.0015, 0.004),
        "bend_r": (0.001, 0.004),
        "lip": (0.0, 0.012),
    },
    "hole_plate": {
        "size_x": (0.05, 0.15),
        "size_y": (0.04, 0.12),
        "thickness": (0.003, 0.012),
        "hole_d": (0.004, 0.012),
        "holes_x": (2, 6),
        "holes_y": (1, 4),
        "margin": (0.006, 0.015),
        "corner_r": (0.0005, 0.008),
    },
    "bearing_ring": {
        "outer_d": (0.03, 0.12),
        "inner_d": (0.02, 0.10),
        "width": (0.008, 0.03),
        "ball_d": (0.003, 0.015),
        "chamfer": (0.0003, 0.0015),
        "race": (0, 1),
    },
    "hinge": {
        "length": (0.04, 0.10),
        "leaf_w": (0.02, 0.05),
        "thickness": (0.0015, 0.003),
        "knuckle_d": (0.005, 0.01),
        "knuckles": (3, 5),
        "open_deg": (30, 180),
        "hole_d": (0.003, 0.005),
    },
    "hex_key": {
        "across_flats": (0.002, 0.012),
        "long_l": (0.04, 0.12),
        "short_l": (0.012, 0.04),
    },
}

# Parameters that are counts (whole numbers kept as floats) or angles (degrees); the rest are
# lengths in metres.
COUNT_PARAMS = frozenset({"bolts", "teeth", "holes_x", "holes_y", "knuckles", "race"})
ANGLE_PARAMS = frozenset({"bend_deg", "open_deg"})
# The first families: their draws and constraints are what earlier datasets (the demo) were
# made with, so their rules in constrain_params stay exactly as they were.
_FIRST_FAMILIES = frozenset({"box", "l_bracket", "hex_nut", "washer", "flange", "shaft"})


def constrain_params(kind: str, p: Params) -> Params:
    """Apply the family's constraints to drawn parameters (in place; also returned).

    Counts are rounded, and dependent sizes are clamped so that every draw within
    :data:`PART_RANGES` builds a valid solid. Every clamp keeps the value inside its range.
    Draws nothing: :func:`sample_params` is one uniform draw per parameter, in range order.
    """
    if "bolts" in p:
        p["bolts"] = float(round(p["bolts"]))
    # Keep bores inside their parts whatever the draw.
    if kind == "hex_nut":
        p["bore_d"] = min(p["bore_d"], 0.7 * p["across_flats"])
    if kind == "washer":
        p["inner_d"] = min(p["inner_d"], 0.6 * p["outer_d"])
    # The families added after the first six (the lines above are what the demo was drawn
    # with; they stay as they are).
    if kind not in _FIRST_FAMILIES:
        for name in COUNT_PARAMS & p.keys():
            p[name] = float(round(p[name]))
    if kind == "u_bracket":
        p["hole_d"] = min(
            p["hole_d"], 0.6 * min(p["width"], p["span"], p["height"] - p["thickness"])
        )
    elif kind == "hex_bolt":
        d = p["shank_d"]
        p["across_flats"] = max(p["across_flats"], 1.5 * d)
        p["head_h"] = max(p["head_h"], 0.5 * d)
        p["length"] = max(p["length"], 2 * d)
    elif kind == "spur_gear":
        p["bore_d"] = min(p["bore_d"], 0.6 * p["module"] * (p["teeth"] - 2.5))
    elif kind == "keyed_shaft":
        d = p["diameter"]
        p["key_w"] = min(p["key_w"], 0.3 * d)
        p["key_depth"] = min(p["key_depth"], 0.18 * d)
        p["key_l"] = max(min(p["key_l"], 0.5 * p["length"]), 1.5 * p["key_w"])
    elif kind == "pipe_elbow":
        p["wall"] = min(p["wall"], 0.2 * p["outer_d"])
        p["bend_r"] = max(p["bend_r"], p["outer_d"])
        p["bend_deg"] = 45.0 if p["bend_deg"] < 67.5 else 90.0
    elif kind == "pipe_tee":
        p["branch_d"] = min(p["branch_d"], p["outer_d"])
        p["wall"] = min(p["wall"], 0.2 * p["branch_d"])
        p["run_l"] = max(p["run_l"], p["branch_d"] + 0.01)
        p["branch_l"] = max(p["branch_l"], 0.5 * p["outer_d"] + 0.01)
    elif kind == "channel":
        t, r = p["thickness"], p["bend_r"]
        p["web"] = max(p["web"], 2 * (r + t) + 0.006)
        p["flange"] = max(p["flange"], 2 * t + r + 0.004)
        p["lip"] = 0.0 if p["lip"] < 2 * t else min(p["lip"], p["web"] / 2 - 0.003)
    elif kind == "hole_plate":
        hole = p["hole_d"]
        p["margin"] = max(p["margin"], hole / 2 + 0.003)
        for axis in ("x", "y"):
            room = p[f"size_{axis}"] - 2 * p["margin"]
            most = int(np.floor(room / (hole + 0.002))) + 1
            p[f"holes_{axis}"] = float(max(1, min(int(p[f"holes_{axis}"]), most)))
        p["corner_r"] = min(p["corner_r"], p["margin"] - hole / 2 - 0.001)
    elif kind == "bearing_ring":
        p["inner_d"] = min(p["inner_d"], p["outer_d"] - 0.01)
        wall = (p["outer_d"] - p["inner_d"]) / 2
        p["ball_d"] = min(p["ball_d"], 1.2 * wall, 0.6 * p["width"])
        p["chamfer"] = min(p["chamfer"], 0.15 * min(wall, p["width"]))
    elif kind == "hinge":
        p["knuckle_d"] = max(p["knuckle_d"], 2.2 * p["thickness"])
        p["hole_d"] = min(p["hole_d"], 0.4 * (p["leaf_w"] - p["knuckle_d"] / 2))
    elif kind == "hex_key":
        s = p["across_flats"]
        p["short_l"] = max(p["short_l"], 3 * s)
        p["long_l"] = max(p["long_l"], p["short_l"] + 2 * s)
    return p


def sample_params(kind: str, rng: np.random.Generator) -> Params:
    """Draw the parameters of family ``kind`` uniformly within :data:`PART_RANGES`.

    One ``rng.uniform`` per parameter in the order of :data:`PART_RANGES`, then
    :func:`constrain_params`.
    """
    if kind not in PART_RANGES:
        raise KeyError(f"unknown part family {kind!r} (known: {sorted(PART_RANGES)})")
    p = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in PART_RANGES[kind].items()}
    return constrain_params(kind, p)


def build_part(kind: str, params: Params) -> trimesh.Trimesh:
    """Build a part, centred on its bounding box; raises if the result is not watertight."""
    if kind not in PART_FAMILIES:
        raise KeyError(f"unknown part family {kind!r} (known: {sorted(PART_FAMILIES)})")
    mesh = PART_FAMILIES[kind](params)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    if not mesh.is_watertight or mesh.volume <= 0:
        raise ValueError(f"part {kind} with {params} is not a watertight solid")
    return mesh


def build_mesh(spec: MeshSpec) -> trimesh.Trimesh:
    """The mesh of a :class:`~synth.scenes.MeshSpec`, metres, centred on its bounding box.

    ``kind == "cad"`` loads the user CAD file ``spec.path`` (relative to a CAD root, checked
    against ``spec.sha256``: :func:`synth.cad.resolve_cad_file`) with ``spec.params["units_m"]``
    (metres per file unit) through :func:`synth.cad.load_cad` (validated, cached); any other
    kind is a procedural family built by :func:`build_part`.
    """
    if spec.kind == "cad":
        from synth.cad import CadError, load_cad, resolve_cad_file

        if not spec.path:
            raise CadError("a 'cad' mesh spec needs a path")
        if "units_m" not in spec.params:
            raise CadError(f"{spec.path}: a 'cad' mesh spec needs params['units_m']")
        return load_cad(resolve_cad_file(spec.path, spec.sha256), spec.params["units_m"])
    return build_part(spec.kind, spec.params)


def param_unit(name: str) -> str:
    """The unit of parameter ``name``: ``m``, ``deg`` or ``count``."""
    return "count" if name in COUNT_PARAMS else "deg" if name in ANGLE_PARAMS else "m"


def ranges_table() -> str:
    """The parameter ranges of every family as a plain-text table (it is in the module doc)."""
    lines = [f"    {'family':<14}{'parameter':<14}{'min':>8}{'max':>8}  unit"]
    for kind in sorted(PART_RANGES):
        for name, (lo, hi) in PART_RANGES[kind].items():
            lines.append(f"    {kind:<14}{name:<14}{lo:>8g}{hi:>8g}  {param_unit(name)}")
    return "\n".join(lines)
