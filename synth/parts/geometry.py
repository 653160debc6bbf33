"""Geometry helpers of the part families: trimesh booleans and primitives, and manifold3d
cross-sections, solids and an exact bent-bar sweep (metres)."""

from __future__ import annotations

import manifold3d
import numpy as np
import trimesh


def difference(a: trimesh.Trimesh, *cutters: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.difference([a, *cutters], engine="manifold")


def union(*parts: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.union(list(parts), engine="manifold")


def cylinder(radius: float, height: float, sections: int = 48) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=radius, height=height, sections=sections)


# The newer families build with manifold3d directly (2D cross-sections extruded or revolved,
# booleans on Manifold) and convert once at the end: fewer round trips through trimesh, and
# every intermediate solid is a valid manifold by construction.


def to_trimesh(solid: manifold3d.Manifold) -> trimesh.Trimesh:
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


def polygon(points) -> manifold3d.CrossSection:
    """A simple polygon from (N, 2) points, either winding."""
    pts = np.asarray(points, dtype=np.float64)
    x, y = pts[:, 0], pts[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) < 0:
        pts = pts[::-1]
    return manifold3d.CrossSection([pts])


def circle(radius: float, segments: int = 48) -> manifold3d.CrossSection:
    return manifold3d.CrossSection.circle(radius, segments)


def rect(x0: float, y0: float, x1: float, y1: float) -> manifold3d.CrossSection:
    return manifold3d.CrossSection.square((x1 - x0, y1 - y0)).translate((x0, y0))


def rounded(section: manifold3d.CrossSection, radius: float, segments: int = 32):
    """Round the convex corners of ``section`` with ``radius`` (an opening: shrink, regrow)."""
    rnd = manifold3d.JoinType.Round
    out = section.offset(-radius, rnd, 2.0, segments).offset(radius, rnd, 2.0, segments)
    return out.simplify(1e-7)  # offsetting leaves sub-micron edges: slivers once extruded


def block(size, centre=(0.0, 0.0, 0.0)) -> manifold3d.Manifold:
    return manifold3d.Manifold.cube(tuple(size), True).translate(tuple(centre))


def rod(radius: float, length: float, axis: str = "z", centre=(0.0, 0.0, 0.0), segments=48):
    """A cylinder along ``axis`` (x, y or z) centred on ``centre``."""
    rod = manifold3d.Manifold.cylinder(length, radius, -1.0, segments, True)
    if axis == "x":
        rod = rod.rotate((0.0, 90.0, 0.0))
    elif axis == "y":
        rod = rod.rotate((90.0, 0.0, 0.0))
    return rod.translate(tuple(centre))


def union_all(solids) -> manifold3d.Manifold:
    return manifold3d.Manifold.batch_boolean(list(solids), manifold3d.OpType.Add)


def subtract_all(body: manifold3d.Manifold, cutters) -> manifold3d.Manifold:
    cutters = list(cutters)
    if not cutters:
        return body
    return manifold3d.Manifold.batch_boolean([body, *cutters], manifold3d.OpType.Subtract)


def bent_bar(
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


def circle_points(radius: float, segments: int) -> np.ndarray:
    """(segments, 2) counter-clockwise points of a circle."""
    a = 2 * np.pi * np.arange(segments) / segments
    return radius * np.column_stack([np.cos(a), np.sin(a)])


def hexagon_points(across_flats: float) -> np.ndarray:
    """(6, 2) counter-clockwise corners of a regular hexagon, a corner on +x."""
    return circle_points(across_flats / np.sqrt(3.0), 6)


def hexagon(across_flats: float) -> manifold3d.CrossSection:
    """A regular hexagon centred on the origin, a corner on +x."""
    return polygon(hexagon_points(across_flats))
