"""Figure helpers of the benchmark scripts: colour-mapped depth and captioned panels."""

from __future__ import annotations

import cv2
import numpy as np

from realdata.colormap import colorize as rgb_colorize


def colorize(values: np.ndarray, lo: float, hi: float, valid: np.ndarray) -> np.ndarray:
    """(H, W) values -> (H, W, 3) BGR turbo colours over [lo, hi], black where not valid (for
    ``cv2.imwrite``; :func:`realdata.colormap.colorize` in BGR order)."""
    return rgb_colorize(values, lo, hi, valid)[..., ::-1].copy()


def label(img: np.ndarray, text: str) -> np.ndarray:
    """A copy of ``img`` with ``text`` on a dark strip at the top."""
    out = img.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 24), (0, 0, 0), -1)
    cv2.putText(out, text, (6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out
