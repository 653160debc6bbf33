"""Hole transfer: scoring depth completion on real frames that have no dense ground truth.

Following the literature's practice for real sensors (e.g. the NYU Depth v2 protocol of
laying synthetic or real missing-data masks over measured depth), a real sensor's hole mask
is laid over the valid region of another real frame: the covered pixels become the input's
holes and the frame's own measurement there is their ground truth. The holes are then real
in shape (edges, dark and shiny surfaces of the sensor that made the mask), the truth is
real, and no simulation enters.

- :func:`hole_mask`: the holes of a measured depth map, optionally only inside an interior
  box (NYU's raw frames have a border without depth that is registration, not sensor holes).
- :func:`transfer_holes`: one mask over one frame.
- :func:`write_transfer_dataset`: every target frame of some datasets with every hole mask of
  a similar aspect ratio from another sensor, as a frame-format ``val`` dataset (domain
  ``real``) whose ``depth_raw`` carries the transferred holes and whose ``depth_gt`` is the
  frame's own depth; ``camera.json``'s ``sensor`` names both sensors.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from realdata.camera import CameraInfo
from realdata.frames import DatasetWriter, Frame


@dataclass(frozen=True)
class HoleMask:
    """A real sensor's hole mask: (H, W) bool, True = the sensor gave no depth."""

    name: str
    sensor: str
    holes: np.ndarray

    @property
    def aspect(self) -> float:
        return self.holes.shape[1] / self.holes.shape[0]


def hole_mask(depth_m: np.ndarray, box: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """(H, W) bool holes (depth 0 or not finite) of a measured depth map; with ``box`` =
    (row0, row1, col0, col1) only inside it (outside it nothing is a hole)."""
    d = np.asarray(depth_m)
    holes = ~(np.isfinite(d) & (d > 0))
    if box is not None:
        r0, r1, c0, c1 = box
        inside = np.zeros_like(holes)
        inside[r0:r1, c0:c1] = True
        holes &= inside
    return holes


def frame_key(frame: Frame) -> str:
    """``<scene>__<view>``: the scene a hole-transfer dataset gives the frame its holes are
    laid on (``/`` as ``_``)."""
    return f"{frame.record.scene}__{frame.record.view}".replace("/", "_")


def moved_holes(holes: np.ndarray, rng: np.random.Generator, shift: bool = True) -> np.ndarray:
    """(H, W) bool ``holes`` mirrored (each axis with probability 1/2) and shifted circularly
    by a uniform random amount: the same mask at another place of the frame. ``shift`` False:
    mirrored only, so holes along the image's borders (a stereo camera's band at one side, a
    depth-to-colour registration border) stay along its borders."""
    h, w = holes.shape
    if rng.random() < 0.5:
        holes = holes[:, ::-1]
    if rng.random() < 0.5:
        holes = holes[::-1]
    if not shift:
        return np.ascontiguousarray(holes)
    return np.roll(holes, (int(rng.integers(h)), int(rng.integers(w))), axis=(0, 1))


def transfer_holes(depth_m: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """``depth_m`` (H, W) metres with the pixels of ``holes`` (h, w) bool set to 0; the mask
    is resized to (H, W) by nearest neighbour (its aspect ratio should be close)."""
    h, w = depth_m.shape
    m = holes.astype(np.uint8)
    if m.shape != (h, w):
        m = cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST_EXACT)
    out = np.asarray(depth_m, np.float32).copy()
    out[m > 0] = 0.0
    return out


def _aspect_close(a: float, b: float, tolerance: float) -> bool:
    return abs(a / b - 1.0) <= tolerance


def write_transfer_dataset(
    targets: Iterable[tuple[str, Frame]],
    masks: Sequence[HoleMask],
    out: str | Path,
    name: str = "hole_transfer",
    aspect_tolerance: float = 0.1,
    min_scored: float = 0.005,
    licence: str = "see the sources' camera.json",
) -> list[dict]:
    """Write every (target, mask) pair of different sensors and close aspect ratio.

    Args:
        targets: (sensor name, frame) with the frame's measured depth in ``depth_raw``.
        masks: hole masks of real sensors.
        out: dataset root (resumed: pairs already there are skipped).
        aspect_tolerance: largest relative difference of width/height ratios.
        min_scored: pairs whose transferred holes cover less than this fraction of the
            target's valid pixels are left out (too few pixels to score).

    Returns one dict per pair considered: ``frame`` id, ``target_sensor``, ``hole_source``,
    ``scored_fraction`` and ``written`` (False with a ``reason`` when left out).
    """
    writer = DatasetWriter(
        out, name=name, domain="real", generator={"hole_transfer": "realdata.hole_transfer"},
        licence=licence,
    )  # fmt: skip
    report = []
    for sensor, frame in targets:
        valid = frame.depth_raw > 0
        aspect = frame.depth_raw.shape[1] / frame.depth_raw.shape[0]
        scene = frame_key(frame)
        for mask in masks:
            if mask.sensor == sensor:
                continue
            fid = f"{scene}/holes_{mask.name}"
            entry = {"frame": fid, "target_sensor": sensor, "hole_source": mask.name}
            report.append(entry)
            if not _aspect_close(aspect, mask.aspect, aspect_tolerance):
                entry.update(written=False, reason=f"aspect {aspect:.2f} vs {mask.aspect:.2f}")
                continue
            raw = transfer_holes(frame.depth_raw, mask.holes)
            scored = float(((raw == 0) & valid).sum() / max(valid.sum(), 1))
            entry["scored_fraction"] = round(scored, 4)
            if scored < min_scored:
                entry.update(written=False, reason=f"holes cover {scored:.2%} of valid pixels")
                continue
            entry["written"] = True
            if writer.has(fid):
                continue
            cam = frame.camera
            camera = CameraInfo(
                cam.intrinsics,
                cam.T_world_cam,
                cam.depth_scale,
                {
                    **cam.sensor,
                    "sensor": sensor,
                    "hole_source": mask.name,
                    "hole_source_sensor": mask.sensor,
                    "truth": "the sensor's own depth under transferred holes",
                },
            )
            writer.add_view(
                scene=scene,
                view=f"holes_{mask.name}",
                split="val",
                domain="real",
                rgb=frame.rgb,
                depth_raw=raw,
                depth_gt=np.where(valid, frame.depth_raw, 0.0).astype(np.float32),
                camera=camera,
                labels=frame.record.labels,
            )
    return report
