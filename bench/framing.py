"""Framing benchmark: how much of each rendered view is parts, and what a scene costs.

    .venv/bin/python bench/framing.py [--config C --scenes N]... [--seed 0] [--out bench/results]

For each ``--config`` (default: ``configs/synth/pile.yaml`` with 8 scenes, then
``configs/synth/demo.yaml`` with 3 for comparison; ``--scenes`` pairs with ``--config`` in
order, one value applies to all), on this machine:

1. ``sample_scene`` of scenes ``0..N-1`` in this process, timed alone (drawing the parts and
   materials, placing them, ``drop_height`` for piles, views and lights).
2. ``render_batch`` of the same scenes with one worker process: Blender, the artifact model,
   PNG writing and the manifest (the worker samples each scene again).
3. Every frame read back with ``realdata.frames.load_frame``: the parts share is the fraction
   of valid ground-truth pixels (``depth_gt > 0``) with ``instance > 0``; the material share
   splits the part pixels by the ``material.png`` id. Also the share of part pixels nearer than
   the parametric model's ``min_depth_m`` (no measured depth there, as on a D415 held too
   close) and the heap height (highest point of any part above the table).

Writes ``framing.json`` (everything, per frame) and ``framing.md`` (tables) under ``--out``,
with the CPU model and the load averages before and after (``--note`` says what else ran).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import cpu_model  # noqa: E402
from realdata.config import load_config, to_dict  # noqa: E402
from realdata.frames import load_frame, read_manifest  # noqa: E402
from synth.materials import MATERIAL_PRESETS, TABLE_PRESETS  # noqa: E402
from synth.parts import build_mesh  # noqa: E402
from synth.render import SynthConfig, render_batch  # noqa: E402
from synth.sampler import sample_scene  # noqa: E402

TARGET_SHARE = 0.3
"""The share of valid pixels that parts should cover, on average and in most frames."""
MATERIAL_NAMES = {p.material_id: name for name, p in {**MATERIAL_PRESETS, **TABLE_PRESETS}.items()}


def heap_height_m(spec) -> float:
    """Highest point of any part above the table (z = 0), metres."""
    top = 0.0
    for obj in spec.objects:
        mesh = build_mesh(obj.mesh).copy()
        mesh.apply_transform(np.asarray(obj.T_world_obj))
        top = max(top, float(mesh.bounds[1, 2]))
    return top


def frame_stats(root: Path, min_depth_m: float) -> tuple[list[dict], dict[str, int]]:
    """Per-frame parts share, and part pixels per material name, of the dataset at ``root``."""
    frames, per_material = [], {}
    for rec in read_manifest(root):
        f = load_frame(root, rec, extras=("instance", "material"))
        valid = f.depth_gt > 0
        parts = valid & (f.extras["instance"] > 0)
        ids, counts = np.unique(f.extras["material"][parts], return_counts=True)
        for i, c in zip(ids, counts, strict=True):
            name = MATERIAL_NAMES.get(int(i), f"id_{int(i)}")
            per_material[name] = per_material.get(name, 0) + int(c)
        near = parts & (f.depth_gt < min_depth_m)
        frames.append(
            {
                "frame": rec.id,
                "valid_px": int(valid.sum()),
                "parts_px": int(parts.sum()),
                "parts_share": float(parts.sum() / max(valid.sum(), 1)),
                "parts_nearer_than_min_depth": float(near.sum() / max(parts.sum(), 1)),
            }
        )
    return frames, per_material


def bench_config(path: Path, scenes: int, seed: int, data: Path) -> dict:
    """Sample, render and measure ``scenes`` scenes of the config at ``path`` into ``data``."""
    cfg = load_config(SynthConfig, path)
    sample_s, n_parts, heights = [], [], []
    for k in range(scenes):
        t0 = time.perf_counter()
        spec = sample_scene(cfg.scene, seed, k)
        sample_s.append(time.perf_counter() - t0)
        n_parts.append(len(spec.objects))
        heights.append(heap_height_m(spec))
    t0 = time.perf_counter()
    summary = render_batch(cfg, data, scenes=scenes, seed=seed, workers=1)
    batch_s = time.perf_counter() - t0
    if summary["failed"]:
        raise SystemExit(f"{path}: render failed: {summary['failed']}")
    frames, per_material = frame_stats(data, cfg.artifacts.parametric.min_depth_m)
    shares = np.array([f["parts_share"] for f in frames])
    part_px = sum(per_material.values())
    return {
        "config": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path),
        "scenes": scenes,
        "views_per_scene": cfg.scene.rig.views,
        "resolution": [cfg.scene.rig.width, cfg.scene.rig.height],
        "samples": cfg.render.samples,
        "parts_per_scene": n_parts,
        "heap_height_m": heights,
        "parts_share": {
            "mean": float(shares.mean()),
            "min": float(shares.min()),
            "max": float(shares.max()),
            "median": float(np.median(shares)),
            "frames_at_target": float((shares >= TARGET_SHARE).mean()),
        },
        "parts_px_per_frame_mean": float(np.mean([f["parts_px"] for f in frames])),
        "valid_px_per_frame_mean": float(np.mean([f["valid_px"] for f in frames])),
        "parts_nearer_than_min_depth": float(
            sum(f["parts_nearer_than_min_depth"] * f["parts_px"] for f in frames) / max(part_px, 1)
        ),
        "material_share_of_part_px": {
            k: v / max(part_px, 1) for k, v in sorted(per_material.items(), key=lambda kv: -kv[1])
        },
        "sample_s_per_scene": {"mean": float(np.mean(sample_s)), "max": float(np.max(sample_s))},
        "render_batch_s_per_scene": batch_s / scenes,
        "render_s_per_scene_excl_sampling": batch_s / scenes - float(np.mean(sample_s)),
        "frames": frames,
        "resolved_config": to_dict(cfg),
    }


def markdown(result: dict) -> str:
    rows = result["configs"]
    head = "| | " + " | ".join(f"`{r['config']}`" for r in rows) + " |"
    lines = [
        f"Framing benchmark, seed {result['seed']}: {result['cpu']} ({result['cpu_count']} "
        f"cores), load average {result['loadavg_before'][0]:.1f} before, "
        f"{result['loadavg_after'][0]:.1f} after. {result['note']}".rstrip(),
        "",
        head,
        "|---" * (len(rows) + 1) + "|",
    ]

    def row(label, fmt):
        lines.append(f"| {label} | " + " | ".join(fmt(r) for r in rows) + " |")

    row("scenes x views", lambda r: f"{r['scenes']} x {r['views_per_scene']}")
    row(
        "resolution, samples",
        lambda r: f"{r['resolution'][0]}x{r['resolution'][1]}, {r['samples']} spp",
    )
    row(
        "parts per scene (min-max)",
        lambda r: f"{min(r['parts_per_scene'])}-{max(r['parts_per_scene'])}",
    )
    row(
        "heap height, m (min-max)",
        lambda r: f"{min(r['heap_height_m']):.2f}-{max(r['heap_height_m']):.2f}",
    )
    row("**parts share of valid px, mean**", lambda r: f"**{r['parts_share']['mean']:.3f}**")
    row(
        "parts share min / median / max",
        lambda r: (
            f"{r['parts_share']['min']:.3f} / "
            f"{r['parts_share']['median']:.3f} / {r['parts_share']['max']:.3f}"
        ),
    )
    row(
        f"frames with parts share >= {TARGET_SHARE:.0%}",
        lambda r: f"{r['parts_share']['frames_at_target']:.0%}",
    )
    row(
        "part px / valid px per frame (mean)",
        lambda r: f"{r['parts_px_per_frame_mean']:.0f} / {r['valid_px_per_frame_mean']:.0f}",
    )
    row(
        "part px nearer than min_depth_m (no raw depth)",
        lambda r: f"{r['parts_nearer_than_min_depth']:.1%}",
    )
    row(
        "sampling s/scene (mean, max)",
        lambda r: f"{r['sample_s_per_scene']['mean']:.1f}, {r['sample_s_per_scene']['max']:.1f}",
    )
    row(
        "`render_batch` s/scene (1 worker, incl. sampling)",
        lambda r: f"{r['render_batch_s_per_scene']:.1f}",
    )
    row(
        "rendering s/scene (batch - sampling)",
        lambda r: f"{r['render_s_per_scene_excl_sampling']:.1f}",
    )
    lines += ["", "Share of part pixels by material:", ""]
    for r in rows:
        mats = ", ".join(f"{k} {v:.1%}" for k, v in r["material_share_of_part_px"].items())
        lines.append(f"- `{r['config']}`: {mats}")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, action="append", help="repeatable")
    ap.add_argument("--scenes", type=int, action="append", help="one, or one per --config")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--data", type=Path, help="keep the rendered datasets here (default: none)")
    ap.add_argument("--note", default="", help="what else ran on the machine, for the report")
    args = ap.parse_args()
    configs = args.config or [ROOT / "configs/synth/pile.yaml", ROOT / "configs/synth/demo.yaml"]
    scenes = args.scenes or ([8, 3] if not args.config else [8])
    if len(scenes) == 1:
        scenes = scenes * len(configs)
    if len(scenes) != len(configs):
        ap.error(f"{len(scenes)} --scenes for {len(configs)} --config: give one or one each")
    configs = [c.resolve() for c in configs]
    result = {
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "seed": args.seed,
        "workers": 1,
        "note": args.note,
        "loadavg_before": list(os.getloadavg()),
    }
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (path, n) in enumerate(zip(configs, scenes, strict=True)):
            data = (args.data or Path(tmp)) / f"{i}_{path.stem}"
            if data.exists():  # render_batch would resume into it and time nothing
                raise SystemExit(f"{data} exists: give --data a new folder")
            rows.append(bench_config(path, n, args.seed, data))
            print(f"{path.name}: parts share {rows[-1]['parts_share']}", file=sys.stderr)
    result["loadavg_after"] = list(os.getloadavg())
    result["configs"] = rows
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "framing.json").write_text(json.dumps(result, indent=1))
    md = markdown(result)
    (args.out / "framing.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
