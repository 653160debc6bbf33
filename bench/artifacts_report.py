"""The report of the artifact-model benchmark (``bench/artifacts.py``): ``artifacts.md``
from its result."""

from __future__ import annotations

import numpy as np

SIZE = (640, 360)
"""Width, height of the benchmark's views, pixels."""
GOAL_FPS = 30.0
"""The parametric model's goal, frames per second on one core."""


def holes_cell(h: list[float]) -> str:
    return f"{np.mean(h):.3f} ({np.min(h):.3f}-{np.max(h):.3f})"


def tables(result: dict) -> str:
    phys = result["active_stereo"]["row"]
    rows = [*result["parametric"]["rows"], phys]
    lines = [
        f"Artifact models on the same {result['views']} views ({result['scenes']} demo scenes x "
        f"4 views, {SIZE[0]}x{SIZE[1]}; {result['machine']}); load average (1, 5, 15 min) at "
        f"the start {result['load_avg']['start']}, after the parametric runs "
        f"{result['load_avg']['after_parametric']}, at the end {result['load_avg']['end']}",
        "",
        "| model | frames/s (median) | ms/frame median | ms/frame min | cores "
        "| physical / this, time per frame | CPU ms/frame | frames/s by CPU time | CPU / wall "
        "| hole fraction mean (min-max) | load avg 1 min after |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    for r in rows:
        ratio = "-" if r is phys else f"{phys['median_s'] / r['median_s']:.1f}"
        lines.append(
            f"| {r['model']} | {r['fps_median']:.1f} | {1000 * r['median_s']:.1f} "
            f"| {1000 * r['min_s']:.1f} | {r['cores']} | {ratio} "
            f"| {1000 * r['cpu_s_median']:.1f} | {1 / r['cpu_s_median']:.1f} "
            f"| {r['cpu_over_wall']:.2f} | {holes_cell(r['hole_fraction'])} "
            f"| {r['load_avg_after'][0]:.2f} |"
        )
    a = result["active_stereo"]
    par = result["parametric"]["rows"][0]
    lines += [
        "",
        f"Parametric: {par['frames']} timed frames per row ({result['repeats']} per view after "
        f"one warm-up), one thread (OMP/OPENBLAS/MKL_NUM_THREADS=1, cv2.setNumThreads(1)); goal "
        f">= {GOAL_FPS:.0f} frames/s on one core: "
        f"{'met' if par['fps_median'] >= GOAL_FPS else 'NOT met'} "
        f"(best frame {par['fps_best']:.1f} frames/s, by CPU time "
        f"{1 / par['cpu_s_median']:.1f}). CPU / wall below 1 (cores x 1 for one thread) means "
        "the process waited for a core: the machine was shared. CPU seconds of each of the "
        "child's threads: "
        f"{', '.join(f'{c:.2f}' for c in result['parametric']['thread_cpu_s'])}.",
        f"Active stereo: {a['variant']}, {a['spp']} spp, IR {a['ir_width']} px wide, Dr.Jit "
        f"threads {a['drjit_threads']}, OpenCV threads {a['cv2_threads']}; median over "
        f"{phys['frames']} views (the process's first view left out); of which IR-pair render "
        f"{a['render_s_median']:.2f} s. First view {a['first_view_s']:.2f} s (Dr.Jit compiles "
        "its kernels there unless its on-disk kernel cache has them from an earlier run); "
        f"simulator construction per scene "
        f"{', '.join(f'{s:.2f}' for s in a['construct_s'])} s (Mitsuba import "
        f"{a['import_mitsuba_s']:.2f} s apart); CPU-time ratio physical / parametric "
        f"{phys['cpu_s_median'] / par['cpu_s_median']:.0f}.",
        f"Hole fraction: of the pixels with ray-cast truth depth > 0 "
        f"({result['views_info']['truth_coverage']:.3f} of the image), those reported as 0; "
        "the first view of each model included.",
    ]
    if par["fps_median"] < GOAL_FPS:
        lines += [
            "",
            f"cProfile of the parametric model (default config, "
            f"{result['parametric']['profile_frames']} frames, CPU-time clock), top functions "
            "by own time",
            "",
            "| function | calls/frame | own ms/frame | cumulative ms/frame |",
            "|---|---:|---:|---:|",
        ]
        for p in result["parametric"]["profile_top"][:10]:
            lines.append(
                f"| `{p['function']}` | {p['calls_per_frame']:.0f} "
                f"| {p['tottime_ms_per_frame']:.2f} | {p['cumtime_ms_per_frame']:.2f} |"
            )
    return "\n".join(lines) + "\n"
