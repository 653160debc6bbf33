"""IR imager response: rendered radiance to the grey levels a camera would deliver.

``electrons = radiance * exposure``; shot noise (Poisson in the electrons), read noise
(Gaussian), saturation at the full well, and quantisation to 8 or 10 bits. Auto exposure
picks the exposure from the left image so its mean sits at ``exposure_target`` of full
scale, and uses the same exposure for the right image (the D400 exposes both alike).
"""

from __future__ import annotations

import numpy as np

from synth.camera_models import IRResponseConfig


def exposure_for(left_radiance: np.ndarray, cfg: IRResponseConfig) -> float:
    """Electrons per unit radiance for this view (auto exposure, or the fixed value)."""
    if not cfg.auto_exposure:
        return cfg.exposure_e
    mean = float(np.mean(left_radiance))
    if mean <= 0:
        return cfg.exposure_e
    return cfg.exposure_target * cfg.full_well_e / mean


def sensor_response(
    radiance: np.ndarray, exposure_e: float, cfg: IRResponseConfig, rng: np.random.Generator
) -> np.ndarray:
    """(H, W) radiance -> (H, W) grey levels: uint8 for 8 bits, uint16 (0-1023) for 10.

    Args:
        radiance: rendered IR radiance, >= 0 (arbitrary units).
        exposure_e: electrons per unit radiance (see :func:`exposure_for`).
        rng: generator of the shot and read noise.
    """
    mean_e = np.clip(
        np.nan_to_num(radiance.astype(np.float64)) * exposure_e, 0.0, 4.0 * cfg.full_well_e
    )
    e = rng.poisson(mean_e).astype(np.float64)
    e += cfg.read_noise_e * rng.standard_normal(e.shape)
    top = 2**cfg.bits - 1
    dn = np.round(np.clip(e / cfg.full_well_e, 0.0, 1.0) * top)
    return dn.astype(np.uint8 if cfg.bits == 8 else np.uint16)
