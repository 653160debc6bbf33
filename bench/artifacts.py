"""Artifact-model benchmark: frames/s of the parametric model and of the active-stereo
simulator on the same views, with the hole fraction each one produces.

    .venv/bin/python bench/artifacts.py [--scenes 2] [--repeats 20] [--spp 16] [--out bench/results]

Runs, in one command on this machine:

1. Views: ``--scenes`` demo-config scenes at 640x360 (4 views each), sampled without Blender;
   per view the geometry passes by ray casting the scene's meshes
   (``synth.ir_render.raycast_passes``) and metallic / roughness from its materials
   (``synth.render.surface_maps``). Untimed; saved to a temporary ``.npz`` that both timing
   processes read, so both models see the same passes.
2. Parametric model (``synth.artifacts.parametric.degrade``) on ONE core, in a child process
   started with ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1`` and calling
   ``cv2.setNumThreads(1)``: every thread pool the model can reach (OpenBLAS under numpy,
   OpenCV) is capped at one thread, so it computes on one core at a time. It is not pinned
   with ``os.sched_setaffinity``: another benchmark may share the two cores, and pinning
   could tie the child to the busy one while a single thread lets the scheduler use the
   free one. The child's CPU time per frame (``time.process_time``, all its threads) next to
   the wall time shows it (and the CPU seconds of each of its threads, from ``/proc``):
   CPU / wall <= 1, below 1 when the child waited for a core; then frames/s by CPU time
   (1 / median CPU seconds per frame) is the better estimate of the model with a core to
   itself. Per view: one warm-up call with the generator
   ``synth render`` uses (``artifact_rng(seed, scene, view)``; its output gives the hole
   fraction), then ``--repeats`` timed calls; frames/s = 1 / median time per frame, and the
   fastest frame. Two configurations: the default (raw depth stream) and the RealSense
   post-processing (spatial filter + ``farthest_from_around`` hole filling). Then a cProfile
   (CPU-time clock) of the default configuration over the same views, 5 calls each (top
   functions in the JSON, and in the table file when the model is under the 30 frames/s
   goal).
3. Active-stereo simulator (``ActiveStereoSimulator(spec, ActiveStereoConfig(ir_width=640,
   spp=16)).degrade(view, rng)``: Mitsuba IR pair, sensor noise, SGBM, registration into the
   colour camera) in a second child process with ALL cores (Dr.Jit's and OpenCV's default
   thread counts, as users run it). The simulator's construction (mesh export, scene load)
   is timed per scene and reported apart; so is the first view of the process (Dr.Jit
   compiles its kernels there), which the median leaves out. Also the IR-pair render's
   share of each view (``renderer.render`` wrapped with a timer).

Hole fraction of a frame: of the pixels where the ray-cast truth depth is > 0, the fraction
the model reports as 0. Ratios are of timings from the same run. ``os.getloadavg()`` is
recorded at the start and after each stage (other jobs may share the machine).

Writes ``artifacts.json`` and ``artifacts.md`` (tables) under ``--out``.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import platform
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.artifacts_report import SIZE, tables  # noqa: E402
from realdata.config import load_config  # noqa: E402
from synth.artifacts.models import sensor_view  # noqa: E402
from synth.render import SynthConfig, artifact_rng, surface_maps  # noqa: E402
from synth.sampler import sample_scene  # noqa: E402

ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def demo_config(path: Path) -> SynthConfig:
    return load_config(
        SynthConfig, path, [f"scene.rig.width={SIZE[0]}", f"scene.rig.height={SIZE[1]}"]
    )


def scenes(args) -> list:
    cfg = demo_config(args.config)
    return [sample_scene(cfg.scene, args.seed, k) for k in range(args.scenes)]


def load_avg() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def hole_fraction(depth: np.ndarray, truth: np.ndarray) -> float:
    on = truth > 0
    return float((depth[on] <= 0).mean())


def thread_cpu_s() -> list[float]:
    """CPU seconds (user + system) of each OS thread of this process so far."""
    tick, out = os.sysconf("SC_CLK_TCK"), []
    for tid in sorted(os.listdir("/proc/self/task")):
        stat = Path(f"/proc/self/task/{tid}/stat").read_text()
        fields = stat.rsplit(")", 1)[1].split()  # after the command name
        out.append((int(fields[11]) + int(fields[12])) / tick)  # utime, stime
    return out


def write_views(args, path: Path) -> dict:
    """Ray-cast passes of every view into ``path`` (.npz); returns timing and coverage."""
    from synth.ir_render import raycast_passes

    arrays, t0 = {}, time.perf_counter()
    for k, spec in enumerate(scenes(args)):
        for vi, view in enumerate(spec.views):
            depth, normals, instance = raycast_passes(
                spec, np.asarray(view.T_world_cam), view.intrinsics
            )
            _, metallic, roughness = surface_maps(spec, instance, depth)
            for name, a in zip(
                ("depth", "normals", "instance", "metallic", "roughness"),
                (depth, normals, instance, metallic, roughness),
                strict=True,
            ):
                arrays[f"{k}_{vi}_{name}"] = a
    np.savez(path, **arrays)
    depths = [a for key, a in arrays.items() if key.endswith("_depth")]
    return {
        "raycast_s_per_view": (time.perf_counter() - t0) / len(depths),
        "truth_coverage": float(np.mean([(d > 0).mean() for d in depths])),
        "metal_fraction": float(
            np.mean([(a > 0).mean() for key, a in arrays.items() if key.endswith("_metallic")])
        ),
    }


def load_views(args, path: Path):
    """[(scene index, view index, spec, GeometryPasses)] from :func:`write_views`' file."""
    from synth.artifacts import GeometryPasses

    data = np.load(path)
    out = []
    for k, spec in enumerate(scenes(args)):
        for vi in range(len(spec.views)):
            names = ("depth", "normals", "instance", "metallic", "roughness")
            out.append((k, vi, spec, GeometryPasses(*(data[f"{k}_{vi}_{n}"] for n in names))))
    return out


