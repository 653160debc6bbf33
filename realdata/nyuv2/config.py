"""NYU Depth v2's constants (intrinsics, depth range, licence), the import config and one
sample."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from realdata.camera import CameraInfo, Intrinsics
from realdata.frames import SYNTHETIC_DEPTH_SCALE, max_depth_m
from realdata.sparsify import SparsifyConfig

# The toolbox's published colour intrinsics (1-based principal point), for reference.
NYU_PUBLISHED_COLOR = {"fx": 518.857901, "fy": 519.469611, "cx": 325.582449, "cy": 253.736166}
# The same camera in the OpenCV convention of realdata.camera (cx, cy one pixel less).
NYU_INTRINSICS = Intrinsics(
    fx=518.857901, fy=519.469611, cx=324.582449, cy=252.736166, width=640, height=480
)
# Depth that the 0.1 mm units of SYNTHETIC_DEPTH_SCALE can hold, metres.
MAX_DEPTH_M = max_depth_m(SYNTHETIC_DEPTH_SCALE)
LICENCE = "NYU Depth v2 (see its terms)"
DOMAIN = "nyuv2"
SCENE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]*")


@dataclass(frozen=True)
class NYUv2Config:
    """How NYU Depth v2 is imported (``realdata nyuv2 --config``)."""

    source: Literal["auto", "mat", "h5"] = "auto"
    """``mat``: the labeled .mat file; ``h5``: a folder of sparse-to-dense .h5 files;
    ``auto``: ``mat`` for a file, ``h5`` for a folder."""
    target_median_m: float = 1.0
    """Depth is scaled so that its median valid depth is this, in metres; 0 = no rescaling."""
    crop: tuple[int, ...] = ()
    """Optional crop ``(x0, y0, x1, y1)`` in source pixels (x1, y1 exclusive), applied before
    ``resize``; e.g. ``(41, 45, 601, 471)`` drops the undistortion border. Empty = none."""
    resize: tuple[int, ...] = ()
    """Optional output size ``(width, height)`` in pixels, e.g. ``(320, 240)``. Empty = none."""
    sparsify: SparsifyConfig = field(default_factory=SparsifyConfig)
    """The sparsifier that makes ``depth_raw`` from the dense depth."""
    split: Literal["source", "fraction"] = "source"
    """``source``: the source's split where it has one (h5 ``train``/``val`` folders), else
    by ``val_fraction``; ``fraction``: always by ``val_fraction`` (per scene)."""
    val_fraction: float = 0.1
    """Share (0-1) of scenes put in ``val`` when splitting by fraction (a hash per scene, so
    the realised share varies with few scenes)."""
    seed: int = 0
    """Seed of the per-frame sparsifier generators and of the scene split."""
    max_frames: int = 0
    """Import at most this many frames, the first in source order; 0 = all."""
    name: str = "nyuv2"
    """Dataset name in ``dataset.json``."""

    def __post_init__(self) -> None:
        if self.target_median_m < 0:
            raise ValueError(f"target_median_m must be >= 0, got {self.target_median_m}")
        if self.crop and (
            len(self.crop) != 4
            or min(self.crop) < 0
            or self.crop[2] <= self.crop[0]
            or self.crop[3] <= self.crop[1]
        ):
            raise ValueError(f"crop must be (x0, y0, x1, y1) with x0 < x1, y0 < y1: {self.crop}")
        if self.resize and (len(self.resize) != 2 or min(self.resize) <= 0):
            raise ValueError(f"resize must be (width, height), both > 0: {self.resize}")
        if not 0.0 <= self.val_fraction <= 1.0:
            raise ValueError(f"val_fraction must be in [0, 1], got {self.val_fraction}")
        if self.max_frames < 0:
            raise ValueError(f"max_frames must be >= 0, got {self.max_frames}")


@dataclass
class NYUv2Sample:
    """One imported frame, as written (and as :func:`realdata.frames.load_frame` reads it).

    Attributes:
        rgb: (H, W, 3) uint8 sRGB.
        depth_gt: (H, W) float32 metres, the (rescaled) dense depth on the 0.1 mm grid, 0 =
            invalid (beyond 6.5535 m after rescaling).
        depth_raw: (H, W) float32 metres, ``depth_gt`` sparsified (holes = 0).
        camera: NYU intrinsics (cropped, resized), identity pose, 0.1 mm depth scale; its
            ``sensor`` records the rescale factor and the dropped far pixels.
    """

    id: str
    scene: str
    view: str
    split: str
    rgb: np.ndarray
    depth_gt: np.ndarray
    depth_raw: np.ndarray
    camera: CameraInfo
