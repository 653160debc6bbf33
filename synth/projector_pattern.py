"""The dot projector's pattern as an irradiance texture over its field of view."""

from __future__ import annotations

import math

import cv2
import numpy as np

from synth.camera_models import StereoCameraModel


def texture_size(cam: StereoCameraModel) -> tuple[int, int]:
    """(width, height) of the projector texture: ``texture_width`` texels over the horizontal
    field of view, the height from the fields of view's aspect."""
    w = cam.pattern.texture_width
    t_h = math.tan(math.radians(cam.projector_hfov_deg) / 2)
    t_v = math.tan(math.radians(cam.projector_vfov_deg) / 2)
    return w, max(1, round(w * t_v / t_h))


def make_pattern(cam: StereoCameraModel) -> np.ndarray:
    """(H, W) float32 irradiance texture in [0, ~1], row 0 at the top of the projection.

    ``random_dots``: ``dots`` Gaussian dots of angular radius ``dot_sigma_mrad`` at random
    positions (``layout``) drawn from ``pattern.seed`` (peak 1 on average, brightness spread
    ``dot_jitter``); ``image``: the grey image at ``pattern.path`` resampled to the texture,
    scaled to [0, 1] by its data type's maximum.
    """
    p = cam.pattern
    w, h = texture_size(cam)
    if p.kind == "image":
        img = cv2.imread(p.path, cv2.IMREAD_UNCHANGED) if p.path else None
        if img is None:
            raise ValueError(
                f"{p.path or '<empty path>'}: projector pattern image is missing "
                "or not a readable image"
            )
        if img.ndim == 3:
            img = img[..., :3].mean(axis=2)
        top = 65535.0 if img.dtype == np.uint16 else 255.0 if img.dtype == np.uint8 else 1.0
        img = cv2.resize(img.astype(np.float32) / top, (w, h), interpolation=cv2.INTER_AREA)
        return np.clip(img, 0.0, None).astype(np.float32)
    rng = np.random.default_rng(p.seed)
    # Texel pitch at the centre of the projection, radians.
    pitch = 2 * math.tan(math.radians(cam.projector_hfov_deg) / 2) / w
    sigma = max(p.dot_sigma_mrad * 1e-3 / pitch, 0.3)
    if p.layout == "stratified":
        nx = max(1, round(math.sqrt(p.dots * w / h)))
        ny = max(1, round(p.dots / nx))
        gx, gy = np.meshgrid(np.arange(nx), np.arange(ny))
        x = (gx.ravel() + rng.uniform(0, 1, nx * ny)) * (w / nx) - 0.5
        y = (gy.ravel() + rng.uniform(0, 1, nx * ny)) * (h / ny) - 0.5
    else:
        x = rng.uniform(0, w, p.dots) - 0.5
        y = rng.uniform(0, h, p.dots) - 0.5
    amp = np.clip(1.0 + p.dot_jitter * rng.standard_normal(x.size), 0.1, None)
    acc = np.zeros((h + 2, w + 2), np.float64)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    for dx, dy, wt in (
        (0, 0, (1 - fx) * (1 - fy)),
        (1, 0, fx * (1 - fy)),
        (0, 1, (1 - fx) * fy),
        (1, 1, fx * fy),
    ):
        np.add.at(acc, (y0 + dy + 1, x0 + dx + 1), amp * wt)
    acc = cv2.GaussianBlur(acc, (0, 0), sigmaX=sigma, borderType=cv2.BORDER_CONSTANT)
    # A unit impulse blurred has peak 1 / (2 pi sigma^2): scale so a dot peaks at its amplitude.
    return (acc[1:-1, 1:-1] * (2 * math.pi * sigma * sigma)).astype(np.float32)