def parametric_child(args) -> dict:
    """Time the parametric model on one thread (this process is started with one-thread
    environment variables) and profile it."""
    import cv2

    from synth.artifacts.parametric import ParametricConfig, degrade
    from synth.artifacts.postprocess import PostprocessConfig

    cv2.setNumThreads(1)
    views = load_views(args, args.views)
    configs = {
        "parametric": ParametricConfig(),
        "parametric + postprocess": ParametricConfig(
            postprocess=PostprocessConfig(spatial=True, hole_filling="farthest_from_around")
        ),
    }
    rows = []
    for name, pcfg in configs.items():
        wall, cpu, holes, per_view = [], [], [], []
        for k, vi, spec, passes in views:
            sensor = sensor_view(spec, vi)
            depth = degrade(passes, sensor, pcfg, artifact_rng(args.seed, k, vi))  # warm-up
            holes.append(hole_fraction(depth, passes.depth))
            rng = np.random.default_rng([args.seed, k, vi])
            for _ in range(args.repeats):
                c0, t0 = time.process_time(), time.perf_counter()
                degrade(passes, sensor, pcfg, rng)
                wall.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
            per_view.append(
                {
                    "scene": k,
                    "view": vi,
                    "median_s": float(np.median(wall[-args.repeats :])),
                    "cpu_s_median": float(np.median(cpu[-args.repeats :])),
                }
            )
        med = float(np.median(wall))
        rows.append(
            {
                "model": name,
                "cores": 1,
                "frames": len(wall),
                "median_s": med,
                "min_s": float(np.min(wall)),
                "fps_median": 1.0 / med,
                "fps_best": 1.0 / float(np.min(wall)),
                "cpu_s_median": float(np.median(cpu)),
                "cpu_over_wall": float(np.sum(cpu) / np.sum(wall)),
                "hole_fraction": holes,
                "per_view": per_view,
                "load_avg_after": load_avg(),
            }
        )
        skip = ("hole_fraction", "per_view")
        print(json.dumps({k: v for k, v in rows[-1].items() if k not in skip}), flush=True)
    # Profile: the default configuration, every view, a few calls each.
    profiler, n = cProfile.Profile(time.process_time), 0  # CPU time: robust to load
    profiler.enable()
    for k, vi, spec, passes in views:
        sensor, rng = sensor_view(spec, vi), np.random.default_rng([args.seed, k, vi])
        for _ in range(5):
            degrade(passes, sensor, configs["parametric"], rng)
            n += 1
    profiler.disable()
    stats = pstats.Stats(profiler)
    top = []
    for (file, line, func), (_, ncalls, tottime, cumtime, _) in stats.stats.items():
        where = func if file == "~" else f"{Path(file).name}:{line}({func})"
        top.append(
            {
                "function": where,
                "calls_per_frame": ncalls / n,
                "tottime_ms_per_frame": 1000 * tottime / n,
                "cumtime_ms_per_frame": 1000 * cumtime / n,
            }
        )
    top.sort(key=lambda r: -r["tottime_ms_per_frame"])
    return {
        "rows": rows,
        "profile_frames": n,
        "profile_top": top[:15],
        "thread_cpu_s": thread_cpu_s(),
        "env": {v: os.environ.get(v) for v in ONE_THREAD},
        "cv2_threads": cv2.getNumThreads(),
    }


