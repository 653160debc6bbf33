"""Rig extrinsics from an AprilTag grid board, and a check of each camera's depth against it.

A static rig of depth cameras is calibrated once a session: every camera sees the same printed
board, its pose in each camera comes from the tag corners (OpenCV ``aruco``: AprilTag 36h11
tags found by ``ArucoDetector``, corners refined by straight-line fits to the tags' outer
edges, ``GridBoard.matchImagePoints`` and ``solvePnP``), and the world frame of the session
*is* the board frame. OpenCV's own ``CORNER_REFINE_APRILTAG`` is available as
``corners="apriltag"`` (see :func:`detect_tags` for why it is not the default).

The board frame (OpenCV ``aruco.GridBoard`` convention, metres): the origin is the top-left
outer corner of the top-left tag (the tag with ``first_id``) as the board is printed, x runs
along the columns (to the right on the page), y along the rows (down the page), and
z = x cross y points *into* the board, away from a viewer who faces the printed side: board
points have z = 0 and a camera that sees the printed side sits at negative board z. Tag ids
run row by row from ``first_id``.

Images follow ``realdata.camera``: pinhole, OpenCV axes, integer pixel coordinates are pixel
centres. Calibration uses the distortion-free pinhole of ``Intrinsics.K`` (the project's
images are rectified / registered already).

Command line (wired into ``realdata`` by :func:`add_parsers`)::

    realdata board --board configs/boards/apriltag_36h11_4x3.yaml --out board.pdf [--dpi 300]
    realdata calibrate CAPTURE --board configs/boards/apriltag_36h11_4x3.yaml --out rig.json

``CAPTURE/<scene>/<camera>/rgb.png`` with ``intrinsics.json`` (fx, fy, cx, cy, width, height,
depth_scale) and optionally ``depth.png`` (uint16, ``depth_scale`` metres per unit).

Modules: :mod:`~realdata.calibration.board` (config, board, printable page),
:mod:`~realdata.calibration.detect` (tags and the board pose in one image),
:mod:`~realdata.calibration.rig` (extrinsics, depth check), :mod:`~realdata.calibration.cli`.
"""

from realdata.calibration.board import (
    CAPTION_HEIGHT_M,
    CAPTION_STRIP_M,
    INCH_M,
    PAGE_MARGIN_M,
    BoardConfig,
    CalibrationError,
    board_image,
    get_dictionary,
    load_board,
    make_board,
    tag_centres_board,
    write_board,
)
from realdata.calibration.cli import add_parsers, cmd_board, cmd_calibrate
from realdata.calibration.detect import (
    CORNER_METHODS,
    BoardPose,
    detect_board,
    detect_tags,
    invert_pose,
    make_board_pose,
    make_detector,
    refine_tag_corners,
)
from realdata.calibration.rig import calibrate_rig, depth_check, detect_rig

__all__ = [
    "BoardConfig",
    "BoardPose",
    "CAPTION_HEIGHT_M",
    "CAPTION_STRIP_M",
    "CORNER_METHODS",
    "CalibrationError",
    "INCH_M",
    "PAGE_MARGIN_M",
    "add_parsers",
    "board_image",
    "calibrate_rig",
    "cmd_board",
    "cmd_calibrate",
    "depth_check",
    "detect_board",
    "detect_rig",
    "detect_tags",
    "get_dictionary",
    "invert_pose",
    "load_board",
    "make_board",
    "make_board_pose",
    "make_detector",
    "refine_tag_corners",
    "tag_centres_board",
    "write_board",
]
