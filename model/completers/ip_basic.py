"""IP-Basic ``fill_in_fast`` (Ku et al. 2018), a morphological fill."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import ClassVar

import cv2
import numpy as np

from model.completers.base import as_depth
from realdata.camera import CameraInfo

# Kernels of kujason/ip_basic ip_basic/depth_map_utils.py.
FULL_KERNEL_5 = np.ones((5, 5), np.uint8)
FULL_KERNEL_7 = np.ones((7, 7), np.uint8)
FULL_KERNEL_31 = np.ones((31, 31), np.uint8)
DIAMOND_KERNEL_5 = np.array(
    [
        [0, 0, 1, 0, 0],
        [0, 1, 1, 1, 0],
        [1, 1, 1, 1, 1],
        [0, 1, 1, 1, 0],
        [0, 0, 1, 0, 0],
    ],
    dtype=np.uint8,
)


def ip_basic_fill(
    depth: np.ndarray,
    max_depth: float = 100.0,
    custom_kernel: np.ndarray = DIAMOND_KERNEL_5,
    extrapolate: bool = False,
    blur_type: str = "bilateral",
    scale: float = 1.0,
) -> np.ndarray:
    """IP-Basic ``fill_in_fast`` (Ku et al. 2018, "In Defense of Classical Image Processing").

    A port of ``fill_in_fast`` in kujason/ip_basic ``ip_basic/depth_map_utils.py`` with its
    constants, which are tuned for KITTI lidar in metres: invert valid depths (> 0.1) as
    ``max_depth - d``, dilate with ``custom_kernel``, close with a 5x5 full kernel, fill empty
    pixels (< 0.1) by a 7x7 full dilation, optionally extend the top pixel of every column to
    the top of the image and dilate 31x31, median blur 5, then bilateral (d=5,
    sigmaColor=1.5, sigmaSpace=2.0) or masked 5x5 Gaussian blur, and invert back.

    Args:
        depth: (H, W) float metres, 0 = invalid.
        max_depth: inversion offset in the units of ``depth * scale`` (default 100.0, the
            original's KITTI value). Depths >= ``max_depth - 0.1`` are lost.
        custom_kernel: (k, k) uint8 kernel of the first dilation (default 5x5 diamond).
        extrapolate: the original's KITTI option to extend each column's top pixel upwards.
        blur_type: ``"bilateral"`` (default, the original's recommendation) or ``"gaussian"``.
        scale: an addition to the original: depth is multiplied by it before the pipeline
            and divided after (e.g. 10 puts a 0.4 m bench scene in KITTI-like numbers).

    Returns:
        (H, W) float32 metres. Valid pixels are *not* kept: the dilation and the blurs change
        them too. Holes wider than the dilations reach (about 7 px) stay 0 unless
        ``extrapolate``. Unlike the original, pixels the pipeline leaves below its 0.1
        threshold come back as 0 (the original returns their inverted-domain value) and
        nothing is negative.

    The trap: ``sigmaColor=1.5`` is in inverted-depth units. With ``max_depth=100`` valid
    pixels sit near 99.6 and empty ones at 0, so the bilateral never mixes them; with a small
    ``max_depth`` (e.g. 1.0 for a 0.4 m scene: valid ~0.6, empty 0) the empty pixels get
    weight and are averaged in, dragging the inverted value towards 0, i.e. the depth towards
    ``max_depth``, near every remaining hole. Keep the default or scale the input instead.
    """
    depth = as_depth(depth)
    if blur_type not in ("bilateral", "gaussian"):
        raise ValueError(f"blur_type must be 'bilateral' or 'gaussian', got {blur_type!r}")
    if not scale > 0:
        raise ValueError(f"scale must be positive, got {scale}")
    depth_map = depth * np.float32(scale)

    # Invert
    valid_pixels = depth_map > 0.1
    depth_map[valid_pixels] = max_depth - depth_map[valid_pixels]

    # Dilate
    depth_map = cv2.dilate(depth_map, custom_kernel)

    # Hole closing
    depth_map = cv2.morphologyEx(depth_map, cv2.MORPH_CLOSE, FULL_KERNEL_5)

    # Fill empty spaces with dilated values
    empty_pixels = depth_map < 0.1
    dilated = cv2.dilate(depth_map, FULL_KERNEL_7)
    depth_map[empty_pixels] = dilated[empty_pixels]

    if extrapolate:
        top_row_pixels = np.argmax(depth_map > 0.1, axis=0)
        top_pixel_values = depth_map[top_row_pixels, np.arange(depth_map.shape[1])]
        rows = np.arange(depth_map.shape[0])[:, None]
        above = rows < top_row_pixels[None, :]
        depth_map = np.where(above, top_pixel_values[None, :], depth_map).astype(np.float32)
        empty_pixels = depth_map < 0.1
        dilated = cv2.dilate(depth_map, FULL_KERNEL_31)
        depth_map[empty_pixels] = dilated[empty_pixels]

    # Median blur
    depth_map = cv2.medianBlur(depth_map, 5)

    # Bilateral or Gaussian blur
    if blur_type == "bilateral":
        depth_map = cv2.bilateralFilter(depth_map, 5, 1.5, 2.0)
    else:
        valid_pixels = depth_map > 0.1
        blurred = cv2.GaussianBlur(depth_map, (5, 5), 0)
        depth_map[valid_pixels] = blurred[valid_pixels]

    # Invert
    valid_pixels = depth_map > 0.1
    out = np.zeros_like(depth_map)
    out[valid_pixels] = (max_depth - depth_map[valid_pixels]) / scale
    return np.maximum(out, 0.0).astype(np.float32)


@dataclass(frozen=True)
class IPBasicFill:
    """IP-Basic ``fill_in_fast`` (:func:`ip_basic_fill`).

    Args:
        max_depth: inversion offset, default 100.0 (KITTI metres; see the trap documented in
            :func:`ip_basic_fill` before lowering it).
        blur_type: ``"bilateral"`` (default) or ``"gaussian"``.
        extrapolate: extend each column's top pixel upwards, default False.
        scale: multiply depth by this before the pipeline, divide after; default 1.0.
    """

    name: ClassVar[str] = "ip_basic"
    max_depth: float = 100.0
    blur_type: str = "bilateral"
    extrapolate: bool = False
    scale: float = 1.0

    def complete(self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo) -> np.ndarray:
        return ip_basic_fill(depth_raw, **asdict(self))
