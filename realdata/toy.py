"""A toy frame-format dataset made in numpy: a tilted plane with a box on it, holes at the box.

For tests, benchmarks and smoke checks of a machine (a GPU's trainer and loader) where no
rendered dataset is at hand; it is not a substitute for rendered scenes in any figure.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from realdata.camera import CameraInfo, Intrinsics, look_at
from realdata.frames import SYNTHETIC_DEPTH_SCALE, DatasetWriter, quantize_depth


def toy_view(rng: np.random.Generator, w: int, h: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A tilted plane with a box on it: rgb (H, W, 3) uint8, depth_gt and depth_raw (H, W) m.

    The box is brighter than the plane and its measured depth has holes along its edges and
    a dropout blob on its top, as a depth camera would on a metal part.
    """
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    gt = 0.8 + 0.2 * yy / h + rng.uniform(-0.05, 0.05)
    x0, y0 = rng.integers(w // 5, w // 2), rng.integers(h // 5, h // 2)
    bw, bh = rng.integers(w // 5, w // 3), rng.integers(h // 5, h // 3)
    box = (xx >= x0) & (xx < x0 + bw) & (yy >= y0) & (yy < y0 + bh)
    gt = np.where(box, gt - rng.uniform(0.05, 0.1), gt).astype(np.float32)
    rgb = np.full((h, w, 3), 60, np.uint8)
    rgb[box] = (200, 200, 210)
    rgb = np.clip(rgb + rng.integers(0, 20, (h, w, 3)), 0, 255).astype(np.uint8)
    edge = np.zeros_like(box)
    edge[:, 1:] |= box[:, 1:] != box[:, :-1]
    edge[1:, :] |= box[1:, :] != box[:-1, :]
    holes = np.zeros_like(box)
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            holes |= np.roll(np.roll(edge, dy, 0), dx, 1)
    holes |= box & ((xx - x0 - bw / 2) ** 2 + (yy - y0 - bh / 2) ** 2 < (min(bw, bh) / 3) ** 2)
    raw = np.where(holes, 0.0, gt + rng.normal(0, 0.001, gt.shape)).astype(np.float32)
    return (
        rgb,
        quantize_depth(gt, SYNTHETIC_DEPTH_SCALE),
        quantize_depth(raw, SYNTHETIC_DEPTH_SCALE),
    )


def make_toy_dataset(
    root: Path,
    scenes: int = 4,
    views: int = 2,
    w: int = 64,
    h: int = 48,
    seed: int = 0,
    val_every: int = 2,
) -> Path:
    """A frame-format dataset of :func:`toy_view` frames; every ``val_every``-th scene is val."""
    rng = np.random.default_rng(seed)
    writer = DatasetWriter(root, name="toy", domain="synthetic", generator={"test": True})
    intr = Intrinsics(fx=w * 0.9, fy=w * 0.9, cx=(w - 1) / 2, cy=(h - 1) / 2, width=w, height=h)
    for s in range(scenes):
        for v in range(views):
            rgb, gt, raw = toy_view(rng, w, h)
            cam = CameraInfo(intr, look_at([0.5, 0.1 * v, 1.0], [0, 0, 0]), SYNTHETIC_DEPTH_SCALE)
            writer.add_view(
                scene=f"scene_{s:03d}",
                view=f"view_{v:02d}",
                split="val" if s % val_every == val_every - 1 else "train",
                rgb=rgb,
                depth_raw=raw,
                depth_gt=gt,
                camera=cam,
            )
    return root
