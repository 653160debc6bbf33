"""Procedural industrial parts in real dimensions (metres), made with trimesh + manifold3d.

Each family is a :class:`~synth.parts.family.PartFamily` record (builder ``params ->
trimesh.Trimesh``, the ranges its parameters are drawn from, its constraints) in one of the
modules :mod:`~synth.parts.first`, :mod:`~synth.parts.sheet` and :mod:`~synth.parts.turned`
(helpers in :mod:`~synth.parts.geometry`), gathered in :data:`FAMILIES`; :data:`PART_FAMILIES`
(name -> builder) and :data:`PART_RANGES` (name -> ranges) are views of it. Meshes are watertight,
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

from typing import TYPE_CHECKING

import numpy as np
import trimesh

from realdata.registry import Registry
from synth.parts import first, sheet, turned
from synth.parts.family import ANGLE_PARAMS, COUNT_PARAMS, Params, PartFamily

if TYPE_CHECKING:
    from synth.scenes import MeshSpec

# Registry order is part of the data: placement draws families in this order.
_ORDER = ("box", "l_bracket", "hex_nut", "washer", "flange", "shaft", "u_bracket", "hex_bolt",
          "spur_gear", "keyed_shaft", "pipe_elbow", "pipe_tee", "channel", "hole_plate",
          "bearing_ring", "hinge", "hex_key")  # fmt: skip
_BY_NAME = {f.name: f for f in (*first.FAMILIES, *sheet.FAMILIES, *turned.FAMILIES)}
assert set(_BY_NAME) == set(_ORDER), "a family module and the registry order disagree"
FAMILIES: Registry[PartFamily] = Registry("part family", {name: _BY_NAME[name] for name in _ORDER})
"""Every procedural family by name, in registry order."""
PART_FAMILIES = {name: f.build for name, f in FAMILIES.items()}
"""name -> builder (a view of :data:`FAMILIES`)."""
PART_RANGES = {name: dict(f.ranges) for name, f in FAMILIES.items()}
"""name -> ``{parameter: (min, max)}`` (a view of :data:`FAMILIES`)."""

__all__ = [
    "ANGLE_PARAMS",
    "COUNT_PARAMS",
    "FAMILIES",
    "PART_FAMILIES",
    "PART_RANGES",
    "PartFamily",
    "Params",
    "build_mesh",
    "build_part",
    "constrain_params",
    "param_unit",
    "ranges_table",
    "sample_params",
]


def _family(kind: str) -> PartFamily:
    return FAMILIES.lookup(kind)


def constrain_params(kind: str, p: Params) -> Params:
    """Apply the family's constraints to drawn parameters (in place; also returned).

    Counts are rounded, and dependent sizes are clamped so that every draw within
    :data:`PART_RANGES` builds a valid solid. Every clamp keeps the value inside its range.
    Draws nothing: :func:`sample_params` is one uniform draw per parameter, in range order.
    """
    return _family(kind).apply_constraints(p)


def sample_params(kind: str, rng: np.random.Generator) -> Params:
    """Draw the parameters of family ``kind`` uniformly within :data:`PART_RANGES`.

    One ``rng.uniform`` per parameter in the order of :data:`PART_RANGES`, then
    :func:`constrain_params`.
    """
    fam = _family(kind)
    p = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in fam.ranges.items()}
    return fam.apply_constraints(p)


def build_part(kind: str, params: Params) -> trimesh.Trimesh:
    """Build a part, centred on its bounding box; raises if the result is not watertight."""
    mesh = _family(kind).build(params)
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
