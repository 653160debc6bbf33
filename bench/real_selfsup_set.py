"""A training set of real frames without ground truth, for training by hole transfer.

    .venv/bin/python bench/real_selfsup_set.py --imported DATA/real/imported \
        --sensors sevenscenes d435 sun tum --out DATA/selfsup_g1 [--fx 230]

Each frame of the named datasets of ``bench/real_set.py``'s ``imported/`` folder (real sensor
frames as ``realdata import`` brought them in) is resized to the network's pixel scale as
``model predict`` resizes it (focal length ``--fx`` px, the pile renders' 230: RGB by area, or
linearly when enlarging; the measured depth by area: :func:`model.inference.resize_frame`) and
written to a ``train`` split with ``depth_gt`` = its own measured depth. Trained with
``transfer_holes: 1.0`` on that source (``model.data.SourceConfig``), every sample gets
another of its frames' holes, moved, and the loss sees the sensor's own depth there: real
colour, real scenes and real hole shapes, no simulation. The frames of these sensors then must
not be scored by hole transfer with a network trained on them (their measured depth was its
target): score on the other sensors.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model.inference import resize_frame  # noqa: E402
from realdata.camera import CameraInfo  # noqa: E402
from realdata.frames import DatasetWriter, iter_frames, report_broken_frame  # noqa: E402

PILE_FX = 230.0
"""Focal length (px) of the pile renders the shipped network is trained on."""


def write_selfsup_set(imported: Path, sensors: list[str], out: Path, fx: float) -> int:
    """Write the frames of ``imported/<sensor>`` for each of ``sensors`` to ``out``; returns
    how many were written. A missing dataset raises (it names the folder) before anything is
    written."""
    for name in sensors:
        if not (imported / name / "frames.jsonl").is_file():
            raise FileNotFoundError(
                f"{imported / name}: no frames.jsonl (run bench/real_set.py first)"
            )
    writer = DatasetWriter(
        out, name="real_selfsup", domain="real",
        generator={"real_selfsup": "bench/real_selfsup_set.py"},
        licence="that of each sample (camera.json)",
    )  # fmt: skip
    n = 0
    for name in sensors:
        for f in iter_frames(imported / name, on_error=report_broken_frame):
            # a dataset of several scenes keeps them apart; one named as the dataset, as is
            scene = name if f.record.scene == name else f"{name}__{f.record.scene}"
            if writer.has(f"{scene}/{f.record.view}"):
                continue
            rgb, depth = resize_frame(f.rgb, f.depth_raw, fx / f.camera.intrinsics.fx)
            cam = f.camera
            writer.add_view(
                scene=scene,
                view=f.record.view,
                split="train",
                rgb=rgb,
                depth_raw=depth,
                depth_gt=depth.copy(),
                camera=CameraInfo(
                    cam.intrinsics.resized(depth.shape[1], depth.shape[0]),
                    cam.T_world_cam,
                    cam.depth_scale,
                    {**cam.sensor, "truth": "none: its own measurement (hole transfer)"},
                ),
            )
            n += 1
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--imported", type=Path, required=True, help="bench/real_set.py's imported/")
    ap.add_argument("--sensors", nargs="+", required=True, help="dataset names in --imported")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--fx", type=float, default=PILE_FX, help="network pixel scale (px)")
    args = ap.parse_args(argv)
    n = write_selfsup_set(args.imported, args.sensors, args.out, args.fx)
    print(f"{args.out}: {n} frames written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
