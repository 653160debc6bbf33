"""Camera conventions of the project (fixed by DESIGN.md).

Pinhole cameras with OpenCV axes (x right, y down, z forward). Intrinsics are ``fx, fy, cx,
cy`` in pixels for an image of ``width x height``; pixel ``(u, v)`` has its centre at
``(u + 0.5, v + 0.5)`` in the continuous image plane used by ``cx, cy`` here, i.e. the OpenCV
convention where integer pixel indices are centres: ``u = fx * x / z + cx``. Poses are 4x4
``T_world_cam`` (camera-to-world) matrices. Depth is z along the optical axis in metres.
Blender and Mitsuba use other camera axes: they convert at their own boundary.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels of a ``width x height`` image."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        if not (self.fx > 0 and self.fy > 0 and math.isfinite(self.fx * self.fy)):
            raise ValueError(f"focal lengths must be positive, got fx={self.fx} fy={self.fy}")
        if not (math.isfinite(self.cx) and math.isfinite(self.cy)):
            raise ValueError(f"principal point must be finite, got cx={self.cx} cy={self.cy}")

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1]], np.float64)

    def resized(self, width: int, height: int) -> Intrinsics:
        """The same camera for an image resampled to ``width x height`` (pixel-area scaling)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
            width=width,
            height=height,
        )

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("fx", "fy", "cx", "cy", "width", "height")}

    @classmethod
    def from_dict(cls, d: dict) -> Intrinsics:
        return cls(
            fx=float(d["fx"]),
            fy=float(d["fy"]),
            cx=float(d["cx"]),
            cy=float(d["cy"]),
            width=int(d["width"]),
            height=int(d["height"]),
        )


# RealSense D415 colour imager at its native 1280x720 (69 x 42 degree field of view).
D415_COLOR = Intrinsics(fx=920.0, fy=920.0, cx=639.5, cy=359.5, width=1280, height=720)


@dataclass(frozen=True)
class CameraInfo:
    """What ``camera.json`` holds for one view.

    Attributes:
        intrinsics: of the RGB/depth image of this view (depth is registered to RGB).
        T_world_cam: (4, 4) camera-to-world pose, OpenCV axes, metres.
        depth_scale: metres per uint16 unit of the depth PNGs of this view.
        sensor: free-form description of the depth sensor (model, artifact model, baseline).
    """

    intrinsics: Intrinsics
    T_world_cam: np.ndarray
    depth_scale: float
    sensor: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        T = np.asarray(self.T_world_cam, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError(f"T_world_cam must be a finite 4x4 matrix, got shape {T.shape}")
        if not np.allclose(T[3], [0, 0, 0, 1]):
            raise ValueError("T_world_cam's last row must be [0, 0, 0, 1]")
        object.__setattr__(self, "T_world_cam", T)
        if not (self.depth_scale > 0 and math.isfinite(self.depth_scale)):
            raise ValueError(f"depth_scale must be positive and finite, got {self.depth_scale}")

    def to_dict(self) -> dict:
        return {
            "intrinsics": self.intrinsics.to_dict(),
            "T_world_cam": self.T_world_cam.tolist(),
            "depth_scale": float(self.depth_scale),
            "sensor": self.sensor,
        }

    @classmethod
    def from_dict(cls, d: dict) -> CameraInfo:
        return cls(
            intrinsics=Intrinsics.from_dict(d["intrinsics"]),
            T_world_cam=np.array(d["T_world_cam"], dtype=np.float64),
            depth_scale=float(d["depth_scale"]),
            sensor=dict(d.get("sensor", {})),
        )

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))


def pixel_rays(intr: Intrinsics) -> np.ndarray:
    """(H, W, 3) float64 ray directions with z = 1 through each pixel centre (OpenCV axes)."""
    u = np.arange(intr.width, dtype=np.float64)
    v = np.arange(intr.height, dtype=np.float64)
    uu, vv = np.meshgrid(u, v)
    return np.stack([(uu - intr.cx) / intr.fx, (vv - intr.cy) / intr.fy, np.ones_like(uu)], -1)


def backproject(depth: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """(H, W) z-depth in metres -> (H, W, 3) points in the camera frame, metres."""
    if depth.shape != (intr.height, intr.width):
        raise ValueError(f"depth shape {depth.shape} != intrinsics {intr.height}x{intr.width}")
    return pixel_rays(intr) * depth[..., None]


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0, 0, 1)) -> np.ndarray:
    """(4, 4) ``T_world_cam`` for a camera at ``eye`` looking at ``target`` (OpenCV axes).

    The camera's y axis (image down) points away from ``up`` as much as it can.
    """
    eye = np.asarray(eye, np.float64)
    z = np.asarray(target, np.float64) - eye
    z /= np.linalg.norm(z)
    up = np.asarray(up, np.float64)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T
