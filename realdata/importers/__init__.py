"""``realdata import``: real RGB-D captures in the forms people have, into the frame format.

Layouts read (``--layout``):

``capture`` (the project's own capture layout, see ``docs/capture-layout.md``)::

    CAPTURE/rig.json                      optional: {camera: {"T_world_cam": 4x4}} from
                                          ``realdata calibrate``
    CAPTURE/<scene>/<camera>/rgb.png      uint8 colour
    CAPTURE/<scene>/<camera>/depth.png    uint16 depth registered to the colour image
    CAPTURE/<scene>/<camera>/intrinsics.json  {fx, fy, cx, cy, width, height, depth_scale}
    CAPTURE/<scene>/<camera>/pose.json    optional: {"T_world_cam": 4x4}, overrides rig.json

``realsense`` (PNG dumps of a RealSense with depth aligned to colour): a folder, or a folder
of folders (one scene each), holding ``intrinsics.json`` (librealsense ``rs2_intrinsics``
fields ``width, height, ppx, ppy, fx, fy``, at the top level or under ``"color"``, and
``depth_scale``) and pairs ``color_<n>.png`` / ``depth_<n>.png`` (or the RealSense Viewer's
``<name>_Color.png`` / ``<name>_Depth.png``); pair ``n`` is view ``n`` of the scene.

``cleargrasp`` (ClearGrasp's real test/val sets): folders with ``camera_intrinsics.yaml``
(``fx, fy, cx, cy``) and ``<n>-transparent-rgb-img.jpg``, ``<n>-transparent-depth-img.exr``
(the measured depth, metres) and ``<n>-opaque-depth-img.exr`` (the same scene with opaque
objects: the truth); one scene per folder.

``files`` (any folder layout and depth encoding, described by a YAML spec: see
:mod:`realdata.import_spec`; ``SRC`` is the spec file).

``bag`` (a RealSense recording: ``.bag``, or ``.db3`` as librealsense >= 2.56 records):
read with ``pyrealsense2`` (the optional ``bag`` extra), depth aligned to colour, every
``--every``-th frame pair.

Every depth image is checked for plausible units before it is written
(:func:`check_depth_units`): metres stored as integers, or millimetres read as metres, are
refused with an error that names the file and says which mistake is suspected. Real captures
have no truth until ``realdata fuse`` makes it: their ``depth_gt`` is empty (all 0).

Modules: :mod:`~realdata.importers.readers` (files, intrinsics, poses, the units check),
:mod:`~realdata.importers.layouts`, :mod:`~realdata.importers.writer`.
"""

from realdata.importers.layouts import iter_bag, iter_capture, iter_cleargrasp, iter_realsense
from realdata.importers.readers import (
    LAYOUTS,
    RawView,
    check_depth_units,
    read_exr_depth,
    read_rgb,
)
from realdata.importers.writer import import_capture_layout, import_views

__all__ = [
    "LAYOUTS",
    "RawView",
    "check_depth_units",
    "import_capture_layout",
    "import_views",
    "iter_bag",
    "iter_capture",
    "iter_cleargrasp",
    "iter_realsense",
    "read_exr_depth",
    "read_rgb",
]
