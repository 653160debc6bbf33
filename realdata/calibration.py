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
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from realdata.camera import Intrinsics
from realdata.config import load_config
from realdata.frames import FrameError, atomic_write_bytes, atomic_write_json, read_png

INCH_M = 0.0254
# White border around the tag area of a printed board, metres (also the tags' quiet zone).
PAGE_MARGIN_M = 0.010
# Height of the caption's capital letters, metres. The caption sits in a strip of
# CAPTION_STRIP_M added to the bottom margin, its top more than one tag cell below the tags.
CAPTION_HEIGHT_M = 0.004
CAPTION_STRIP_M = 0.006


class CalibrationError(RuntimeError):
    """The board was not found (or not well enough) in a camera's image; names the camera."""


@dataclass(frozen=True)
class BoardConfig:
    """A printed grid of AprilTags (``configs/boards/*.yaml``).

    Attributes:
        dictionary: name of the ``cv2.aruco`` predefined dictionary, e.g. "DICT_APRILTAG_36h11".
        cols: number of tags along x (columns, across the page).
        rows: number of tags along y (rows, down the page).
        tag_size_m: side of one tag's outer black square as printed, metres.
        tag_spacing_m: white gap between neighbouring tags, metres.
        first_id: dictionary id of the top-left tag; ids run row by row from it.
    """

    dictionary: str = "DICT_APRILTAG_36h11"
    cols: int = 4
    rows: int = 3
    tag_size_m: float = 0.05
    tag_spacing_m: float = 0.0125
    first_id: int = 0

    def __post_init__(self) -> None:
        if not self.dictionary.startswith("DICT_") or not hasattr(cv2.aruco, self.dictionary):
            raise ValueError(f"dictionary {self.dictionary!r} is not a cv2.aruco dictionary")
        if self.cols < 1 or self.rows < 1:
            raise ValueError(f"cols and rows must be >= 1, got {self.cols}x{self.rows}")
        if not (self.tag_size_m > 0 and self.tag_spacing_m >= 0):
            raise ValueError(
                f"tag_size_m must be > 0 and tag_spacing_m >= 0, got "
                f"{self.tag_size_m} and {self.tag_spacing_m}"
            )
        n_dict = get_dictionary(self).bytesList.shape[0]
        if self.first_id < 0 or self.first_id + self.n_tags > n_dict:
            raise ValueError(
                f"ids {self.first_id}..{self.first_id + self.n_tags - 1} do not fit "
                f"{self.dictionary} ({n_dict} tags)"
            )

    @property
    def n_tags(self) -> int:
        return self.cols * self.rows

    @property
    def ids(self) -> np.ndarray:
        """(cols * rows,) int32 tag ids, row by row."""
        return np.arange(self.first_id, self.first_id + self.n_tags, dtype=np.int32)

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of the tag area in metres (outer tag edges)."""
        return (
            self.cols * self.tag_size_m + (self.cols - 1) * self.tag_spacing_m,
            self.rows * self.tag_size_m + (self.rows - 1) * self.tag_spacing_m,
        )

    def tag_origin_m(self, index: int) -> tuple[float, float]:
        """Board (x, y) in metres of the top-left corner of the tag at row-major ``index``."""
        row, col = divmod(index, self.cols)
        pitch = self.tag_size_m + self.tag_spacing_m
        return col * pitch, row * pitch


def load_board(path: str | Path, overrides: list[str] | None = None) -> BoardConfig:
    """Read a board YAML into :class:`BoardConfig`; ``ConfigError`` names the file and key."""
    return load_config(BoardConfig, path, overrides)


def get_dictionary(cfg: BoardConfig) -> cv2.aruco.Dictionary:
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, cfg.dictionary))


def make_board(cfg: BoardConfig) -> cv2.aruco.GridBoard:
    """The ``cv2.aruco.GridBoard`` of ``cfg`` in the board frame of this module (metres)."""
    return cv2.aruco.GridBoard(
        (cfg.cols, cfg.rows), cfg.tag_size_m, cfg.tag_spacing_m, get_dictionary(cfg), cfg.ids
    )


def tag_centres_board(cfg: BoardConfig) -> dict[int, np.ndarray]:
    """Tag id -> (3,) centre of the tag in the board frame, metres (z = 0)."""
    half = cfg.tag_size_m / 2
    out = {}
    for i, tag_id in enumerate(cfg.ids):
        x, y = cfg.tag_origin_m(i)
        out[int(tag_id)] = np.array([x + half, y + half, 0.0])
    return out


# ----------------------------------------------------------------------------- printing


def _m_to_px(value_m: float, px_per_m: float) -> int:
    return int(round(value_m * px_per_m))


def board_image(cfg: BoardConfig, px_per_m: float, caption: bool = True) -> np.ndarray:
    """The printable board: (H, W) uint8, white page, black tags, at ``px_per_m`` pixels/metre.

    The tag area starts ``round(PAGE_MARGIN_M * px_per_m)`` pixels from the left and top edges
    (that pixel edge is the board origin) and is surrounded by a ``PAGE_MARGIN_M`` white
    margin; with ``caption`` the bottom margin grows by ``CAPTION_STRIP_M`` and holds a line
    (dictionary, tag size, spacing, ids) well outside the tags' quiet zone. Every tag edge is
    rounded to the pixel grid independently, so the printed geometry is exact to half a pixel
    (0.04 mm at 300 dpi).
    """
    width_m, height_m = cfg.size_m
    margin = _m_to_px(PAGE_MARGIN_M, px_per_m)
    w = _m_to_px(width_m, px_per_m) + 2 * margin
    bottom = margin + _m_to_px(CAPTION_STRIP_M, px_per_m) if caption else margin
    h = _m_to_px(height_m, px_per_m) + margin + bottom
    img = np.full((h, w), 255, np.uint8)
    dictionary = get_dictionary(cfg)
    for i, tag_id in enumerate(cfg.ids):
        x0_m, y0_m = cfg.tag_origin_m(i)
        x0, y0 = margin + _m_to_px(x0_m, px_per_m), margin + _m_to_px(y0_m, px_per_m)
        x1 = margin + _m_to_px(x0_m + cfg.tag_size_m, px_per_m)
        y1 = margin + _m_to_px(y0_m + cfg.tag_size_m, px_per_m)
        side = max(x1 - x0, y1 - y0)
        tag = cv2.aruco.generateImageMarker(dictionary, int(tag_id), side, borderBits=1)
        img[y0:y1, x0:x1] = tag[: y1 - y0, : x1 - x0]
    if caption:
        text = (
            f"{cfg.dictionary}  {cfg.cols}x{cfg.rows} tags  tag {cfg.tag_size_m * 1000:g} mm  "
            f"gap {cfg.tag_spacing_m * 1000:g} mm  ids {cfg.first_id}-"
            f"{cfg.first_id + cfg.n_tags - 1}  print at 100%"
        )
        font = cv2.FONT_HERSHEY_SIMPLEX
        (_, th), _ = cv2.getTextSize(text, font, 1.0, 1)
        scale = CAPTION_HEIGHT_M * px_per_m / th
        thickness = max(1, int(round(scale * 1.5)))
        (tw, th), _ = cv2.getTextSize(text, font, scale, thickness)
        if tw > w - 2 * margin:  # a narrow board: shrink the caption to the tag width
            scale *= (w - 2 * margin) / tw
            (tw, th), _ = cv2.getTextSize(text, font, scale, thickness)
        baseline_y = h - bottom + _m_to_px(PAGE_MARGIN_M, px_per_m) // 2 + th
        cv2.putText(img, text, (margin, baseline_y), font, scale, 0, thickness, cv2.LINE_AA)
    return img


def write_board(cfg: BoardConfig, path: str | Path, dpi: float = 300) -> Path:
    """Write the board at true physical scale, as chosen by the suffix of ``path``: PDF (one
    page the size of the board image, black and white) or PNG (8-bit grey, its dpi recorded).
    The image is :func:`board_image` at ``dpi / 0.0254`` pixels per metre. Returns ``path``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".pdf", ".png"):
        raise ValueError(f"{path}: the board is written as .pdf or .png, not {suffix!r}")
    if not dpi > 0:
        raise ValueError(f"dpi must be positive, got {dpi}")
    img = Image.fromarray(board_image(cfg, dpi / INCH_M))
    buf = io.BytesIO()
    if suffix == ".pdf":
        # Bilevel, so that Pillow stores it losslessly (CCITT G4) instead of as a JPEG.
        img = img.convert("1", dither=Image.Dither.NONE)
        img.save(buf, format="PDF", resolution=float(dpi))
    else:
        img.save(buf, format="PNG", dpi=(dpi, dpi))
    atomic_write_bytes(path, buf.getvalue())
    return path


