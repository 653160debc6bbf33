"""Tags and the board's pose in one image: detection, corner refinement, PnP."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from realdata.calibration.board import BoardConfig, get_dictionary, make_board, tag_centres_board
from realdata.camera import Intrinsics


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
    gray = to_gray(gray)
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


def to_gray(image: np.ndarray) -> np.ndarray:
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
    gray = to_gray(gray)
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
