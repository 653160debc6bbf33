"""TSDF fusion benchmark: speed at 640x360, fused-GT fidelity on real-like captures, 7-Scenes.

    .venv/bin/python bench/fusion.py [--scenes 3] [--out bench/results]

Runs, in one command on this machine (``realdata.fusion``, Open3D on the CPU):

1. Speed: the 4 views of demo scene 0 at 640x360, true depth (ray-cast, no Blender), fused at
   4 mm and at 2 mm voxels. Seconds per integrated view (image upload, block allocation and
   ``integrate``), of the mesh extraction (marching cubes and the ray-casting scene), and per
   ray-cast view (``render_view``: ray cast of the mesh and the voxel-weight look-up).
2. Fidelity on "real-like" captures: ``--scenes`` demo scenes (configs/synth/demo.yaml at
   640x360), truth from ``synth.ir_render.raycast_passes``, the measured depth from the
   parametric artifact model (``synth.artifacts.parametric.degrade``, ``ParametricConfig()``).
   The measured depth of each scene's 4 views is fused, re-projected into every view and
   compared with the truth: MAE and RMSE where both have depth, hole rate where the truth has
   depth (pooled over the views). The measured input is scored the same way.
3. 7-Scenes (Kinect v1, ``/work/shared/realdata-samples/tsdf-fusion-7scenes``, the demo data
   of Zeng's tsdf-fusion-python): its 6 frames fused; per frame, the median absolute
   difference between the re-projected surface and that frame's depth where both are valid.
   Skipped with a message when the folder is absent.

Writes ``fusion.json`` and ``fusion.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from realdata.camera import Intrinsics  # noqa: E402
from realdata.config import load_config  # noqa: E402
from realdata.fusion import FusionConfig, depth_errors, fuse_views, render_view  # noqa: E402
from synth.artifacts import GeometryPasses  # noqa: E402
from synth.artifacts.models import sensor_view  # noqa: E402
from synth.artifacts.parametric import ParametricConfig, degrade  # noqa: E402
from synth.ir_render import raycast_passes  # noqa: E402
from synth.render import SynthConfig, artifact_rng, surface_maps  # noqa: E402
from synth.sampler import sample_scene  # noqa: E402

SEVEN_SCENES = Path("/work/shared/realdata-samples/tsdf-fusion-7scenes")


def real_like_scene(cfg: SynthConfig, seed: int, index: int) -> list[dict]:
    """Truth and measured depth of each view of demo scene ``index``: a list of dicts with
    ``truth``, ``measured`` (H, W) float32 m, ``intr``, ``T`` (4, 4) camera-to-world."""
    spec = sample_scene(cfg.scene, seed, index)
    views = []
    for vi, view in enumerate(spec.views):
        T = np.asarray(view.T_world_cam, np.float64)
        depth, normals, instance = raycast_passes(spec, T, view.intrinsics)
        _, metallic, rough = surface_maps(spec, instance, depth)
        passes = GeometryPasses(depth, normals, instance, metallic, rough)
        measured = degrade(
            passes, sensor_view(spec, vi), ParametricConfig(), artifact_rng(seed, index, vi)
        )
        views.append({"truth": depth, "measured": measured, "intr": view.intrinsics, "T": T})
    return views


def speed(views: list[dict], voxel_m: float) -> dict:
    """Seconds per integrated and per ray-cast view of the true depth at ``voxel_m``."""
    cfg = FusionConfig(voxel_m=voxel_m)
    fused = fuse_views([(v["truth"], None, v["intr"], v["T"]) for v in views], cfg)
    render_s, errors = [], []
    for v in views:
        t0 = time.perf_counter()
        depth, _ = render_view(fused, v["intr"], v["T"])
        render_s.append(time.perf_counter() - t0)
        errors.append((depth, v["truth"]))
    err = depth_errors(*(np.concatenate([e[i].ravel() for e in errors]) for i in (0, 1)))
    return {
        "voxel_m": voxel_m,
        "views": len(views),
        "blocks": int(fused.vbg.hashmap().size()),
        "triangles": fused.triangles,
        "integrate_s_per_view": fused.seconds["integrate"] / len(views),
        "extract_s": fused.seconds["extract"],
        "render_s_per_view": float(np.mean(render_s)),
        "exact_input_mae_m": err["mae_m"],
        "exact_input_hole_rate": err["hole_rate"],
    }


def fidelity(scenes: list[list[dict]], cfg: FusionConfig) -> dict:
    """Fused GT and measured input against the truth, per scene and pooled."""
    per_scene, pooled = [], {"fused": [], "measured": [], "truth": []}
    for k, views in enumerate(scenes):
        fused = fuse_views([(v["measured"], None, v["intr"], v["T"]) for v in views], cfg)
        gts = [render_view(fused, v["intr"], v["T"])[0] for v in views]
        f = np.concatenate([g.ravel() for g in gts])
        m = np.concatenate([v["measured"].ravel() for v in views])
        t = np.concatenate([v["truth"].ravel() for v in views])
        pooled["fused"].append(f)
        pooled["measured"].append(m)
        pooled["truth"].append(t)
        per_scene.append(
            {
                "scene": k,
                "fused_vs_true": depth_errors(f, t),
                "measured_vs_true": depth_errors(m, t),
            }
        )
    f, m, t = (np.concatenate(pooled[k]) for k in ("fused", "measured", "truth"))
    both = (f > 0) & (t > 0)
    return {
        "config": dataclasses.asdict(cfg),
        "fused_vs_true": depth_errors(f, t),
        "measured_vs_true": depth_errors(m, t),
        "fused_abs_err_p50_m": float(np.median(np.abs(f[both] - t[both]))),
        "fused_abs_err_p95_m": float(np.percentile(np.abs(f[both] - t[both]), 95)),
        "fused_frac_err_over_10mm": float(np.mean(np.abs(f[both] - t[both]) > 0.01)),
        "per_scene": per_scene,
    }


def seven_scenes(folder: Path, voxel_m: float) -> dict:
    """Fuse the 7-Scenes frames at ``voxel_m``; per frame, the median |fused - input| (m)."""
    K = np.loadtxt(folder / "camera-intrinsics.txt")
    frames = sorted(p.name.split(".")[0] for p in folder.glob("frame-*.depth.png"))
    views = []
    for name in frames:
        units = cv2.imread(str(folder / f"{name}.depth.png"), cv2.IMREAD_UNCHANGED)
        depth = np.where(units == 65535, 0, units).astype(np.float32) / 1000.0  # mm -> m
        h, w = depth.shape
        intr = Intrinsics(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], width=w, height=h)
        T = np.loadtxt(folder / f"{name}.pose.txt")  # camera-to-world
        views.append((depth, None, intr, T))
    cfg = FusionConfig(voxel_m=voxel_m, depth_max_m=4.0)
    fused = fuse_views(views, cfg)
    rows = []
    for name, (depth, _, intr, T) in zip(frames, views, strict=True):
        gt, conf = render_view(fused, intr, T)
        both = (gt > 0) & (depth > 0)
        rows.append(
            {
                "frame": name,
                "median_abs_diff_m": float(np.median(np.abs(gt[both] - depth[both]))),
                "mean_signed_diff_m": float(np.mean(gt[both] - depth[both])),
                "valid_input": float((depth > 0).mean()),
                "valid_fused": float((gt > 0).mean()),
                "median_confidence": float(np.median(conf[gt > 0])),
            }
        )
    return {
        "voxel_m": voxel_m,
        "truncation_m": cfg.sdf_trunc_m,
        "depth_max_m": cfg.depth_max_m,
        "blocks": int(fused.vbg.hashmap().size()),
        "integrate_s_per_view": fused.seconds["integrate"] / len(views),
        "frames": rows,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "synth" / "demo.yaml")
    ap.add_argument("--seven-scenes", type=Path, default=SEVEN_SCENES)
    args = ap.parse_args()
    load_start = os.getloadavg()
    cfg = load_config(SynthConfig, args.config, ["scene.rig.width=640", "scene.rig.height=360"])

    t0 = time.perf_counter()
    scenes = [real_like_scene(cfg, args.seed, k) for k in range(args.scenes)]
    make_s = time.perf_counter() - t0
    speeds = [speed(scenes[0], v) for v in (0.004, 0.002)]
    fid = {
        "4mm": fidelity(scenes, FusionConfig(voxel_m=0.004)),
        "4mm_min2views": fidelity(scenes, FusionConfig(voxel_m=0.004, min_views_for_surface=2)),
        "2mm": fidelity(scenes, FusionConfig(voxel_m=0.002)),
    }
    seven = None
    if args.seven_scenes.is_dir():
        seven = [seven_scenes(args.seven_scenes, v) for v in (0.02, 0.005)]
    else:
        print(f"7-Scenes check skipped: {args.seven_scenes} is absent", file=sys.stderr)

    result = {
        "machine": "2-core CPU, no GPU, shared with other jobs (the project's development machine)",
        "load_avg_start": load_start,
        "load_avg_end": os.getloadavg(),
        "resolution": [640, 360],
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "make_real_like_s": make_s,
        "speed": speeds,
        "fidelity": fid,
        "seven_scenes": seven,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "fusion.json").write_text(json.dumps(result, indent=1))
    md = markdown(result, args.scenes)
    (args.out / "fusion.md").write_text(md)
    print(md)
    return 0


def _mm(x: float) -> str:
    return f"{x * 1e3:.2f}"


def markdown(r: dict, n_scenes: int) -> str:
    lines = [
        "TSDF fusion (`realdata.fusion`, Open3D 0.20 VoxelBlockGrid + RaycastingScene of the "
        f"mesh, CPU); {r['machine']}; load average at start {r['load_avg_start']}, end "
        f"{r['load_avg_end']}; peak RSS {r['peak_rss_mib']:.0f} MiB.",
        "",
        "Speed, 4 views of demo scene 0 at 640x360 (true depth):",
        "",
        "| voxel | blocks | triangles | s / integrated view | s mesh extraction "
        "| s / ray-cast view | MAE vs exact input | holes |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in r["speed"]:
        lines.append(
            f"| {s['voxel_m'] * 1e3:.0f} mm | {s['blocks']} | {s['triangles']} "
            f"| {s['integrate_s_per_view']:.3f} | {s['extract_s']:.3f} "
            f"| {s['render_s_per_view']:.3f} | {_mm(s['exact_input_mae_m'])} mm "
            f"| {s['exact_input_hole_rate']:.3f} |"
        )
    lines += [
        "",
        f"Fidelity on real-like captures ({n_scenes} demo scenes x 4 views, 640x360, parametric "
        "artifact model): errors in mm where both depths are valid, holes = fraction of "
        "true-depth pixels without depth; goal fused MAE <= 2 mm.",
        "",
        "| depth | MAE mm | RMSE mm | median mm | p95 mm | > 10 mm | holes |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    first = next(iter(r["fidelity"].values()))
    m = first["measured_vs_true"]
    lines.append(
        f"| measured input | {_mm(m['mae_m'])} | {_mm(m['rmse_m'])} | | | | {m['hole_rate']:.3f} |"
    )
    for name, f in r["fidelity"].items():
        e = f["fused_vs_true"]
        lines.append(
            f"| fused GT, {name} | {_mm(e['mae_m'])} | {_mm(e['rmse_m'])} "
            f"| {_mm(f['fused_abs_err_p50_m'])} | {_mm(f['fused_abs_err_p95_m'])} "
            f"| {f['fused_frac_err_over_10mm']:.4f} | {e['hole_rate']:.3f} |"
        )
    if r["seven_scenes"] is None:
        lines += ["", "7-Scenes check skipped: the sample folder is absent."]
    else:
        lines += [
            "",
            "7-Scenes (Kinect v1, 640x480, 6 frames fused, depth_max 4 m): median |re-projected "
            "surface - frame depth| where both are valid, mm (mean signed difference in "
            "brackets), and the fraction of pixels with fused depth.",
            "",
            "| frame | "
            + " | ".join(f"{s['voxel_m'] * 1e3:.0f} mm voxels" for s in r["seven_scenes"])
            + " |",
            "|---|" + "---:|" * len(r["seven_scenes"]),
        ]
        for i, row in enumerate(r["seven_scenes"][0]["frames"]):
            cells = []
            for s in r["seven_scenes"]:
                f = s["frames"][i]
                cells.append(
                    f"{_mm(f['median_abs_diff_m'])} ({_mm(f['mean_signed_diff_m'])}), "
                    f"valid {f['valid_fused']:.2f}"
                )
            lines.append(f"| {row['frame']} | " + " | ".join(cells) + " |")
        lines.append(
            "| s / integrated view | "
            + " | ".join(f"{s['integrate_s_per_view']:.3f}" for s in r["seven_scenes"])
            + " |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
