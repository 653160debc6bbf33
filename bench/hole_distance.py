"""How far a hole pixel is from the nearest measured pixel, and the bins the benchmarks use."""

from __future__ import annotations

import cv2
import numpy as np

DISTANCE_BINS = (0, 2, 5, 10, 20, 40)
"""Lower edges (px) of the distance bins of ``bench/real_base.py`` and
``bench/fill_distance.py``; the last is open."""


def hole_distance(depth_raw: np.ndarray) -> np.ndarray:
    """(H, W) float32: the Euclidean distance in pixels from each pixel to the nearest
    measured pixel (``depth_raw`` > 0; OpenCV's 3x3 distance transform, 0 on measured
    pixels, 1 next to one)."""
    return cv2.distanceTransform((depth_raw <= 0).astype(np.uint8), cv2.DIST_L2, 3)


def distance_bin(d: np.ndarray) -> np.ndarray:
    """Index into :data:`DISTANCE_BINS` of each distance ``d`` (px)."""
    return np.digitize(d, DISTANCE_BINS[1:])


def bin_label(i: int) -> str:
    """``"lo-hi"`` of bin ``i`` of :data:`DISTANCE_BINS`, ``"lo+"`` for the last."""
    lo = DISTANCE_BINS[i]
    return f"{lo}-{DISTANCE_BINS[i + 1]}" if i + 1 < len(DISTANCE_BINS) else f"{lo}+"
