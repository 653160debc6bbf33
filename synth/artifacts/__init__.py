"""Artifact models: what a depth camera would have measured, given the true geometry.

Interface (DESIGN.md): ``degrade(passes, sensor, params, rng) -> depth_raw``. Two
implementations share it: :mod:`synth.artifacts.parametric` (fast, statistical) and the
physically based active-stereo simulator (Mitsuba IR pair + SGBM, a later module).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from realdata.camera import Intrinsics
from synth import d415


@dataclass(frozen=True)
class GeometryPasses:
    """Per-pixel truth of one view, all (H, W) unless stated.

    Attributes:
        depth: float32 metres, z along the optical axis, 0 = no surface.
        normals: (H, W, 3) float32 unit normals, camera frame (OpenCV axes), facing the camera.
        instance: uint16 instance ids, 0 = table/background.
        metallic: float32 in [0, 1].
        roughness: float32 in [0, 1] (principled-BSDF convention).
    """

    depth: np.ndarray
    normals: np.ndarray
    instance: np.ndarray
    metallic: np.ndarray
    roughness: np.ndarray

    def __post_init__(self) -> None:
        h, w = self.depth.shape
        for name in ("instance", "metallic", "roughness"):
            if getattr(self, name).shape != (h, w):
                raise ValueError(f"{name} shape {getattr(self, name).shape} != depth {(h, w)}")
        if self.normals.shape != (h, w, 3):
            raise ValueError(f"normals shape {self.normals.shape} != {(h, w, 3)}")


@dataclass(frozen=True)
class SensorView:
    """The depth sensor as seen from one view's camera frame (OpenCV axes, metres).

    Attributes:
        intrinsics: of the image the passes are in (depth is registered to it).
        baseline_m: distance between the IR imagers.
        projector_m: (3,) dot projector position.
        lights_m: (N, 3) positions of the scene's light sources.
        ir_left_m: (3,) the left IR imager's position (the right one is ``baseline_m``
            further along x); default the D415's, 15 mm right of the colour camera.
    """

    intrinsics: Intrinsics
    baseline_m: float
    projector_m: tuple[float, float, float]
    lights_m: tuple[tuple[float, float, float], ...]
    ir_left_m: tuple[float, float, float] = d415.IR_LEFT_IN_RGB_M