def active_stereo_child(args) -> dict:
    """Time the active-stereo simulator with all cores."""
    import cv2

    from synth._mitsuba import import_mitsuba
    from synth.artifacts.active_stereo import ActiveStereoConfig, ActiveStereoSimulator

    t0 = time.perf_counter()
    import_mitsuba("auto")
    import drjit as dr

    import_s = time.perf_counter() - t0
    cfg = ActiveStereoConfig(ir_width=SIZE[0], spp=args.spp)
    views = load_views(args, args.views)
    build_s, per_view = [], []
    for k, spec in enumerate(scenes(args)):
        t0 = time.perf_counter()
        sim = ActiveStereoSimulator(spec, cfg)
        build_s.append(time.perf_counter() - t0)
        render_s: list[float] = []
        inner = sim.renderer.render

        def timed_render(*a, _inner=inner, _out=render_s):
            r0 = time.perf_counter()
            result = _inner(*a)
            _out.append(time.perf_counter() - r0)
            return result

        sim.renderer.render = timed_render
        with sim:
            for kk, vi, _, passes in views:
                if kk != k:
                    continue
                c0, t0 = time.process_time(), time.perf_counter()
                out = sim.degrade(vi, artifact_rng(args.seed, k, vi))
                wall = time.perf_counter() - t0
                per_view.append(
                    {
                        "scene": k,
                        "view": vi,
                        "s": wall,
                        "cpu_s": time.process_time() - c0,
                        "render_s": render_s[-1],
                        "hole_fraction": hole_fraction(out.depth_raw, passes.depth),
                    }
                )
                print(json.dumps(per_view[-1]), flush=True)
    timed = per_view[1:]  # the process's first view compiles Dr.Jit kernels
    wall = [v["s"] for v in timed]
    med = float(np.median(wall))
    return {
        "row": {
            "model": "active stereo (Mitsuba + SGBM)",
            "cores": os.cpu_count(),
            "frames": len(timed),
            "median_s": med,
            "min_s": float(np.min(wall)),
            "fps_median": 1.0 / med,
            "fps_best": 1.0 / float(np.min(wall)),
            "cpu_s_median": float(np.median([v["cpu_s"] for v in timed])),
            "cpu_over_wall": float(sum(v["cpu_s"] for v in timed) / sum(wall)),
            "hole_fraction": [v["hole_fraction"] for v in per_view],
            "load_avg_after": load_avg(),
        },
        "import_mitsuba_s": import_s,
        "construct_s": build_s,
        "first_view_s": per_view[0]["s"],
        "first_view_render_s": per_view[0]["render_s"],
        "render_s_median": float(np.median([v["render_s"] for v in timed])),
        "per_view": per_view,
        "spp": args.spp,
        "ir_width": SIZE[0],
        "variant": import_mitsuba("auto").variant(),
        "drjit_threads": dr.thread_count(),
        "cv2_threads": cv2.getNumThreads(),
    }


def run_child(args, kind: str, views: Path, result: Path, one_thread: bool) -> dict:
    env = dict(os.environ)
    for var in ONE_THREAD:
        if one_thread:
            env[var] = "1"
        else:
            env.pop(var, None)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", kind]
    cmd += ["--views", str(views), "--result", str(result), "--config", str(args.config)]
    cmd += ["--scenes", str(args.scenes), "--seed", str(args.seed)]
    cmd += ["--repeats", str(args.repeats), "--spp", str(args.spp)]
    subprocess.run(cmd, env=env, check=True)
    return json.loads(result.read_text())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "synth" / "demo.yaml")
    ap.add_argument("--child", choices=("parametric", "active_stereo"), help=argparse.SUPPRESS)
    ap.add_argument("--views", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--result", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child = parametric_child if args.child == "parametric" else active_stereo_child
        args.result.write_text(json.dumps(child(args)))
        return 0

    result: dict = {
        "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores, no GPU used",
        "resolution": list(SIZE),
        "scenes": args.scenes,
        "repeats": args.repeats,
        "load_avg": {"start": load_avg()},
    }
    with tempfile.TemporaryDirectory() as tmp:
        views = Path(tmp) / "views.npz"
        result["views_info"] = write_views(args, views)
        result["views"] = args.scenes * demo_config(args.config).scene.rig.views
        result["parametric"] = run_child(
            args, "parametric", views, Path(tmp) / "parametric.json", True
        )
        result["load_avg"]["after_parametric"] = load_avg()
        result["active_stereo"] = run_child(
            args, "active_stereo", views, Path(tmp) / "active_stereo.json", False
        )
        result["load_avg"]["end"] = load_avg()
    par, phys = result["parametric"]["rows"][0], result["active_stereo"]["row"]
    result["ratio_physical_over_parametric"] = phys["median_s"] / par["median_s"]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "artifacts.json").write_text(json.dumps(result, indent=1))
    md = tables(result)
    (args.out / "artifacts.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
