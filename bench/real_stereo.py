"""Real-stereo benchmark: the artifact simulator's stereo matcher on a real D415 IR pair and on
Middlebury 2014 Motorcycle (quarter size).

    .venv/bin/python bench/real_stereo.py [--samples ../shared/realdata-samples]
        [--out bench/results] [--repeats 3]

Runs, in one command on this machine, ``synth.artifacts.stereo_matching.match_disparity`` on:

1. ``d3roma-d415/assets_examples/``: the left/right IR images of a real RealSense D415 (640x360,
   projector dots) against the camera's own depth (uint16 mm, left IR frame). Our depth is
   ``disparity_to_depth`` not rounded to 1 mm (rounding would make every median a whole
   mm). Figures: fill rate (valid fraction
   of all pixels) of our depth and of the camera's; median and 90th percentile of
   ``|ours - camera|`` (mm) where both are valid; the constant disparity offset between the
   two (median of ``ours - fx * B / camera`` over pixels valid in both; the exported IR pair
   and the depth stream are known to differ by about +0.68 px) and the same depth figures
   after subtracting it from our disparity (and the median ``|ours - camera|`` disparity
   left after it, px). Rows: the default ``MatchConfig`` (with
   ``num_disparities=128``) and the same with ``refine_iterations=0``.
2. ``sttr-middlebury2014-motorcycleQ/``: im0/im1 (converted to grey) against ``disp0GT.pfm``.
   Bad-2px rate (``|ours - gt| > 2`` px, an invalid pixel of ours counts as bad), the same
   rate over only the pixels ours has, and our fill rate; over non-occluded pixels
   (``mask0nocc.png`` = 255) with known GT, and over all pixels with known GT. Rows: the
   default ``MatchConfig`` with ``min_disparity_px=0, num_disparities=80``, then the same with
   ``texture_threshold=0`` (passive images: the D400-style texture check discards smooth
   surfaces that SGBM matches well), then that with ``block_px=5``.

Matching time is the median of ``--repeats`` runs (seconds, wall). Writes ``real_stereo.json``,
``real_stereo.md`` (tables) and ``real_stereo_d415.jpg`` (IR left | our depth | camera depth |
``|ours - camera|`` after the offset, holes black) under ``--out``. A sample folder that is
absent is skipped with a message; with none present nothing is written and the exit code is 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.figures import colorize, label  # noqa: E402
from synth.artifacts.stereo_matching import (  # noqa: E402
    MatchConfig,
    disparity_to_depth,
    match_disparity,
)

D415_DIR = "d3roma-d415/assets_examples"
D415_FILES = ("0000_ir_l.png", "0000_ir_r.png", "0000_depth.png")
# Intrinsics of the depth / left IR stream at 640x360 and the IR baseline (d3roma utils/camera.py,
# device "fxm"; see the sample's SOURCE.md).
D415_FX = 443.914642
D415_BASELINE_M = 0.0547803529
D415_DEPTH_UNIT_M = 0.001
"""Unit of the camera's depth PNG, metres."""

MB_DIR = "sttr-middlebury2014-motorcycleQ"
MB_FILES = ("im0.png", "im1.png", "disp0GT.pfm", "mask0nocc.png")


def read_pfm(path: Path) -> np.ndarray:
    """A single-channel PFM ("Pf") as (H, W) float32, top row first (PFM stores rows
    bottom-to-top; a negative scale means little-endian samples)."""
    with open(path, "rb") as f:
        kind = f.readline().strip()
        if kind != b"Pf":
            raise ValueError(f"{path}: not a single-channel PFM (header {kind!r})")
        width, height = (int(x) for x in f.readline().split())
        scale = float(f.readline())
        data = np.frombuffer(f.read(width * height * 4), "<f4" if scale < 0 else ">f4")
    if data.size != width * height:
        raise ValueError(f"{path}: {data.size} samples, expected {width}x{height}")
    return np.flipud(data.reshape(height, width)).astype(np.float32)


def timed_match(
    left: np.ndarray, right: np.ndarray, cfg: MatchConfig, repeats: int
) -> tuple[np.ndarray, float]:
    """Disparity of the pair and the median wall time of ``repeats`` runs, seconds."""
    times = []
    for _ in range(max(repeats, 1)):
        t0 = time.perf_counter()
        disp = match_disparity(left, right, cfg)
        times.append(time.perf_counter() - t0)
    return disp, float(np.median(times))


def missing(folder: Path, files: tuple[str, ...]) -> str | None:
    """Why a sample cannot run (folder or file absent), else None."""
    if not folder.is_dir():
        return f"{folder} is absent"
    absent = [f for f in files if not (folder / f).is_file()]
    return f"{folder} lacks {', '.join(absent)}" if absent else None


