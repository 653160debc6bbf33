"""Active-stereo benchmark: seconds per view for IR rendering and for matching, peak memory,
accuracy on flat walls, and a figure per benchmark scene.

    .venv/bin/python bench/active_stereo.py [--out bench/results] [--spp 16]

Runs, in one command on this machine:

1. Speed, at 640x360 and at 1280x720 IR, each resolution in a fresh child process (its peak
   RSS is its own): on two demo-config scenes (sampled, no Blender), the IR pair rendered with
   the default variant (``auto``: ``llvm_ad_rgb`` here) and, as the baseline in the same
   process, with the single-band ``llvm_ad_mono``; matching with the simulator's matcher and, as its
   baseline, bare OpenCV SGBM (no padding, texture check or refinement). The first render of
   a process compiles Dr.Jit kernels and is reported apart (``first_pair_s``).
2. Accuracy on a flat white Lambertian wall at 0.5, 1 and 2 m at both resolutions: fill rate
   over Intel's central 80% ROI and RMS depth error against Intel's formula
   ``RMS = z^2 * 0.08 / (f * B)`` (goal: fill >= 99%, RMS within 2x).
3. Figures ``active_stereo_<scene>.png``: IR left | simulated depth | true depth | error, for
   the walls, a mirror-finish shaft and its diffuse twin, and the two demo scenes (depths in
   the colour camera; truth by ray casting the same meshes).

Writes ``active_stereo.json`` and ``active_stereo.md`` (tables) under ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import os
import platform
import resource
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.figures import colorize, label  # noqa: E402
from realdata.camera import Intrinsics, look_at  # noqa: E402
from realdata.config import load_config  # noqa: E402
from synth.artifacts.active_stereo import ActiveStereoConfig, ActiveStereoSimulator  # noqa: E402
from synth.artifacts.stereo_matching import MatchConfig, match_disparity, to_uint8  # noqa: E402
from synth.camera_models import D415  # noqa: E402
from synth.ir_render import raycast_depth  # noqa: E402
from synth.ir_sensor import exposure_for, sensor_response  # noqa: E402
from synth.render import SynthConfig  # noqa: E402
from synth.sampler import sample_scene  # noqa: E402
from synth.scenes import (  # noqa: E402
    MaterialSpec,
    MeshSpec,
    ObjectSpec,
    SceneSpec,
    TableSpec,
    ViewSpec,
    matrix4,
)

WHITE = MaterialSpec("white", 10, (0.8, 0.8, 0.8), 0.0, 1.0)
RGB = Intrinsics(fx=460.0, fy=460.0, cx=319.5, cy=179.5, width=640, height=360)
WALLS_M = (0.5, 1.0, 2.0)


def _scene(name, objects=(), eye=(0.0, 0.0, 1.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)):
    T = look_at(np.array(eye), np.array(target), up=np.array(up))
    view = ViewSpec("view_00", RGB, matrix4(T))
    table = TableSpec((8.0, 8.0), 0.05, WHITE)
    return SceneSpec(name, 0, 0, tuple(objects), table, (), 0.0, (view,), sensor=D415.sensor_spec())


def wall(z: float) -> SceneSpec:
    return _scene(f"wall_{z:.1f}m", eye=(0.0, 0.0, z))


def shaft(material: MaterialSpec) -> SceneSpec:
    T_obj = np.eye(4)
    T_obj[:3, 3] = (0.0, 0.0, 0.04)
    params = {"length": 0.16, "diameter": 0.05, "collar_d": 0.06, "collar_l": 0.02}
    obj = ObjectSpec(1, MeshSpec("shaft", params), matrix4(T_obj), material)
    return _scene(
        f"shaft_{material.name}", [obj], eye=(0.05, -0.35, 0.55), target=(0, 0, 0.03), up=(0, 0, 1)
    )


def demo_scenes(n: int = 2) -> list[SceneSpec]:
    cfg = load_config(SynthConfig, ROOT / "configs" / "synth" / "demo.yaml")
    return [sample_scene(cfg.scene, 0, k) for k in range(n)]


def bare_sgbm(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The baseline matcher: OpenCV SGBM with the same block and range, nothing else."""
    m = MatchConfig()
    area = m.block_px * m.block_px
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=D415.num_disparities,
        blockSize=m.block_px,
        P1=int(m.p1 * area),
        P2=int(m.p2 * area),
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    return sgbm.compute(to_uint8(left), to_uint8(right)).astype(np.float32) / 16.0


