"""The Blender backend's config, camera constants and the passes a view renders to."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.scenes import (
    TextureSpec,
)

# Camera near and far clip planes, metres.
CLIP_START = 0.05
CLIP_END = 20.0
# Any sensor width works (the focal length follows from it); 36 mm is Blender's default.
SENSOR_WIDTH_MM = 36.0
# OpenCV camera axes (x right, y down, z forward) -> Blender's (x right, y up, looks down -z).
CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0, 1.0])
GPU_BACKENDS = ("OPTIX", "CUDA", "HIP", "METAL", "ONEAPI")
PLAIN = TextureSpec()
# Resolution of the world's importance-sampling map when an HDRI lights the scene.
HDRI_MAP_RESOLUTION = 512


@dataclass(frozen=True)
class BlenderConfig:
    """How Cycles renders (not what: that is all in the SceneSpec; nothing here is random).

    Attributes:
        samples: Cycles samples per pixel.
        denoise: run OpenImageDenoise on the RGB image (not on the geometry passes).
        device: ``"CPU"`` or ``"GPU"``; GPU tries OptiX, CUDA, HIP, Metal, oneAPI in that order
            and raises if none has a device.
        threads: CPU render threads, 0 = all cores.
        max_bounces: Cycles' total light path bounces.
        filter_width: pixel filter (Blackman-Harris) width in pixels, Blender's default 1.5
            anti-aliases RGB; 0.01 (the smallest) sends every sample through the pixel centre,
            which only changes RGB (aliased) and normals near edges (exact instead of
            blended). Depth and instance ids are of the centre ray either way.
    """

    samples: int = 16
    denoise: bool = True
    device: str = "CPU"
    threads: int = 0
    max_bounces: int = 4
    filter_width: float = 1.5


@dataclass
class ViewPasses:
    """What one view's render gives, all (H, W) of the view's intrinsics.

    Attributes:
        rgb: (H, W, 3) uint8 sRGB.
        depth: (H, W) float32 metres, z along the optical axis; 0 where no surface was hit.
        normals: (H, W, 3) float32 unit surface normals in the camera frame (OpenCV axes: x
            right, y down, z forward), turned to face the camera (n . view ray < 0); zeros where
            no surface was hit.
        instance: (H, W) uint16 ``ObjectSpec.instance_id`` of the surface at each pixel, 0 for
            the table and the background.
    """

    rgb: np.ndarray
    depth: np.ndarray
    normals: np.ndarray
    instance: np.ndarray
