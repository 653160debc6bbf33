"""The raw input, the nearest valid pixel and OpenCV Telea inpainting."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import ClassVar

import cv2
import numpy as np
from scipy import ndimage

from model.completers.base import as_depth
from realdata.camera import CameraInfo


def nearest_fill(depth: np.ndarray) -> np.ndarray:
    """(H, W) float metres, 0 = invalid -> every invalid pixel takes its nearest valid value.

    Nearest in the image, Euclidean distance; valid pixels keep their value. Returns float32;
    all zeros if no pixel is valid.

    >>> nearest_fill(np.array([[0, 2.0, 0, 0, 5.0]], np.float32)).tolist()
    [[2.0, 2.0, 2.0, 5.0, 5.0]]
    """
    depth = as_depth(depth)
    valid = depth > 0
    if valid.all() or not valid.any():
        return depth
    idx = ndimage.distance_transform_edt(~valid, return_distances=False, return_indices=True)
    return depth[idx[0], idx[1]]


class RawInput:
    """The measured depth as it is (holes stay 0): the acquisition error of the paper's row 1."""

    name = "input"

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return as_depth(depth_raw, "depth_raw")


class NearestFill:
    """Each hole takes the depth of the nearest valid pixel (Euclidean, in the image)."""

    name = "nearest"

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return nearest_fill(depth_raw)


def telea_fill(depth: np.ndarray, radius_px: int = 5) -> np.ndarray:
    """Fill holes by OpenCV's Telea inpainting (fast marching), computed in uint16 millimetres.

    Args:
        depth: (H, W) float metres, 0 = invalid.
        radius_px: inpainting neighbourhood radius in pixels (``cv2.inpaint``'s
            ``inpaintRadius``), default 5.

    Returns:
        (H, W) float32 metres. Valid pixels keep their exact input value; holes are filled to
        1 mm resolution. All zeros if no pixel is valid.

    ``cv2.inpaint`` on float32 *metres* is badly wrong, not merely imprecise: on the real D415
    frame of ``bench/completer_traps.py`` its hole values spanned -2.0 to +9.4 m (mean abs
    error 0.92 m, 43% negative) where uint16 mm was off by 1.26 mm. Hence the round trip
    through millimetres. (float32 *mm* is as accurate, 1.27 mm, with per-pixel jitter of about
    +-1.4 mm on a flat plane; uint16 quantises to 1 mm and there biased the holes by +0.5 mm.)
    Depths above 65.535 m saturate in the holes' estimates only.
    """
    depth = as_depth(depth)
    if radius_px < 1:
        raise ValueError(f"radius_px must be >= 1, got {radius_px}")
    valid = depth > 0
    if valid.all() or not valid.any():
        return depth
    mm = np.clip(np.rint(depth * 1000.0), 0, 65535).astype(np.uint16)
    holes = (~valid).astype(np.uint8)
    filled = cv2.inpaint(mm, holes, float(radius_px), cv2.INPAINT_TELEA)
    out = filled.astype(np.float32) / np.float32(1000.0)
    out[valid] = depth[valid]
    return out


@dataclass(frozen=True)
class TeleaFill:
    """Telea inpainting of the holes in uint16 mm (:func:`telea_fill`).

    Args:
        radius_px: inpainting radius in pixels, default 5.
    """

    name: ClassVar[str] = "telea"
    radius_px: int = 5

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return telea_fill(depth_raw, **asdict(self))