# ----------------------------------------------------------------------------- detection


@dataclass(frozen=True)
class BoardPose:
    """The board as one camera saw it.

    Attributes:
        T_cam_board: (4, 4) board-to-camera transform, metres (``T_world_cam`` is its inverse
            when the world is the board frame).
        ids: ids of the board's tags that were detected, ascending.
        n_corners: number of tag corners used by PnP (4 per tag).
        reprojection_rms_px: root mean square over those corners of the 2D distance between
            the detected corner and the corner projected with the pose, pixels.
        centres_px: (N, 2) float64 projected centres (u, v) of the seen tags, pixels, in the
            order of ``ids``.
        centres_cam: (N, 3) float64 centres of the seen tags in the camera frame, metres.
    """

    T_cam_board: np.ndarray
    ids: tuple[int, ...]
    n_corners: int
    reprojection_rms_px: float
    centres_px: np.ndarray
    centres_cam: np.ndarray

    @property
    def T_board_cam(self) -> np.ndarray:
        """(4, 4) camera-to-board transform (the camera's ``T_world_cam``)."""
        return invert_pose(self.T_cam_board)


def invert_pose(T: np.ndarray) -> np.ndarray:
    """Inverse of a (4, 4) rigid transform."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


CORNER_METHODS = ("edges", "apriltag")


def make_detector(cfg: BoardConfig, corners: str = "edges") -> cv2.aruco.ArucoDetector:
    """An ``ArucoDetector`` for the board's dictionary.

    ``corners="edges"``: aruco's own candidate search without corner refinement (the corners
    are then refined by :func:`refine_tag_corners`); ``"apriltag"``: with OpenCV's
    ``CORNER_REFINE_APRILTAG`` (AprilTag quad detection and edge refinement).
    """
    if corners not in CORNER_METHODS:
        raise ValueError(f"corner method {corners!r} is not one of {CORNER_METHODS}")
    params = cv2.aruco.DetectorParameters()
    # Read each bit from the middle 40 % of its cell (default 74 %): on blurred tags of
    # ~30 px (4 px cells) the default lost 10 of 48 tags in renders at 0.9-1 m, this none.
    params.perspectiveRemoveIgnoredMarginPerCell = 0.3
    params.cornerRefinementMethod = (
        cv2.aruco.CORNER_REFINE_NONE if corners == "edges" else cv2.aruco.CORNER_REFINE_APRILTAG
    )
    return cv2.aruco.ArucoDetector(get_dictionary(cfg), params)


def refine_tag_corners(
    gray: np.ndarray, quad: np.ndarray, cells: int, iterations: int = 2
) -> np.ndarray | None:
    """Sub-pixel corners of one tag from straight lines fitted to its four outer edges.

    Along each edge (its middle 76 %, away from the corners) the image is sampled on short
    profiles across the edge (bilinear, 0.25 px steps, reaching 0.8 cell inwards and outwards,
    i.e. within the black border and its white quiet zone). The edge point of a profile is
    first where it crosses half-way between its dark and bright level, then the centroid of
    its rising gradient around that point; a symmetric blur moves neither. A total-least-
    squares line goes through each edge's points (refitted without points more than 3 median
    deviations off), and the corners are where neighbouring lines meet. Done ``iterations``
    times from the refined corners.

    Args:
        gray: (H, W) uint8 image.
        quad: (4, 2) corners (u, v) in pixels, OpenCV convention (integers are pixel centres),
            in aruco order (clockwise on the image from the tag's top-left), within ~1 px.
        cells: the tag's side in cells (data bits + 2 border bits; 8 for 36h11).

    Returns:
        (4, 2) float64 refined corners, or None when an edge has too few usable profiles
        (low contrast, out of the image) or the result moved more than a cell.
    """
    q0 = np.asarray(quad, np.float64).reshape(4, 2)
    q = q0.copy()
    for _ in range(iterations):
        edges = np.roll(q, -1, axis=0) - q  # (4, 2) from corner k to k + 1
        lengths = np.linalg.norm(edges, axis=1)
        if lengths.min() < 4:
            return None
        cell = lengths.mean() / cells
        reach = float(np.clip(0.8 * cell, 1.5, 8.0))
        along = edges / lengths[:, None]
        normal = np.stack([along[:, 1], -along[:, 0]], axis=1)
        outward = np.sign(np.sum((q + edges / 2 - q.mean(axis=0)) * normal, axis=1))
        normal *= outward[:, None]
        t = np.linspace(0.12, 0.88, int(np.clip(lengths.max() * 0.76, 6, 200)))
        n_half = int(np.ceil(reach / 0.25))
        s = 0.25 * np.arange(-n_half, n_half + 1)  # (S,) ascending: inside -> 0 -> outside
        pts = (
            q[:, None, None, :]
            + t[None, :, None, None] * edges[:, None, None, :]
            + s[None, None, :, None] * normal[:, None, None, :]
        )  # (4, T, S, 2)
        n_t, n_s = len(t), len(s)
        maps = pts.reshape(4 * n_t, n_s, 2).astype(np.float32)
        prof = cv2.remap(
            gray,
            maps[..., 0],
            maps[..., 1],
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        ).astype(np.float64)  # (4T, S)
        inside = s <= 0
        lo_idx = np.argmin(np.where(inside, prof, np.inf), axis=1)
        lo = prof[np.arange(len(prof)), lo_idx]
        hi = np.max(np.where(s >= 0, prof, -np.inf), axis=1)
        mid = (lo + hi) / 2
        above = (np.arange(n_s)[None, :] > lo_idx[:, None]) & (prof >= mid[:, None])
        j = np.argmax(above, axis=1)
        inside_img = np.all(
            (maps[..., 0] >= 0)
            & (maps[..., 0] <= gray.shape[1] - 1)
            & (maps[..., 1] >= 0)
            & (maps[..., 1] <= gray.shape[0] - 1),
            axis=1,
        )
        ok = above.any(axis=1) & (j > 0) & (hi - lo >= 10) & inside_img
        rows = np.arange(len(prof))
        jm = np.maximum(j - 1, 0)
        p0, p1 = prof[rows, jm], prof[rows, j]
        frac = np.where(p1 > p0, (mid - p0) / np.where(p1 > p0, p1 - p0, 1.0), 0.5)
        cross = s[jm] + frac * (s[j] - s[jm])  # (4T,) half-way crossing along the normal, px
        # Then the centroid of the rising gradient within 0.75 reach of that crossing: on
        # area-sampled pixels, linearly interpolated, it is exact where the half-way crossing
        # errs by up to 0.08 px with the edge's sub-pixel phase.
        grad = np.diff(prof, axis=1)
        s_mid = (s[:-1] + s[1:]) / 2
        near = np.abs(s_mid[None, :] - cross[:, None]) <= 0.75 * reach
        weight = np.clip(grad, 0, None) * near
        total = weight.sum(axis=1)
        ok &= total > 0
        cross = np.where(total > 0, (weight * s_mid).sum(axis=1) / np.maximum(total, 1e-12), cross)
        base = (q[:, None, :] + t[None, :, None] * edges[:, None, :]).reshape(-1, 2)
        edge_pts = (base + cross[:, None] * np.repeat(normal, n_t, axis=0)).reshape(4, n_t, 2)
        ok = ok.reshape(4, n_t)
        lines = []
        for k in range(4):
            e = edge_pts[k][ok[k]]
            if len(e) < max(3, n_t // 3):
                return None
            for _fit in range(2):  # fit, drop points far off the line, fit again
                centre = e.mean(axis=0)
                direction = np.linalg.svd(e - centre)[2][0]
                off = (e - centre) @ np.array([direction[1], -direction[0]])
                keep = np.abs(off) <= max(0.3, 3 * np.median(np.abs(off)))
                if keep.sum() < 3:
                    return None
                e = e[keep]
            lines.append((centre, direction))
        new_q = np.empty((4, 2))
        for k in range(4):  # corner k lies on edges k - 1 and k
            (p_a, d_a), (p_b, d_b) = lines[k - 1], lines[k]
            A = np.column_stack([d_a, -d_b])
            if abs(np.linalg.det(A)) < 1e-6:
                return None
            step = np.linalg.solve(A, p_b - p_a)
            new_q[k] = p_a + step[0] * d_a
        q = new_q
    if np.max(np.linalg.norm(q - q0, axis=1)) > max(1.5, lengths.mean() / cells):
        return None
    return q


def detect_tags(
    gray: np.ndarray, cfg: BoardConfig, corners: str = "edges"
) -> tuple[list[np.ndarray], np.ndarray]:
    """The board's tags in one image: ([(4, 2) float64 corners, ...], (N,) int32 ids).

    Only ids of the board are kept, in ascending order; corners are in pixels, OpenCV
    convention (integers are pixel centres), in aruco order (the tag's top-left, top-right,
    bottom-right, bottom-left corner in the board frame).

    ``corners="edges"`` (default) refines aruco's candidates with :func:`refine_tag_corners`
    and drops a tag whose refinement fails. ``"apriltag"`` uses OpenCV's
    ``CORNER_REFINE_APRILTAG`` and shifts its corners by -0.5 px, as the AprilTag code puts
    pixel centres at +0.5. Measured on boards rendered at 640x480, 0.6-1 m, OpenCV 4.11: its
    corners are +0.47 px off before that shift and 0.2-0.35 px RMS off after it (2.4 mm and
    0.23 degrees of camera pose error on a near-frontal view at 0.6 m), it loses up to 2 of
    12 tags at 35-40 degrees and takes 3-4x as long; the edge fit gives 0.02-0.12 px RMS, all
    12 tags and 0.07 mm / 0.007 degrees on that view. A duplicated id keeps its first
    detection.
    """
    gray = _to_gray(gray)
    found, ids, _ = make_detector(cfg, corners).detectMarkers(gray)
    if ids is None or len(ids) == 0:
        return [], np.zeros(0, np.int32)
    ids = ids.ravel().astype(np.int32)
    cells = get_dictionary(cfg).markerSize + 2
    out_corners, out_ids = [], []
    for i in np.argsort(ids):
        if ids[i] not in cfg.ids or ids[i] in out_ids:
            continue
        quad = found[i].reshape(4, 2).astype(np.float64)
        if corners == "edges":
            quad = refine_tag_corners(gray, quad, cells)
            if quad is None:
                continue
        else:
            quad = quad - 0.5
        out_corners.append(quad)
        out_ids.append(int(ids[i]))
    return out_corners, np.array(out_ids, np.int32)


def _to_gray(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 4:
        img = img[..., :3]
    if img.ndim == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY)
    if img.ndim != 2 or img.dtype != np.uint8:
        raise ValueError(
            f"board images must be (H, W) or (H, W, 3) uint8, got {img.dtype} {img.shape}"
        )
    return img


def detect_board(
    gray: np.ndarray,
    intr: Intrinsics,
    cfg: BoardConfig,
    min_tags: int = 2,
    corners: str = "edges",
) -> BoardPose | None:
    """Find the board in one image and solve its pose.

    The tags' corners (:func:`detect_tags`) go through ``GridBoard.matchImagePoints`` into
    ``solvePnP`` (``SOLVEPNP_IPPE``, the planar solver) and ``solvePnPRefineLM``, with the
    distortion-free pinhole ``intr.K``.

    Args:
        gray: (H, W) uint8 image (an (H, W, 3) RGB image is converted), H x W of ``intr``.
        intr: pinhole intrinsics of the image; no lens distortion is modelled.
        cfg: the board.
        min_tags: fewest board tags accepted; with fewer the board counts as not found.
        corners: the corner method of :func:`detect_tags`, "edges" or "apriltag".

    Returns:
        The :class:`BoardPose`, or None when fewer than ``min_tags`` of the board's tags were
        detected.
    """
    gray = _to_gray(gray)
    if gray.shape != (intr.height, intr.width):
        raise ValueError(f"image shape {gray.shape} != intrinsics {intr.height}x{intr.width}")
    quads, ids = detect_tags(gray, cfg, corners)
    if len(ids) < max(min_tags, 1):
        return None
    quads = [q.reshape(1, 4, 2).astype(np.float32) for q in quads]
    obj, img = make_board(cfg).matchImagePoints(quads, ids)
    obj = obj.reshape(-1, 3).astype(np.float64)
    img = img.reshape(-1, 2).astype(np.float64)
    K, dist = intr.K, np.zeros(5)
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return None
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.ravel()
    return make_board_pose(T, cfg, intr, ids, n_corners=len(obj), reprojection_rms_px=rms)


def make_board_pose(
    T_cam_board: np.ndarray,
    cfg: BoardConfig,
    intr: Intrinsics,
    ids: np.ndarray | list[int] | None = None,
    n_corners: int = 0,
    reprojection_rms_px: float = 0.0,
) -> BoardPose:
    """A :class:`BoardPose` for a known (4, 4) board-to-camera transform (metres).

    The tag centres of ``ids`` (default: all the board's tags) are put into the camera frame
    and projected with ``intr.K``. :func:`detect_board` builds its result with it; tests and
    simulations use it for a pose known exactly.
    """
    T = np.asarray(T_cam_board, np.float64)
    ids = cfg.ids if ids is None else np.asarray(ids, np.int32)
    centres = tag_centres_board(cfg)
    centres_board = np.stack([centres[int(i)] for i in ids])
    centres_cam = centres_board @ T[:3, :3].T + T[:3, 3]
    centres_px = (centres_cam @ intr.K.T)[:, :2] / centres_cam[:, 2:3]
    return BoardPose(
        T_cam_board=T,
        ids=tuple(int(i) for i in ids),
        n_corners=int(n_corners),
        reprojection_rms_px=float(reprojection_rms_px),
        centres_px=centres_px,
        centres_cam=centres_cam,
    )


def detect_rig(
    images: dict[str, np.ndarray],
    intrinsics: dict[str, Intrinsics],
    cfg: BoardConfig,
    min_tags: int = 2,
    corners: str = "edges",
) -> dict[str, BoardPose]:
    """:func:`detect_board` for every camera; CalibrationError names a camera without board."""
    poses = {}
    for name in images:
        if name not in intrinsics:
            raise CalibrationError(f"camera {name!r}: no intrinsics given")
        try:
            pose = detect_board(images[name], intrinsics[name], cfg, min_tags, corners)
        except ValueError as err:
            raise CalibrationError(f"camera {name!r}: {err}") from err
        if pose is None:
            raise CalibrationError(
                f"camera {name!r}: board not found (fewer than {min_tags} of its "
                f"{cfg.n_tags} {cfg.dictionary} tags {cfg.first_id}-"
                f"{cfg.first_id + cfg.n_tags - 1} detected)"
            )
        poses[name] = pose
    return poses


def calibrate_rig(
    images: dict[str, np.ndarray],
    intrinsics: dict[str, Intrinsics],
    cfg: BoardConfig,
    min_tags: int = 2,
    corners: str = "edges",
) -> dict[str, np.ndarray]:
    """Camera name -> (4, 4) ``T_world_cam`` (camera-to-world, metres), world = board frame.

    Args:
        images: camera name -> (H, W) uint8 (or (H, W, 3) RGB) image of the board.
        intrinsics: camera name -> its :class:`Intrinsics`.
        cfg: the board; min_tags, corners: as in :func:`detect_board`.

    Raises:
        CalibrationError: naming the first camera whose image does not show the board (at
            least ``min_tags`` of its tags) or that has no intrinsics.
    """
    poses = detect_rig(images, intrinsics, cfg, min_tags, corners)
    return {name: pose.T_board_cam for name, pose in poses.items()}


# ----------------------------------------------------------------------------- depth check


def depth_check(
    depth_m: np.ndarray,
    pose: BoardPose,
    intr: Intrinsics,
    window: int = 5,
    min_depth_spread_m: float = 0.02,
) -> dict:
    """Compare a camera's measured depth with the board's depth predicted by its PnP pose.

    At each seen tag's centre pixel (``pose.centres_px`` rounded) the measured depth is the
    median of the valid pixels (> 0, finite) of a ``window x window`` patch; a patch without
    a valid pixel drops the tag. The predicted depth is the median, over the same valid
    pixels, of the z of the board plane as PnP placed it: the camera-frame z of the tag centre
    (``pose.centres_cam``), corrected for the plane's slope between the exact centre and the
    pixels sampled (on a board tilted by 40 degrees at 0.9 m that slope is ~1 mm a pixel,
    which would otherwise bias the fitted scale by up to 0.5 %). Since the median commutes
    with ``scale * z + bias``, an ideal sensor gives back its scale and bias exactly.
    ``measured = scale * predicted + bias`` is fitted by least squares. When the predicted
    depths span less than ``min_depth_spread_m`` (or fewer than 2 tags remain) the scale is
    not identifiable: it is fixed to 1 and only the bias is fitted (``fit == "bias_only"``).

    Args:
        depth_m: (H, W) z-depth in metres, 0 = hole, registered to the image of ``pose``.
        pose: the board as detected in that image.
        intr: intrinsics of that image.

    Returns:
        ``{"bias_m", "scale", "residual_rms_m", "n", "fit", "note"}``: ``n`` tags used,
        ``fit`` "scale_and_bias", "bias_only" or "none" (no valid depth at any tag; the
        numbers are then NaN), ``note`` a sentence on what was fitted.
    """
    depth = np.asarray(depth_m, np.float64)
    if depth.shape != (intr.height, intr.width):
        raise ValueError(f"depth shape {depth.shape} != intrinsics {intr.height}x{intr.width}")
    r = window // 2
    normal = pose.T_cam_board[:3, 2]  # the board plane: normal . X = normal . t
    offset = float(normal @ pose.T_cam_board[:3, 3])
    measured, predicted = [], []
    for u, v in pose.centres_px:
        ui, vi = int(round(u)), int(round(v))
        if not (0 <= ui < intr.width and 0 <= vi < intr.height):
            continue
        v0, u0 = max(vi - r, 0), max(ui - r, 0)
        patch = depth[v0 : vi + r + 1, u0 : ui + r + 1]
        valid = np.isfinite(patch) & (patch > 0)
        if not valid.any():
            continue
        vv, uu = np.nonzero(valid)
        rays = np.stack(
            [(uu + u0 - intr.cx) / intr.fx, (vv + v0 - intr.cy) / intr.fy, np.ones(len(uu))], 1
        )
        measured.append(float(np.median(patch[valid])))
        predicted.append(float(np.median(offset / (rays @ normal))))
    m, p = np.array(measured), np.array(predicted)
    n = len(m)
    if n == 0:
        return {
            "bias_m": float("nan"),
            "scale": float("nan"),
            "residual_rms_m": float("nan"),
            "n": 0,
            "fit": "none",
            "note": "no valid depth at any seen tag centre",
        }
    if n >= 2 and p.max() - p.min() >= min_depth_spread_m:
        A = np.stack([p, np.ones_like(p)], axis=1)
        (scale, bias), *_ = np.linalg.lstsq(A, m, rcond=None)
        fit = "scale_and_bias"
        note = f"measured = scale * predicted + bias over {n} tag centres"
    else:
        scale, bias = 1.0, float(np.mean(m - p))
        fit = "bias_only"
        note = (
            f"predicted depths span {p.max() - p.min():.4f} m < {min_depth_spread_m} m "
            f"over {n} tag(s): scale fixed to 1, bias only"
        )
    residual = m - (scale * p + bias)
    return {
        "bias_m": float(bias),
        "scale": float(scale),
        "residual_rms_m": float(np.sqrt(np.mean(residual**2))),
        "n": n,
        "fit": fit,
        "note": note,
    }


# ----------------------------------------------------------------------------- command line


def _read_capture_camera(folder: Path) -> tuple[np.ndarray, Intrinsics, np.ndarray | None]:
    """One camera folder -> (gray image, intrinsics, depth in metres or None)."""
    intr_path = folder / "intrinsics.json"
    if not intr_path.is_file():
        raise FrameError(intr_path, "intrinsics file is missing")
    try:
        meta = json.loads(intr_path.read_text())
        intr = Intrinsics.from_dict(meta)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
        raise FrameError(intr_path, f"not valid intrinsics ({err!r})") from err
    rgb = read_png(folder / "rgb.png", "rgb")
    if rgb.shape[:2] != (intr.height, intr.width):
        raise FrameError(
            folder / "rgb.png",
            f"size {rgb.shape[1]}x{rgb.shape[0]} != intrinsics {intr.width}x{intr.height}",
        )
    if rgb.dtype != np.uint8:
        raise FrameError(folder / "rgb.png", f"expected uint8, got {rgb.dtype}")
    depth = None
    depth_path = folder / "depth.png"
    if depth_path.exists():
        units = read_png(depth_path, "depth")
        if units.dtype != np.uint16 or units.shape != (intr.height, intr.width):
            raise FrameError(
                depth_path,
                f"expected uint16 {intr.width}x{intr.height}, got {units.dtype} {units.shape}",
            )
        scale = meta.get("depth_scale")
        if isinstance(scale, bool) or not isinstance(scale, int | float) or not scale > 0:
            raise FrameError(intr_path, f"depth.png given but depth_scale is {scale!r}")
        depth = units.astype(np.float64) * float(scale)
    return _to_gray(rgb), intr, depth


def cmd_board(args: argparse.Namespace) -> int:
    """Write a printable AprilTag board (PDF or PNG at true scale)."""
    try:
        cfg = load_board(args.board)
        path = write_board(cfg, args.out, dpi=args.dpi)
    except (ValueError, OSError) as err:
        print(f"realdata board: {err}", file=sys.stderr)
        return 2
    w, h = cfg.size_m
    print(
        f"wrote {path}: {cfg.cols}x{cfg.rows} {cfg.dictionary} tags of "
        f"{cfg.tag_size_m * 1000:g} mm, tag area {w * 1000:g} x {h * 1000:g} mm at {args.dpi:g} "
        "dpi; print at 100% and measure a tag"
    )
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Camera poses of a capture's rig from the board (world = board frame) -> rig.json."""
    prog = "realdata calibrate"
    try:
        cfg = load_board(args.board)
        capture = Path(args.capture)
        if not capture.is_dir():
            raise FrameError(capture, "capture folder not found")
        scenes = sorted(p for p in capture.iterdir() if p.is_dir())
        if args.scene is not None:
            scene = capture / args.scene
            if not scene.is_dir():
                raise FrameError(scene, "scene folder not found")
        elif scenes:
            scene = scenes[0]
        else:
            raise FrameError(capture, "no scene folders in the capture")
        cam_dirs = sorted(p for p in scene.iterdir() if p.is_dir())
        if not cam_dirs:
            raise FrameError(scene, "no camera folders in the scene")
        images, intrinsics, depths = {}, {}, {}
        for d in cam_dirs:
            images[d.name], intrinsics[d.name], depths[d.name] = _read_capture_camera(d)
        poses = detect_rig(images, intrinsics, cfg)
    except (ValueError, OSError, CalibrationError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    rig = {}
    for name, pose in poses.items():
        entry = {
            "T_world_cam": pose.T_board_cam.tolist(),
            "reprojection_rms_px": pose.reprojection_rms_px,
            "tags_seen": list(pose.ids),
        }
        if depths[name] is not None:
            check = depth_check(depths[name], pose, intrinsics[name])
            # JSON has no NaN: a check without any valid depth writes null.
            entry["depth_check"] = {
                k: None if isinstance(v, float) and not np.isfinite(v) else v
                for k, v in check.items()
            }
        rig[name] = entry
    try:
        atomic_write_json(args.out, rig)
    except OSError as err:
        print(f"{prog}: {args.out}: {err}", file=sys.stderr)
        return 2
    print(f"{scene}: {len(rig)} cameras -> {args.out}")
    for name, entry in rig.items():
        pos = np.array(entry["T_world_cam"])[:3, 3]
        line = (
            f"  {name}: {len(entry['tags_seen'])} tags, reprojection "
            f"{entry['reprojection_rms_px']:.2f} px, at ({pos[0]:+.3f}, {pos[1]:+.3f}, "
            f"{pos[2]:+.3f}) m"
        )
        dc = entry.get("depth_check")
        if dc is not None and dc["fit"] == "none":
            line += f", depth check: {dc['note']}"
        elif dc is not None:
            line += (
                f", depth bias {dc['bias_m'] * 1000:+.1f} mm scale {dc['scale']:.4f} "
                f"({dc['fit']}, {dc['n']} tags, rms {dc['residual_rms_m'] * 1000:.1f} mm)"
            )
        print(line)
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add the ``board`` and ``calibrate`` subcommands to a ``realdata`` subparsers object;
    each sets ``func`` (returns 0, or 2 with a message on stderr)."""
    board = sub.add_parser("board", help=cmd_board.__doc__.splitlines()[0])
    board.add_argument("--board", required=True, type=Path, help="board YAML")
    board.add_argument("--out", required=True, type=Path, help="board.pdf or board.png")
    board.add_argument("--dpi", type=float, default=300.0, help="pixels per inch (300)")
    board.set_defaults(func=cmd_board)

    cal = sub.add_parser("calibrate", help=cmd_calibrate.__doc__.splitlines()[0])
    cal.add_argument(
        "capture", type=Path, help="CAPTURE folder: <scene>/<camera>/{rgb.png, intrinsics.json}"
    )
    cal.add_argument("--board", required=True, type=Path, help="board YAML")
    cal.add_argument("--out", required=True, type=Path, help="rig.json to write")
    cal.add_argument("--scene", default=None, help="scene folder to use (default: first sorted)")
    cal.set_defaults(func=cmd_calibrate)