def d415_figures(disp: np.ndarray, cam_m: np.ndarray) -> dict:
    """Fill rates, depth differences and the disparity offset of our disparity against the
    camera's depth (metres, 0 = invalid)."""
    fx, b = D415_FX, D415_BASELINE_M
    ours_m = disparity_to_depth(disp, fx, b)
    both = (ours_m > 0) & (cam_m > 0)
    cam_disp = np.where(cam_m > 0, fx * b / np.maximum(cam_m, 1e-9), 0.0)
    diff_px = disp[both] - cam_disp[both]
    offset = float(np.median(diff_px))
    shifted = np.where(disp > offset, disp - offset, 0.0)
    ours2_m = disparity_to_depth(shifted, fx, b)
    both2 = (ours2_m > 0) & (cam_m > 0)
    ad = np.abs(ours_m[both] - cam_m[both]) * 1000.0
    ad2 = np.abs(ours2_m[both2] - cam_m[both2]) * 1000.0
    return {
        "fill_ours": float((ours_m > 0).mean()),
        "fill_camera": float((cam_m > 0).mean()),
        "fill_both": float(both.mean()),
        "median_abs_diff_mm": float(np.median(ad)),
        "p90_abs_diff_mm": float(np.percentile(ad, 90)),
        "offset_px": offset,
        "median_abs_diff_px_after_offset": float(np.median(np.abs(diff_px - offset))),
        "median_abs_diff_mm_after_offset": float(np.median(ad2)),
        "p90_abs_diff_mm_after_offset": float(np.percentile(ad2, 90)),
        "_ours_m": ours_m,
        "_ours_shifted_m": ours2_m,
    }


def d415_figure(
    ir_left: np.ndarray,
    ours_m: np.ndarray,
    cam_m: np.ndarray,
    ours_shifted_m: np.ndarray,
    offset_px: float,
    path: Path,
) -> dict:
    """Write the 2x2 panel; returns the colour ranges used."""
    valid_cam = cam_m > 0
    lo, hi = (float(x) for x in np.percentile(cam_m[valid_cam], [1, 99]))
    diff_max_mm = 10.0
    both = (ours_shifted_m > 0) & valid_cam
    diff_mm = np.abs(ours_shifted_m - cam_m) * 1000.0
    ir = cv2.cvtColor(ir_left, cv2.COLOR_GRAY2BGR) if ir_left.ndim == 2 else ir_left
    panels = [
        label(ir, "left IR (D415)"),
        label(colorize(ours_m, lo, hi, ours_m > 0), f"our depth, {lo:.3f}-{hi:.3f} m"),
        label(colorize(cam_m, lo, hi, valid_cam), f"camera depth, {lo:.3f}-{hi:.3f} m"),
        label(
            colorize(diff_mm, 0.0, diff_max_mm, both),
            f"|ours - camera| after {offset_px:+.2f} px offset, 0-{diff_max_mm:.0f} mm",
        ),
    ]
    grid = np.vstack([np.hstack(panels[:2]), np.hstack(panels[2:])])
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), grid, [cv2.IMWRITE_JPEG_QUALITY, 85]):
        raise SystemExit(f"could not write {path}")
    return {"depth_range_m": [lo, hi], "diff_range_mm": [0.0, diff_max_mm]}


def run_d415(folder: Path, repeats: int, figure: Path) -> dict:
    left = cv2.imread(str(folder / "0000_ir_l.png"), cv2.IMREAD_UNCHANGED)
    right = cv2.imread(str(folder / "0000_ir_r.png"), cv2.IMREAD_UNCHANGED)
    cam_m = cv2.imread(str(folder / "0000_depth.png"), cv2.IMREAD_UNCHANGED).astype(np.float32)
    cam_m *= D415_DEPTH_UNIT_M
    base = MatchConfig(num_disparities=128)
    rows = []
    for name, cfg in [
        ("default (num_disparities=128)", base),
        ("refine_iterations=0", dataclasses.replace(base, refine_iterations=0)),
    ]:
        disp, seconds = timed_match(left, right, cfg, repeats)
        fig = d415_figures(disp, cam_m)
        ours_m, shifted_m = fig.pop("_ours_m"), fig.pop("_ours_shifted_m")
        if not rows:
            ranges = d415_figure(left, ours_m, cam_m, shifted_m, fig["offset_px"], figure)
        rows.append({"name": name, "config": dataclasses.asdict(cfg), "seconds": seconds, **fig})
    return {
        "folder": D415_DIR,
        "size": [int(left.shape[1]), int(left.shape[0])],
        "fx": D415_FX,
        "baseline_m": D415_BASELINE_M,
        "camera_depth_unit_m": D415_DEPTH_UNIT_M,
        "figure": figure.name,
        "figure_ranges": ranges,
        "rows": rows,
    }


def bad_rates(disp: np.ndarray, gt: np.ndarray, sel: np.ndarray, thresh: float = 2.0) -> dict:
    """Bad-``thresh`` rates of ``disp`` over the pixels ``sel`` (which must have known GT)."""
    d, g = disp[sel], gt[sel]
    valid = d > 0
    bad_valid = np.abs(d - g) > thresh
    return {
        "pixels": int(sel.sum()),
        "bad2": float((bad_valid | ~valid).mean()),
        "bad2_valid_only": float(bad_valid[valid].mean()) if valid.any() else float("nan"),
        "fill": float(valid.mean()),
    }


