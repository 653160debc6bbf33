"""Is the active-stereo IR render deterministic? The same view rendered again and again with
the same seed, by 1 and by 2 Dr.Jit threads, alone and beside two CPU-bound processes.

    .venv/bin/python bench/mitsuba_determinism.py [--out bench/results]

For each (threads, load): 6 renders of the left IR radiance (float32) of a flat wall at 0.8 m
(``bench/active_stereo.wall``; 320x180 IR, 4 spp, ``llvm_ad_rgb``), compared with the first
(largest absolute difference, pixels that differ), and 4 whole measurements
(``ActiveStereoSimulator.degrade`` with the same generator: quantised IR images, SGBM depth)
compared with the first. Writes ``mitsuba_determinism.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from active_stereo import wall  # noqa: E402

from bench.machine import cpu_model  # noqa: E402
from synth.artifacts.active_stereo import ActiveStereoConfig, ActiveStereoSimulator  # noqa: E402


def burn(stop) -> None:
    x = 0.0
    while not stop.is_set():
        for i in range(100000):
            x += i * 0.5


def measure(threads: int, load: bool) -> dict:
    spec = wall(0.8)
    cfg = ActiveStereoConfig(ir_width=320, spp=4, threads=threads)
    ctx = mp.get_context("spawn")
    stop, procs = ctx.Event(), []
    if load:
        procs = [ctx.Process(target=burn, args=(stop,)) for _ in range(2)]
        for p in procs:
            p.start()
    try:
        with ActiveStereoSimulator(spec, cfg) as sim:
            rad = [np.asarray(sim.renderer.render(0, 0)[0]) for _ in range(6)]
            deg = [sim.degrade(0, np.random.default_rng(3)) for _ in range(4)]
    finally:
        stop.set()
        for p in procs:
            p.join()
    return {
        "threads": threads,
        "load": load,
        "pixels": int(rad[0].size),
        "radiance_max_abs_diff": [float(np.abs(r - rad[0]).max()) for r in rad[1:]],
        "radiance_mean": float(rad[0].mean()),
        "radiance_pixels_differ": [int((r != rad[0]).sum()) for r in rad[1:]],
        "ir_left_pixels_differ": [int((d.ir_left != deg[0].ir_left).sum()) for d in deg[1:]],
        "depth_pixels_differ": [int((d.depth_raw != deg[0].depth_raw).sum()) for d in deg[1:]],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args()
    rows = [measure(t, load) for t in (1, 2) for load in (False, True)]
    result = {"cpu": cpu_model(), "rows": rows}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "mitsuba_determinism.json").write_text(json.dumps(result, indent=1))
    lines = [
        f"# Active-stereo IR render, same seed again ({result['cpu']})",
        "",
        "| threads | 2 CPU-bound processes beside | radiance: max abs diff | radiance: pixels "
        "that differ (of each render) | IR image: pixels that differ | depth: pixels that differ |",
        "|---:|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['threads']} | {'yes' if r['load'] else 'no'} | "
            f"{max(r['radiance_max_abs_diff']):.2g} | "
            f"{min(r['radiance_pixels_differ'])}-{max(r['radiance_pixels_differ'])} of "
            f"{r['pixels']} | {max(r['ir_left_pixels_differ'])} | {max(r['depth_pixels_differ'])} |"
        )
    (args.out / "mitsuba_determinism.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
