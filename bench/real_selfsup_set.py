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

``--hide DATA/real/transfer DATA/real/sevenscenes_fused`` (scoring sets of
``bench/real_set.py``: hole transfer, fused truth) first removes from each frame every pixel
they score on it (truth in ``depth_gt``, a hole in ``depth_raw``, over all their views of that
frame), from the input and the truth alike: such a set holds only what the camera gave outside
the scored holes, so a network tuned on it (its camera's own frames, as they come, without
truth) may then be scored on those frames without having seen a scored pixel. Frames of one
sensor that see the same scene from known poses (7-Scenes) would still show a point scored in
one frame to the network through another: ``--hide-seen TOL`` (metres) also removes from each
frame every pixel whose point projects, within ``TOL`` of the scored truth there, onto a pixel
(or its 8 neighbours) scored in another frame of its dataset (:func:`seen_elsewhere`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from model.inference import resize_frame  # noqa: E402
from realdata.camera import CameraInfo, backproject  # noqa: E402
from realdata.frames import DatasetWriter, Frame, iter_frames, report_broken_frame  # noqa: E402
from realdata.hole_transfer import frame_key  # noqa: E402

PILE_FX = 230.0
"""Focal length (px) of the pile renders the shipped network is trained on."""


def scored_truth(sets: list[Path]) -> dict[str, np.ndarray]:
    """Frame -> (H, W) float32 metres: the truth that the scoring ``sets`` score on it (their
    ``depth_gt`` where their ``depth_raw`` has a hole), 0 elsewhere; over all their views of
    that frame. A frame is named ``<scene>__<view>`` of the frame the set was made from: a
    hole-transfer set's scene (:mod:`realdata.hole_transfer`), or a set of one view per frame
    (the fused truth) by its own scene and view. A missing set raises, naming the folder."""
    for root in sets:
        if not (root / "frames.jsonl").is_file():
            raise FileNotFoundError(f"{root}: no frames.jsonl (a scoring set of bench/real_set.py)")
    out: dict[str, np.ndarray] = {}
    for root in sets:
        for f in iter_frames(root, on_error=report_broken_frame):
            rec = f.record
            hole_transfer = rec.view.startswith("holes_") and "__" in rec.scene
            key = rec.scene if hole_transfer else frame_key(f)
            truth = np.where((f.depth_gt > 0) & ~(f.depth_raw > 0), f.depth_gt, 0.0)
            if key in out:
                if out[key].shape != truth.shape:
                    raise ValueError(f"{root}: frame {key} is {truth.shape}, "
                                     f"elsewhere {out[key].shape}")  # fmt: skip
                out[key] = np.where(truth > 0, truth, out[key])
            else:
                out[key] = truth.astype(np.float32)
    return out


def seen_elsewhere(
    frames: dict[str, Frame], scored: dict[str, np.ndarray], tol_m: float
) -> dict[str, np.ndarray]:
    """Key of ``frames`` -> (H, W) bool, True at the pixels of that frame whose point (its
    measured depth, its ``T_world_cam``) projects into another frame onto a pixel of its
    ``scored`` truth (:func:`scored_truth`) dilated by one pixel, within ``tol_m`` metres of
    that truth's depth (its largest over the 3x3 neighbourhood, or its smallest): the pixels
    through which that frame's scored truth would be seen."""
    box = np.ones((3, 3), np.uint8)
    big = {k: cv2.dilate(t, box) for k, t in scored.items()}
    small = {k: -cv2.dilate(np.where(t > 0, -t, -np.inf).astype(np.float32), box)
             for k, t in scored.items()}  # fmt: skip
    out = {}
    for kj, fj in frames.items():
        seen = np.zeros(fj.depth_raw.shape, bool)
        valid = fj.depth_raw > 0
        pts = backproject(fj.depth_raw, fj.camera.intrinsics)[valid]  # (N, 3) camera j
        world = pts @ fj.camera.T_world_cam[:3, :3].T + fj.camera.T_world_cam[:3, 3]
        vj, uj = np.nonzero(valid)
        for ki, fi in frames.items():
            if ki == kj or ki not in scored:
                continue
            T = np.linalg.inv(fi.camera.T_world_cam)
            c = world @ T[:3, :3].T + T[:3, 3]
            K = fi.camera.intrinsics
            z = c[:, 2]
            front = z > 1e-6
            u = np.full(len(z), -1)
            v = np.full(len(z), -1)
            u[front] = np.round(c[front, 0] / z[front] * K.fx + K.cx).astype(int)
            v[front] = np.round(c[front, 1] / z[front] * K.fy + K.cy).astype(int)
            h, w = big[ki].shape
            inside = front & (u >= 0) & (u < w) & (v >= 0) & (v < h)
            ui, vi, zi = u[inside], v[inside], z[inside]
            hi, lo = big[ki][vi, ui], small[ki][vi, ui]
            hit = np.zeros(len(z), bool)
            hit[inside] = (hi > 0) & (zi > lo - tol_m) & (zi < hi + tol_m)
            seen[vj[hit], uj[hit]] = True
        out[kj] = seen
    return out


def write_selfsup_set(
    imported: Path,
    sensors: list[str],
    out: Path,
    fx: float,
    hide: Sequence[Path] = (),
    hide_seen_m: float | None = None,
    val_holes: bool = False,
) -> int:
    """Write the frames of ``imported/<sensor>`` for each of ``sensors`` to ``out``; returns
    how many training frames were written. With ``hide`` (scoring sets) the pixels they score
    on a frame are removed from that frame first (:func:`scored_truth`), and with
    ``hide_seen_m`` too the pixels that see them from another frame of its dataset
    (:func:`seen_elsewhere`). With ``val_holes`` each frame also gets a ``val`` view
    ``<view>_selfval``: its own holes mirrored top to bottom laid over what is left of it
    (:func:`selfval_pixels`; truth = its own depth there), pixels the ``train`` view then
    loses in input and truth alike (with ``hide_seen_m``, also those that see them from
    another frame): a validation a user has on their camera's frames without truth (as a
    choice of the tuning's checkpoint it did no better than the last step on the D435 and
    7-Scenes: docs/experiments.md, "a self-validation to choose the tuning's checkpoint"). A
    missing dataset raises (it names the folder) before anything is written."""
    if hide_seen_m is not None and not hide:
        raise ValueError("hide_seen_m needs hide (the scoring sets whose pixels to hide)")
    for name in sensors:
        if not (imported / name / "frames.jsonl").is_file():
            raise FileNotFoundError(
                f"{imported / name}: no frames.jsonl (run bench/real_set.py first)"
            )
    truth = scored_truth(list(hide)) if hide else {}
    writer = DatasetWriter(
        out, name="real_selfsup", domain="real",
        generator={"real_selfsup": "bench/real_selfsup_set.py"},
        licence="that of each sample (camera.json)",
    )  # fmt: skip
    n = 0
    for name in sensors:
        frames = (
            _checked(f, truth, hide, imported / name)
            for f in iter_frames(imported / name, on_error=report_broken_frame)
        )
        seen: dict[str, np.ndarray] = {}
        seen_val: dict[str, np.ndarray] = {}
        if hide_seen_m is not None:  # needs every frame of the dataset at once
            posed = {frame_key(f): f for f in frames}
            seen = seen_elsewhere(posed, {k: truth[k] for k in posed if k in truth}, hide_seen_m)
            if val_holes:
                val_truth = {}
                for k, f in posed.items():
                    left = _without(f.depth_raw, _gone(k, truth, seen))
                    val_truth[k] = np.where(selfval_pixels(f.depth_raw, left), left, 0.0)
                seen_val = seen_elsewhere(posed, val_truth, hide_seen_m)
            frames = posed.values()
        for f in frames:
            key = frame_key(f)
            # a dataset of several scenes keeps them apart; one named as the dataset, as is
            scene = name if f.record.scene == name else f"{name}__{f.record.scene}"
            if writer.has(f"{scene}/{f.record.view}"):
                continue
            gone = _gone(key, truth, seen)
            depth = _without(f.depth_raw, gone)
            hidden = {"hidden": _hidden_note(hide, hide_seen_m)} if gone is not None else {}
            scale = fx / f.camera.intrinsics.fx
            cam = f.camera
            if val_holes:
                val = selfval_pixels(f.depth_raw, depth)
                if val.any() and not writer.has(f"{scene}/{f.record.view}_selfval"):
                    rgb, gt = resize_frame(f.rgb, depth, scale)
                    _, raw = resize_frame(f.rgb, _without(depth, val), scale)
                    writer.add_view(
                        scene=scene,
                        view=f"{f.record.view}_selfval",
                        split="val",
                        rgb=rgb,
                        depth_raw=raw,
                        depth_gt=gt,
                        camera=_resized_camera(cam, gt.shape, {**hidden, "truth": SELFVAL_TRUTH}),
                    )
                out_val = val | seen_val[key] if key in seen_val else val
                depth = _without(depth, out_val)
                note = hidden.get("hidden")
                hidden = {"hidden": f"{note}; {SELFVAL_HIDDEN}" if note else SELFVAL_HIDDEN}
            rgb, depth = resize_frame(f.rgb, depth, scale)
            writer.add_view(
                scene=scene,
                view=f.record.view,
                split="train",
                rgb=rgb,
                depth_raw=depth,
                depth_gt=depth.copy(),
                camera=_resized_camera(cam, depth.shape, {"truth": OWN_TRUTH, **hidden}),
            )
            n += 1
    return n


OWN_TRUTH = "none: its own measurement (hole transfer)"
SELFVAL_TRUTH = "its own depth under its own holes mirrored top to bottom (self-validation)"
SELFVAL_HIDDEN = "the pixels of its self-validation view <view>_selfval"


def selfval_pixels(measured: np.ndarray, left: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels a frame's self-validation scores, its own holes (``measured``
    <= 0, as it came off the camera) mirrored top to bottom, where ``left`` (what is left of
    its depth after hiding, metres) has depth. Mirrored top to bottom, a stereo camera's band
    stays at its side of the image and falls mostly on the band itself (no truth there): the
    pixels scored are the object and surface holes, moved."""
    return np.flipud(~(measured > 0)) & (left > 0)


def _gone(key: str, truth: dict, seen: dict) -> np.ndarray | None:
    """The pixels hidden from frame ``key``: scored truth, and those seeing it elsewhere."""
    gone = truth[key] > 0 if key in truth else None
    if key in seen:
        gone = seen[key] if gone is None else gone | seen[key]
    return gone


def _without(depth: np.ndarray, gone: np.ndarray | None) -> np.ndarray:
    return depth if gone is None else np.where(gone, 0.0, depth).astype(np.float32)


def _resized_camera(cam: CameraInfo, hw: tuple[int, int], notes: dict) -> CameraInfo:
    return CameraInfo(
        cam.intrinsics.resized(hw[1], hw[0]), cam.T_world_cam, cam.depth_scale,
        {**cam.sensor, **notes},
    )  # fmt: skip


def _checked(f: Frame, truth: dict[str, np.ndarray], hide: Sequence[Path], root: Path) -> Frame:
    """``f``, after checking that the scoring sets' frame of its name has its size."""
    t = truth.get(frame_key(f))
    if t is not None and t.shape != f.depth_raw.shape:
        raise ValueError(
            f"{' '.join(map(str, hide))}: frame {frame_key(f)} is {t.shape}, its frame in {root} "
            f"{f.depth_raw.shape}: not the frames it was made from"
        )
    return f


def _hidden_note(hide: Sequence[Path], hide_seen_m: float | None) -> str:
    note = f"pixels scored by {' '.join(map(str, hide))}"
    if hide_seen_m is not None:
        note += f", and those seeing them from its other frames (within {hide_seen_m} m)"
    return note


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--imported", type=Path, required=True, help="bench/real_set.py's imported/")
    ap.add_argument("--sensors", nargs="+", required=True, help="dataset names in --imported")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--fx", type=float, default=PILE_FX, help="network pixel scale (px)")
    ap.add_argument(
        "--hide", type=Path, nargs="+", default=[],
        help="scoring sets whose scored pixels are removed from the frames first",
    )  # fmt: skip
    ap.add_argument(
        "--hide-seen", type=float, default=None, metavar="TOL_M",
        help="with --hide, also remove the pixels that see a scored pixel from another frame",
    )  # fmt: skip
    ap.add_argument(
        "--val-holes", action="store_true",
        help="also write each frame's self-validation view (its own holes mirrored top to bottom)",
    )  # fmt: skip
    args = ap.parse_args(argv)
    n = write_selfsup_set(
        args.imported, args.sensors, args.out, args.fx, args.hide, args.hide_seen, args.val_holes
    )
    print(f"{args.out}: {n} frames written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
