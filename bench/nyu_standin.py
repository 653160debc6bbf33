"""A tiny NYU Depth v2 stand-in from the real NYU frames in ../shared/realdata-samples.

    .venv/bin/python bench/nyu_standin.py --out runs/nyu_standin [--size 320 240]

No NYU Depth v2 download is possible here, so the sim-to-real experiment's NYUv2 domain is
the 6 NYU frames with colour that ship in the samples: Metric3D's 3 (raw Kinect depth: the
ground truth is its colorization fill, as NYU's labelled set makes it) and Mirror3D's 3
(already filled). Each is resized to ``--size`` (intrinsics scaled), its depth rescaled to a
1 m median (the paper's "scaled to our working range", ``realdata.nyuv2.rescale_depth``),
and its measured depth made by the combined sparsifier (``realdata.sparsify``, seeded). Frames
0-3 are train, 4-5 val; domain ``nyuv2``. With a real NYUv2 copy, use ``realdata nyuv2``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model.completers import colorization_fill  # noqa: E402
from realdata.camera import CameraInfo, Intrinsics  # noqa: E402
from realdata.frames import (  # noqa: E402
    SYNTHETIC_DEPTH_SCALE,
    DatasetWriter,
    quantize_depth,
)
from realdata.nyuv2 import rescale_depth  # noqa: E402
from realdata.sparsify import SparsifyConfig, sparsify  # noqa: E402

SAMPLES = ROOT.parent / "shared" / "realdata-samples"


def frames() -> list[tuple[str, np.ndarray, np.ndarray, bool]]:
    """(name, rgb uint8, depth m, filled?) of the sample NYU frames with colour."""
    out = []
    m3 = SAMPLES / "metric3d-nyu-demo"
    for i in ("00000", "00050", "00100"):
        rgb = cv2.imread(str(m3 / "rgb" / f"rgb_{i}.jpg"))[..., ::-1]
        d = cv2.imread(str(m3 / "depth" / f"sync_depth_{i}.png"), cv2.IMREAD_UNCHANGED)
        out.append((f"metric3d_{i}", rgb, d.astype(np.float32) * 1e-3, False))
    mr = SAMPLES / "mirror3d-nyu-example"
    for i in ("45", "664", "686"):
        rgb = cv2.imread(str(mr / "mirror_color_images" / f"{i}.jpg"))[..., ::-1]
        d = cv2.imread(str(mr / "raw_sensorD" / f"{i}.png"), cv2.IMREAD_UNCHANGED)
        out.append((f"mirror3d_{i}", rgb, d.astype(np.float32) * 1e-3, True))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "nyu_standin")
    ap.add_argument("--size", type=int, nargs=2, default=[320, 240], metavar=("W", "H"))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if not SAMPLES.is_dir():
        print(f"{SAMPLES} is absent: no NYU stand-in made", file=sys.stderr)
        return 0
    w, h = args.size
    writer = DatasetWriter(
        args.out, name="nyu_standin", domain="nyuv2", generator={"bench": "nyu_standin"}
    )
    rng = np.random.default_rng(args.seed)
    for k, (name, rgb, depth, filled) in enumerate(frames()):
        if not filled:
            depth = colorization_fill(np.ascontiguousarray(rgb), depth)
        src_h, src_w = depth.shape
        rgb = cv2.resize(np.ascontiguousarray(rgb), (w, h), interpolation=cv2.INTER_AREA)
        depth = cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST)
        gt, _ = rescale_depth(depth, 1.0)
        gt = quantize_depth(gt, SYNTHETIC_DEPTH_SCALE)
        raw = sparsify(gt, rgb, SparsifyConfig(kind="combined"), rng)
        f = 519.0 * w / src_w
        intr = Intrinsics(
            fx=f, fy=519.0 * h / src_h, cx=(w - 1) / 2, cy=(h - 1) / 2, width=w, height=h
        )
        writer.add_view(
            scene=name,
            view="view_00",
            split="train" if k < 4 else "val",
            domain="nyuv2",
            rgb=rgb,
            depth_raw=raw,
            depth_gt=gt,
            camera=CameraInfo(intr, np.eye(4), SYNTHETIC_DEPTH_SCALE),
        )
        print(f"{name}: holes {(raw == 0).mean():.3f} of the frame", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
