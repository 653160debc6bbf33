"""Depth completers behind one call: ``complete(rgb, depth_raw, camera) -> depth``.

The network and every classical baseline are used alike by evaluation. Arrays: ``rgb``
(H, W, 3) uint8, ``depth_raw`` (H, W) float32 metres with 0 = invalid, result (H, W) float32
metres.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from scipy import ndimage

from realdata.camera import CameraInfo


class Completer(Protocol):
    name: str

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        """(H, W, 3) uint8, (H, W) float32 m (0 = invalid) -> (H, W) float32 m."""
        ...


def nearest_fill(depth: np.ndarray) -> np.ndarray:
    """(H, W) float metres, 0 = invalid -> every invalid pixel takes its nearest valid value.

    Returns float32; all zeros if no pixel is valid.
    """
    depth = np.asarray(depth, dtype=np.float32)
    valid = depth > 0
    if valid.all() or not valid.any():
        return depth.copy()
    idx = ndimage.distance_transform_edt(~valid, return_distances=False, return_indices=True)
    return depth[idx[0], idx[1]]


class RawInput:
    """The measured depth as it is (holes stay 0): the acquisition error of the paper's row 1."""

    name = "input"

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return np.asarray(depth_raw, np.float32).copy()


class NearestFill:
    """Each hole takes the depth of the nearest valid pixel (Euclidean, in the image)."""

    name = "nearest_fill"

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return nearest_fill(depth_raw)
