"""Camera rigs: views on a hemisphere around the table centre or the parts, D415 colour
intrinsics."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from realdata.camera import D415_COLOR, look_at
from synth.scenes import ViewSpec, matrix4


@dataclass(frozen=True)
class RigConfig:
    """Camera views on a hemisphere around a look-at point, D415 colour intrinsics."""

    views: int = 4
    """Number of views, evenly spaced in azimuth (plus jitter)."""
    distance_m: tuple[float, float] = (0.9, 1.1)
    """Range of camera distances to the look-at point, metres."""
    elevation_deg: tuple[float, float] = (45.0, 70.0)
    """Range of elevation above the table plane, degrees."""
    azimuth_jitter_deg: float = 10.0
    """Uniform jitter of each view's azimuth, +- degrees."""
    target_jitter_m: float = 0.03
    """Uniform jitter of the look-at point in x and y, +- metres."""
    target: Literal["table", "parts"] = "table"
    """The look-at point: ``table``, the table centre (0, 0, 0); ``parts``, the centroid of
    the scene's parts (the mean of the centres of their mesh-frame bounding boxes, x, y and z:
    the middle of a pile, not its base, so ``distance_m`` is measured from there; the table
    centre in a scene without parts). The same quantities are drawn either way: ``parts``
    moves the views of a (config, seed, index) and changes nothing else. Needs the capture
    protocol off (its rig is fixed before the parts are posed)."""
    min_range_m: float = 0.0
    """Least distance from a camera to any part's bounding sphere, metres (0 = off): a view
    nearer than that is moved back along its own line of sight until it clears every part,
    so that parts stay beyond the depth camera's minimum range (a D415 reports nothing
    nearer than about 0.3 m) instead of becoming one large hole. Only the distance changes;
    the same quantities are drawn. Needs the capture protocol off."""
    width: int = 320
    """Image width, pixels (the D415's 1280x720 colour camera, downscaled)."""
    height: int = 180
    """Image height, pixels."""


def clear_distance(
    target: np.ndarray,
    direction: np.ndarray,
    dist: float,
    spheres: list[tuple[np.ndarray, float]],
    min_range_m: float,
) -> float:
    """The least distance >= ``dist`` along ``direction`` (unit, from ``target`` towards the
    camera) at which the camera is at least ``min_range_m`` from every sphere (centre, radius)."""
    for _ in range(50):
        pos = target + dist * direction
        gap = min(float(np.linalg.norm(pos - c)) - r for c, r in spheres) - min_range_m
        if gap >= -1e-9:
            break
        dist += -gap + 1e-6
    return dist


def sample_views(
    rig: RigConfig,
    rng: np.random.Generator,
    centre: np.ndarray | None = None,
    spheres: list[tuple[np.ndarray, float]] | None = None,
) -> tuple[ViewSpec, ...]:
    """``rig.views`` views named ``view_00``... looking at ``centre`` (3,) world metres (None:
    the table centre), plus jitter; with ``rig.min_range_m`` each moved back to clear the
    parts' bounding ``spheres`` ((3,) centre, radius in metres). What is drawn does not
    depend on ``centre`` or ``spheres``."""
    intr = D415_COLOR.resized(rig.width, rig.height)
    az0 = rng.uniform(0, 2 * np.pi)
    views = []
    for i in range(rig.views):
        jitter = np.deg2rad(rng.uniform(-1, 1) * rig.azimuth_jitter_deg)
        az = az0 + 2 * np.pi * i / rig.views + jitter
        el = np.deg2rad(rng.uniform(*rig.elevation_deg))
        dist = rng.uniform(*rig.distance_m)
        target = np.array([*rng.uniform(-1, 1, 2) * rig.target_jitter_m, 0.0])
        if centre is not None:
            target = target + np.asarray(centre, np.float64)
        direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        if rig.min_range_m > 0 and spheres:
            dist = clear_distance(target, direction, dist, spheres, rig.min_range_m)
        views.append(
            ViewSpec(f"view_{i:02d}", intr, matrix4(look_at(target + dist * direction, target)))
        )
    return tuple(views)
