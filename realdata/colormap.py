"""The one colour-map helper of the project's figures (reports, previews, benchmarks)."""

from __future__ import annotations

import cv2
import numpy as np

CMAPS = {"turbo": cv2.COLORMAP_TURBO, "inferno": cv2.COLORMAP_INFERNO}


def colorize(
    values: np.ndarray,
    lo: float,
    hi: float,
    valid: np.ndarray | None = None,
    cmap: str = "turbo",
) -> np.ndarray:
    """(H, W) values -> (H, W, 3) uint8 RGB, ``cmap`` over [lo, hi], black where not ``valid``
    (default: where ``values`` <= 0, i.e. no depth)."""
    values = np.asarray(values)
    t = np.clip((values - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
    img = cv2.applyColorMap((t * 255).astype(np.uint8), CMAPS[cmap])[..., ::-1].copy()
    img[~(values > 0 if valid is None else valid)] = 0
    return img
