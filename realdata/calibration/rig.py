"""A rig's extrinsics from the board seen by every camera, and each camera's depth checked
against the board plane."""

from __future__ import annotations

import numpy as np

from realdata.calibration.board import BoardConfig, CalibrationError
from realdata.calibration.detect import BoardPose, detect_board
from realdata.camera import Intrinsics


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
