"""The completer interface and the checks every completer makes on its inputs."""

from __future__ import annotations

from typing import Protocol

import cv2
import numpy as np

from realdata.camera import CameraInfo


class Completer(Protocol):
    name: str

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        """(H, W, 3) uint8, (H, W) float32 m (0 = invalid) -> (H, W) float32 m."""
        ...


def as_depth(depth: np.ndarray, what: str = "depth") -> np.ndarray:
    """A float32 copy of an (H, W) floating depth map in metres with invalid pixels set to 0.

    Invalid = not finite or <= 0. Integer arrays are refused: they are usually millimetres.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f"{what}: expected an (H, W) array in metres, got shape {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(
            f"{what}: expected a floating (H, W) array in metres (float32), got dtype "
            f"{depth.dtype}; convert integer millimetres with depth_mm * 1e-3"
        )
    out = depth.astype(np.float32, copy=True)
    out[~(np.isfinite(out) & (out > 0))] = 0.0
    return out


def as_rgb(rgb: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Check an (H, W, 3) uint8 image of the depth map's size."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[:2] != tuple(shape):
        raise ValueError(
            f"rgb: expected shape ({shape[0]}, {shape[1]}, 3) to match the depth, got {rgb.shape}"
        )
    if rgb.dtype != np.uint8:
        raise ValueError(f"rgb: expected dtype uint8, got {rgb.dtype}")
    return rgb


def resize_depth_area(depth: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W) float32 metres (0 = invalid) resized to ``size`` = (width, height) pixels: each
    output pixel is the mean of the valid input pixels it overlaps, weighted by the overlap
    (OpenCV's ``INTER_AREA``), 0 where it overlaps none. Shrinking, holes narrower than an
    output pixel close and wider ones stay; enlarging, a pixel overlaps one or two input
    pixels per axis (an integer factor replicates them)."""
    valid = (depth > 0).astype(np.float32)
    measured = np.where(depth > 0, depth, 0).astype(np.float32)
    total = cv2.resize(measured, size, interpolation=cv2.INTER_AREA)
    count = cv2.resize(valid, size, interpolation=cv2.INTER_AREA)
    ok = count > 0
    return np.where(ok, total / np.where(ok, count, 1.0), 0.0).astype(np.float32)


def resize_frame(
    rgb: np.ndarray, depth_raw: np.ndarray, scale: float, depth_resize: str = "area"
) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) uint8 and (H, W) float32 metres (0 = invalid) resized by ``scale`` (each side
    rounded, at least 1 px) as the network's input is: RGB by area (linearly when enlarging),
    the depth as ``depth_resize`` says (``model.inference.DEPTH_RESIZE``:
    :func:`resize_depth_area`, or the pixel nearest each centre)."""
    h, w = depth_raw.shape
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    small = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    if depth_resize == "area":
        return small, resize_depth_area(depth_raw, size)
    return small, cv2.resize(depth_raw, size, interpolation=cv2.INTER_NEAREST_EXACT)