def run_middlebury(folder: Path, repeats: int) -> dict:
    left = cv2.cvtColor(cv2.imread(str(folder / "im0.png")), cv2.COLOR_BGR2GRAY)
    right = cv2.cvtColor(cv2.imread(str(folder / "im1.png")), cv2.COLOR_BGR2GRAY)
    gt = read_pfm(folder / "disp0GT.pfm")
    nocc = cv2.imread(str(folder / "mask0nocc.png"), cv2.IMREAD_GRAYSCALE) == 255
    known = np.isfinite(gt)
    if gt.shape != left.shape:
        raise SystemExit(f"GT {gt.shape} and image {left.shape} differ in size")
    base = MatchConfig(min_disparity_px=0, num_disparities=80)
    no_tex = dataclasses.replace(base, texture_threshold=0.0)
    rows = []
    for name, cfg in [
        ("default (min_disparity_px=0, num_disparities=80)", base),
        ("texture_threshold=0", no_tex),
        ("texture_threshold=0, block_px=5", dataclasses.replace(no_tex, block_px=5)),
    ]:
        disp, seconds = timed_match(left, right, cfg, repeats)
        rows.append(
            {
                "name": name,
                "config": dataclasses.asdict(cfg),
                "seconds": seconds,
                "nonocc": bad_rates(disp, gt, known & nocc),
                "all": bad_rates(disp, gt, known),
            }
        )
    return {
        "folder": MB_DIR,
        "size": [int(left.shape[1]), int(left.shape[0])],
        "gt_known_fraction": float(known.mean()),
        "gt_range_px": [float(gt[known].min()), float(gt[known].max())],
        "rows": rows,
    }


def tables(result: dict) -> list[str]:
    lines = []
    if "d415" in result:
        r = result["d415"]
        lines += [
            f"D415 IR pair vs the camera's depth ({r['size'][0]}x{r['size'][1]}; depth diffs "
            "where both are valid; offset = median(ours - camera) disparity)",
            "",
            "| config | fill ours | fill camera | median abs diff mm | p90 mm | offset px "
            "| median mm after offset | p90 mm after offset | median px after offset | match s |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for row in r["rows"]:
            lines.append(
                f"| {row['name']} | {row['fill_ours']:.3f} | {row['fill_camera']:.3f} "
                f"| {row['median_abs_diff_mm']:.2f} | {row['p90_abs_diff_mm']:.2f} "
                f"| {row['offset_px']:+.3f} | {row['median_abs_diff_mm_after_offset']:.2f} "
                f"| {row['p90_abs_diff_mm_after_offset']:.2f} "
                f"| {row['median_abs_diff_px_after_offset']:.3f} | {row['seconds']:.3f} |"
            )
        lines.append("")
    if "middlebury" in result:
        r = result["middlebury"]
        lines += [
            f"Middlebury 2014 Motorcycle Q ({r['size'][0]}x{r['size'][1]}) vs GT: bad-2px "
            "(invalid counts as bad) / bad-2px over our valid pixels only / our fill",
            "",
            "| config | nonocc bad2 | nonocc bad2 valid-only | nonocc fill | all bad2 "
            "| all bad2 valid-only | all fill | match s |",
            "|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for row in r["rows"]:
            n, a = row["nonocc"], row["all"]
            lines.append(
                f"| {row['name']} | {n['bad2']:.3f} | {n['bad2_valid_only']:.3f} "
                f"| {n['fill']:.3f} | {a['bad2']:.3f} | {a['bad2_valid_only']:.3f} "
                f"| {a['fill']:.3f} | {row['seconds']:.3f} |"
            )
        lines.append("")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--samples",
        type=Path,
        default=ROOT.parent / "shared" / "realdata-samples",
        help="folder of the real samples (default: ../shared/realdata-samples of the repo)",
    )
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per config (median)")
    args = ap.parse_args()
    samples = args.samples.resolve()
    if not samples.is_dir():
        print(f"skipped: real samples folder {samples} is absent")
        return 0

    result: dict = {
        "machine": "2-core CPU, no GPU (the project's development machine)",
        "opencv": cv2.__version__,
        "samples": str(samples),
        "repeats": args.repeats,
    }
    why = missing(samples / D415_DIR, D415_FILES)
    if why:
        print(f"skipped D415 sample: {why}")
    else:
        figure = args.out / "real_stereo_d415.jpg"
        result["d415"] = run_d415(samples / D415_DIR, args.repeats, figure)
    why = missing(samples / MB_DIR, MB_FILES)
    if why:
        print(f"skipped Middlebury sample: {why}")
    else:
        result["middlebury"] = run_middlebury(samples / MB_DIR, args.repeats)
    if "d415" not in result and "middlebury" not in result:
        print("skipped: no sample present, nothing written")
        return 0

    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "real_stereo.json").write_text(json.dumps(result, indent=1))
    lines = tables(result)
    (args.out / "real_stereo.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
