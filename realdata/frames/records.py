"""The frame format's constants, a frame's manifest record and a loaded frame."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from realdata.camera import CameraInfo

FORMAT_VERSION = 1
DOMAINS = ("synthetic", "real", "nyuv2")
SPLITS = ("train", "val", "test")
# Depth scale of synthetic and fused ground truth, metres per uint16 unit (max 6.5535 m).
SYNTHETIC_DEPTH_SCALE = 1e-4

# Optional per-view images: name -> (kind). Kinds decide encoding and validation.
# ``confidence``: the fusion's observation weight of depth_gt, uint16 (0 = no surface).
OPTIONAL_IMAGES = {
    "depth_true": "depth",
    "normals": "normals",
    "instance": "ids",
    "material": "ids",
    "ir_left": "ir",
    "ir_right": "ir",
    "confidence": "ids",
}


@dataclass(frozen=True)
class FrameRecord:
    """One line of ``frames.jsonl``: where a frame's files are, relative to the dataset root."""

    id: str
    scene: str
    view: str
    split: str
    domain: str
    paths: dict[str, str]
    stats: dict[str, float] = field(default_factory=dict)
    labels: dict = field(default_factory=dict)
    """The scene's objects and material names (:mod:`realdata.frames.labels`); ``{}`` when the
    producer knows none (written only when set, so older manifests read unchanged)."""

    def to_json(self) -> str:
        d = {
            "id": self.id,
            "scene": self.scene,
            "view": self.view,
            "split": self.split,
            "domain": self.domain,
            "paths": self.paths,
            "stats": self.stats,
        }
        if self.labels:
            d["labels"] = self.labels
        return json.dumps(d, sort_keys=True)


@dataclass
class Frame:
    """A loaded frame. Depth in float32 metres, 0 = invalid.

    Attributes:
        rgb: (H, W, 3) uint8 sRGB.
        depth_raw: (H, W) float32 metres, measured (sensor or artifact model).
        depth_gt: (H, W) float32 metres, truth (render or TSDF fusion).
        camera: intrinsics, pose, depth scale, sensor.
        extras: optional images by name: ``depth_true`` (H, W) float32 m, ``normals``
            (H, W, 3) float32 camera frame, ``instance``/``material`` (H, W) uint16,
            ``ir_left``/``ir_right`` (h, w) uint8 or uint16, in the IR imagers' resolution
            (``camera.sensor["ir_intrinsics"]``; without it, the frame's).
    """

    record: FrameRecord
    rgb: np.ndarray
    depth_raw: np.ndarray
    depth_gt: np.ndarray
    camera: CameraInfo
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def mask_raw(self) -> np.ndarray:
        return self.depth_raw > 0

    @property
    def mask_gt(self) -> np.ndarray:
        return self.depth_gt > 0
