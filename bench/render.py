"""Render benchmark: views/min at 640x360, peak memory per worker, overhead of the pipeline.

    .venv/bin/python bench/render.py [--scenes 3] [--out bench/results]

Runs, in one command on this machine:

1. ``synth render`` (``render_batch``, one worker process) of ``--scenes`` scenes of the demo
   config at 640x360 with the config's sample count: every pass, the artifact model, PNG
   writing and the manifest. Wall time per view, and the worker's peak RSS (the largest
   ``ru_maxrss`` of the finished child processes).
2. A bare bpy render of the same scenes in this process: each scene built by
   ``synth.blender.build_scene`` (untimed), then ``bpy.ops.render.render`` timed alone for
   each view.

Writes ``render.json`` and ``render.md`` (a table) under ``--out``. The ratio full/bare is
the pipeline's overhead (goal: at most 1.3).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from realdata.config import load_config  # noqa: E402
from synth.blender import build_scene, render_still, set_camera  # noqa: E402
from synth.render import SynthConfig, render_batch  # noqa: E402
from synth.sampler import sample_scene  # noqa: E402


def bare_render_seconds(cfg: SynthConfig, seed: int, scenes: int) -> list[float]:
    """Seconds of ``bpy.ops.render.render`` alone for each view of the scenes."""
    with tempfile.TemporaryDirectory() as tmp:
        times = []
        for k in range(scenes):
            spec = sample_scene(cfg.scene, seed, k)
            scene = build_scene(spec, cfg.render)
            for view in spec.views:
                path = Path(tmp) / f"bare_{view.name}.exr"
                set_camera(scene, view, path)
                t0 = time.perf_counter()
                render_still(scene, path)
                times.append(time.perf_counter() - t0)
    return times


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "synth" / "demo.yaml")
    args = ap.parse_args()
    cfg = load_config(SynthConfig, args.config, ["scene.rig.width=640", "scene.rig.height=360"])
    cfg = dataclasses.replace(cfg, render=dataclasses.replace(cfg.render, threads=0))
    views = args.scenes * cfg.scene.rig.views

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        data = Path(tmp) / "data"
        summary = render_batch(cfg, data, scenes=args.scenes, seed=args.seed, workers=1)
        full_s = time.perf_counter() - t0
    if summary["failed"]:
        raise SystemExit(f"render failed: {summary['failed']}")
    worker_peak_mib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    bare = bare_render_seconds(cfg, args.seed, args.scenes)
    bare_s = sum(bare)
    result = {
        "machine": "2-core CPU, no GPU (the project's development machine)",
        "resolution": [640, 360],
        "samples": cfg.render.samples,
        "denoise": cfg.render.denoise,
        "scenes": args.scenes,
        "views": views,
        "full_seconds": full_s,
        "full_views_per_min": views / full_s * 60,
        "bare_seconds": bare_s,
        "bare_views_per_min": views / bare_s * 60,
        "overhead_ratio": full_s / bare_s,
        "worker_peak_rss_mib": worker_peak_mib,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "render.json").write_text(json.dumps(result, indent=1))
    table = [
        "| what | value |",
        "|---|---:|",
        f"| `synth render` views/min (640x360, {cfg.render.samples} spp, all passes, 1 worker) "
        f"| {result['full_views_per_min']:.1f} |",
        f"| bare `bpy.ops.render.render` views/min, same scenes "
        f"| {result['bare_views_per_min']:.1f} |",
        f"| overhead ratio full / bare (goal <= 1.3) | {result['overhead_ratio']:.2f} |",
        f"| peak RSS of the worker process | {worker_peak_mib:.0f} MiB |",
    ]
    (args.out / "render.md").write_text("\n".join(table) + "\n")
    print("\n".join(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
