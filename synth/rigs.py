"""Camera rigs: views on a hemisphere around the table centre, D415 colour intrinsics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from realdata.camera import D415_COLOR, look_at
from synth.scenes import ViewSpec, matrix4


@dataclass(frozen=True)
class RigConfig:
    """Camera views on a hemisphere around the table centre, D415 colour intrinsics."""

    views: int = 4
    """Number of views, evenly spaced in azimuth (plus jitter)."""
    distance_m: tuple[float, float] = (0.9, 1.1)
    """Range of camera distances to the look-at point, metres."""
    elevation_deg: tuple[float, float] = (45.0, 70.0)
    """Range of elevation above the table plane, degrees."""
    azimuth_jitter_deg: float = 10.0
    """Uniform jitter of each view's azimuth, +- degrees."""
    target_jitter_m: float = 0.03
    """Uniform jitter of the look-at point on the table, +- metres."""
    width: int = 320
    """Image width, pixels (the D415's 1280x720 colour camera, downscaled)."""
    height: int = 180
    """Image height, pixels."""


def sample_views(rig: RigConfig, rng: np.random.Generator) -> tuple[ViewSpec, ...]:
    """``rig.views`` views named ``view_00``... looking at the table centre (plus jitter)."""
    intr = D415_COLOR.resized(rig.width, rig.height)
    az0 = rng.uniform(0, 2 * np.pi)
    views = []
    for i in range(rig.views):
        jitter = np.deg2rad(rng.uniform(-1, 1) * rig.azimuth_jitter_deg)
        az = az0 + 2 * np.pi * i / rig.views + jitter
        el = np.deg2rad(rng.uniform(*rig.elevation_deg))
        dist = rng.uniform(*rig.distance_m)
        target = np.array([*rng.uniform(-1, 1, 2) * rig.target_jitter_m, 0.0])
        direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        views.append(
            ViewSpec(f"view_{i:02d}", intr, matrix4(look_at(target + dist * direction, target)))
        )
    return tuple(views)