def speed_child(width: int, spp: int, queue) -> None:
    """One resolution's timings, in a fresh process; puts a dict on ``queue``."""
    out: dict = {"ir_width": width}
    for variant in ("auto", "llvm_ad_mono"):
        cfg = ActiveStereoConfig(ir_width=width, spp=spp, variant=variant)
        pair_s, match_s, bare_s, first = [], [], [], None
        for spec in demo_scenes():
            with ActiveStereoSimulator(spec, cfg) as sim:
                cam = sim.camera
                for vi in range(len(spec.views)):
                    rng = np.random.default_rng(vi)
                    t0 = time.perf_counter()
                    left_l, right_l = sim.renderer.render(vi, vi)
                    dt = time.perf_counter() - t0
                    if first is None:
                        first = dt
                        continue
                    pair_s.append(dt)
                    e = exposure_for(left_l, cam.response)
                    left = sensor_response(left_l, e, cam.response, rng)
                    right = sensor_response(right_l, e, cam.response, rng)
                    t0 = time.perf_counter()
                    match_disparity(left, right, sim.match)
                    match_s.append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    bare_sgbm(left, right)
                    bare_s.append(time.perf_counter() - t0)
        key = "rgb" if variant == "auto" else "mono"
        out[key] = {
            "first_pair_s": first,
            "pair_s": float(np.median(pair_s)),
            "match_s": float(np.median(match_s)),
            "bare_sgbm_s": float(np.median(bare_s)),
            "views": len(pair_s),
        }
    out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    queue.put(out)


def wall_figures(z: float, width: int, spp: int) -> tuple[dict, object]:
    cfg = ActiveStereoConfig(ir_width=width, spp=spp)
    spec = wall(z)
    with ActiveStereoSimulator(spec, cfg) as sim:
        out = sim.degrade(0, np.random.default_rng(0))
    h, w = out.depth_ir.shape
    roi = out.depth_ir[h // 10 : h - h // 10, w // 10 : w - w // 10]
    valid = roi > 0
    rms = float(np.sqrt(np.mean((roi[valid] - z) ** 2))) if valid.any() else float("nan")
    intel = z * z * 0.08 / (out.ir_intrinsics.fx * D415.baseline_m)
    row = {
        "z_m": z,
        "ir_width": width,
        "fill": float(valid.mean()),
        "rms_mm": 1000 * rms,
        "intel_rms_mm": 1000 * intel,
        "ratio": rms / intel,
        "median_err_mm": 1000 * float(np.median(roi[valid] - z)),
    }
    return row, out


def figure(spec: SceneSpec, out, path: Path) -> dict:
    """IR left | simulated depth | true depth | |error|, at the colour camera's size."""
    view = spec.views[0]
    truth = raycast_depth(spec, np.asarray(view.T_world_cam), view.intrinsics)
    sim = out.depth_raw
    both = (sim > 0) & (truth > 0)
    lo, hi = np.percentile(truth[truth > 0], [1, 99])
    err_mm = np.abs(sim - truth) * 1000
    h, w = truth.shape
    ir = cv2.resize(to_uint8(out.ir_left), (w, h), interpolation=cv2.INTER_AREA)
    panels = [
        label(cv2.cvtColor(ir, cv2.COLOR_GRAY2BGR), "IR left (dots)"),
        label(colorize(sim, lo, hi, sim > 0), f"simulated depth {lo:.2f}-{hi:.2f} m"),
        label(colorize(truth, lo, hi, truth > 0), "true depth"),
        label(colorize(err_mm, 0.0, 20.0, both), "|error| 0-20 mm, holes black"),
    ]
    grid = np.hstack(panels)
    if w > 320:
        grid = cv2.resize(grid, (grid.shape[1] // 2, grid.shape[0] // 2), cv2.INTER_AREA)
    cv2.imwrite(str(path), grid)
    on = truth > 0
    good = (np.abs(sim - truth) < 0.005) & both
    row = {
        "scene": spec.scene_id,
        "fill": float((sim[on] > 0).mean()),
        "within_5mm": float(good[on].mean()),
        "median_abs_err_mm": float(np.median(err_mm[both])) if both.any() else float("nan"),
        "part_fill": float("nan"),
        "part_within_5mm": float("nan"),
        "figure": path.name,
    }
    if spec.objects:  # the parts' pixels: nearer than the bare table by 5 mm or more
        table = raycast_depth(
            dataclasses.replace(spec, objects=()), np.asarray(view.T_world_cam), view.intrinsics
        )
        part = on & (truth < table - 0.005)
        row["part_fill"] = float((sim[part] > 0).mean())
        row["part_within_5mm"] = float(good[part].mean())
    return row


def tables(result: dict) -> str:
    lines = [
        "Active-stereo speed per view (median over the views of 2 demo scenes; "
        f"{result['machine']})",
        "",
        "| IR size | IR pair s (rgb, default) | IR pair s (mono) | mono/rgb | matching s | "
        "bare SGBM s | ours/bare | pair + matching s | first pair s (JIT) | peak RSS MiB |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in result["speed"]:
        m, c = r["rgb"], r["mono"]
        lines.append(
            f"| {r['ir_width']}x{r['ir_width'] * 9 // 16} | {m['pair_s']:.2f} | {c['pair_s']:.2f} "
            f"| {c['pair_s'] / m['pair_s']:.2f} | {m['match_s']:.3f} | {m['bare_sgbm_s']:.3f} "
            f"| {m['match_s'] / m['bare_sgbm_s']:.2f} | {m['pair_s'] + m['match_s']:.2f} "
            f"| {m['first_pair_s']:.2f} | {r['peak_rss_mib']:.0f} |"
        )
    lines += [
        "",
        f"Flat white wall, central 80% ROI, {result['spp']} spp: fill and RMS depth error vs "
        "Intel's z^2 * 0.08 / (f B)",
        "",
        "| IR size | z m | fill | RMS mm | Intel RMS mm | ratio | median error mm |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in result["walls"]:
        lines.append(
            f"| {r['ir_width']}x{r['ir_width'] * 9 // 16} | {r['z_m']:.1f} | {r['fill']:.4f} "
            f"| {r['rms_mm']:.2f} | {r['intel_rms_mm']:.2f} | {r['ratio']:.2f} "
            f"| {r['median_err_mm']:+.2f} |"
        )
    lines += [
        "",
        "Benchmark scenes (640x360 IR, depth in the colour camera against ray-cast truth)",
        "",
        "| scene | fill | within 5 mm | median abs error mm | parts: fill | parts: within 5 mm "
        "| figure |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for r in result["scenes"]:
        lines.append(
            f"| {r['scene']} | {r['fill']:.3f} | {r['within_5mm']:.3f} "
            f"| {r['median_abs_err_mm']:.2f} | {r['part_fill']:.3f} | {r['part_within_5mm']:.3f} "
            f"| {r['figure']} |"
        )
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--spp", type=int, default=16)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    result: dict = {
        "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores, no GPU used",
        "spp": args.spp,
        "speed": [],
        "walls": [],
        "scenes": [],
    }
    ctx = mp.get_context("spawn")
    for width in (640, 1280):
        q = ctx.Queue()
        p = ctx.Process(target=speed_child, args=(width, args.spp, q))
        p.start()
        result["speed"].append(q.get())
        p.join()
        print(json.dumps(result["speed"][-1]), flush=True)
    for width in (640, 1280):
        for z in WALLS_M:
            row, out = wall_figures(z, width, args.spp)
            result["walls"].append(row)
            print(json.dumps(row), flush=True)
            if width == 640:
                spec = wall(z)
                path = args.out / f"active_stereo_{spec.scene_id}.png"
                result["scenes"].append(figure(spec, out, path))
    mirror = MaterialSpec("chrome", 3, (0.6, 0.6, 0.6), 1.0, 0.0)
    diffuse = MaterialSpec("painted", 6, (0.6, 0.6, 0.6), 0.0, 1.0)
    cfg = ActiveStereoConfig(ir_width=640, spp=args.spp)
    for spec in [shaft(mirror), shaft(diffuse), *demo_scenes()]:
        spec = dataclasses.replace(spec, views=spec.views[:1])
        with ActiveStereoSimulator(spec, cfg) as sim:
            out = sim.degrade(0, np.random.default_rng(0))
        row = figure(spec, out, args.out / f"active_stereo_{spec.scene_id}.png")
        result["scenes"].append(row)
        print(json.dumps(row), flush=True)
    (args.out / "active_stereo.json").write_text(json.dumps(result, indent=1))
    md = tables(result)
    (args.out / "active_stereo.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
