"""Fusing a frame-format dataset scene by scene into one with fused ``depth_gt``, and
``realdata fuse``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from realdata.camera import CameraInfo
from realdata.config import ConfigError, load_config, to_dict
from realdata.frames import (
    OPTIONAL_IMAGES,
    SYNTHETIC_DEPTH_SCALE,
    DatasetWriter,
    FrameError,
    FrameRecord,
    atomic_write_bytes,
    load_frame,
    max_depth_m,
    read_dataset_meta,
    read_manifest,
    write_frame_files,
)
from realdata.fusion.tsdf import (
    REMADE_IMAGES,
    FusionConfig,
    FusionError,
    fuse_views,
    render_view,
    save_mesh,
)


def depth_errors(pred: np.ndarray, true: np.ndarray) -> dict[str, float | int | None]:
    """Error of a depth against the truth, pooled over pixels, metres.

    Args:
        pred, true: same-shape float depth in metres, 0 = invalid.

    Returns:
        ``mae_m``, ``rmse_m``: over pixels where both are valid (None when there are none);
        ``hole_rate``: fraction of true-valid pixels where ``pred`` is 0 (None without any);
        ``valid_true_px``,
        ``both_px``: the pixel counts.
    """
    true_ok = true > 0
    both = true_ok & (pred > 0)
    err = (pred[both].astype(np.float64) - true[both]).ravel()
    n_true, n_both = int(true_ok.sum()), int(both.sum())
    return {
        "mae_m": float(np.abs(err).mean()) if n_both else None,
        "rmse_m": float(np.sqrt((err**2).mean())) if n_both else None,
        "hole_rate": 1.0 - n_both / n_true if n_true else None,
        "valid_true_px": n_true,
        "both_px": n_both,
    }


def _fits(depths: Sequence[np.ndarray], scale: float) -> bool:
    return all(float(d.max(initial=0.0)) <= max_depth_m(scale) for d in depths)


def _fuse_scene(
    src: Path, out: Path, scene: str, recs: list[FrameRecord], cfg: FusionConfig
) -> tuple[list[FrameRecord], dict]:
    """Fuse one scene of ``src`` and write its frames, mesh and scene.json under ``out``."""
    frames = []
    for rec in recs:
        extras = [k for k in rec.paths if k in OPTIONAL_IMAGES]
        frames.append(load_frame(src, rec, extras))
    views = [(f.depth_raw, f.rgb, f.camera.intrinsics, f.camera.T_world_cam) for f in frames]
    fused = fuse_views(views, cfg)
    t0 = time.perf_counter()
    rendered = [render_view(fused, f.camera.intrinsics, f.camera.T_world_cam) for f in frames]
    t_render = time.perf_counter() - t0

    records, trues, fused_all, raw_all = [], [], [], []
    for f, (depth_gt, confidence) in zip(frames, rendered, strict=True):
        if "depth_true" in f.extras:
            depth_true = f.extras["depth_true"]
        elif np.any(f.depth_gt > 0):
            depth_true = f.depth_gt
        else:
            depth_true = None
        extras = {k: v for k, v in f.extras.items() if k not in REMADE_IMAGES}
        extras["confidence"] = confidence
        if depth_true is not None:
            extras["depth_true"] = depth_true
            trues.append(depth_true)
            fused_all.append(depth_gt)
            raw_all.append(f.depth_raw)
        # Fused ground truth is stored at 0.1 mm (DESIGN.md) whenever the depths fit it.
        depths = [f.depth_raw, depth_gt] + ([depth_true] if depth_true is not None else [])
        scale = SYNTHETIC_DEPTH_SCALE
        if not _fits(depths, scale):
            scale = f.camera.depth_scale
        sensor = dict(f.camera.sensor)
        sensor["depth_gt_source"] = "tsdf_fusion"
        sensor["fusion"] = {"voxel_m": cfg.voxel_m, "views": len(frames)}
        camera = CameraInfo(
            intrinsics=f.camera.intrinsics,
            T_world_cam=f.camera.T_world_cam,
            depth_scale=scale,
            sensor=sensor,
        )
        records.append(
            write_frame_files(
                out,
                scene=scene,
                view=f.record.view,
                split=f.record.split,
                domain=f.record.domain,
                rgb=f.rgb,
                depth_raw=f.depth_raw,
                depth_gt=depth_gt,
                camera=camera,
                extras=extras,
                labels=f.record.labels,
            )
        )
    save_mesh(fused, out / "scenes" / scene / "fused.ply")
    scene_json = src / "scenes" / scene / "scene.json"
    if scene_json.is_file():
        atomic_write_bytes(out / "scenes" / scene / "scene.json", scene_json.read_bytes())

    stats: dict[str, Any] = {
        "views": len(frames),
        "triangles": fused.triangles,
        "seconds_integrate": fused.seconds["integrate"],
        "seconds_extract": fused.seconds["extract"],
        "seconds_render": t_render,
        "valid_fused": float(np.mean([(d > 0).mean() for d, _ in rendered])),
    }
    if trues:
        flat = [np.concatenate([a.ravel() for a in arrs]) for arrs in (fused_all, raw_all, trues)]
        stats["fused_vs_true"] = depth_errors(flat[0], flat[2])
        stats["raw_vs_true"] = depth_errors(flat[1], flat[2])
    return records, stats


def fuse_dataset(src: str | Path, out: str | Path, cfg: FusionConfig | None = None) -> dict:
    """Fuse every scene of the frame-format dataset ``src`` into a new dataset ``out``.

    Each scene's views' ``depth_raw`` are fused with their ``camera.json`` poses; each frame of
    ``out`` has the source's rgb, depth_raw, camera (depth_scale 0.0001 m when every depth fits,
    else the source's; ``sensor`` notes the fusion), ``depth_gt`` = the fused re-projection,
    ``confidence`` = its observation weight, the source's other optional images, and
    ``depth_true`` = the source's ``depth_true`` or, failing that, its non-empty ``depth_gt``
    (the truth of synthetic "real-like" captures). ``scenes/<scene>/fused.ply`` holds the
    mesh; ``scene.json`` is copied. The dataset keeps the source's domain.

    Resumes: a scene whose frames are all in ``out``'s manifest is skipped. A scene whose
    fusion fails is reported on stderr, listed under ``failed`` and skipped (a rerun retries).

    Returns:
        Summary: ``scenes``, ``fused``, ``skipped``, ``failed`` (scene, error), ``frames_written``
        and ``per_scene`` statistics of the scenes fused now: views, triangles, seconds, and,
        where there is a truth, ``fused_vs_true`` and ``raw_vs_true`` (:func:`depth_errors`).

    Raises:
        FrameError: ``src`` is not a readable dataset, or ``out`` is ``src``.
    """
    src, out = Path(src), Path(out)
    cfg = cfg or FusionConfig()
    meta = read_dataset_meta(src)
    records = read_manifest(src)
    if out.resolve() == src.resolve():
        raise FrameError(out, "the output dataset must not be the source dataset")
    scenes: dict[str, list[FrameRecord]] = {}
    for rec in records:
        scenes.setdefault(rec.scene, []).append(rec)
    writer = DatasetWriter(
        out,
        name=f"{meta['name']}-fused",
        domain=meta["domain"],
        generator={
            "fused_from": str(src),
            "source_generator": meta.get("generator", {}),
            "fusion": to_dict(cfg),
        },
        licence=meta.get("licence", "unspecified"),
    )
    summary: dict[str, Any] = {
        "source": str(src),
        "out": str(out),
        "scenes": len(scenes),
        "fused": 0,
        "skipped": 0,
        "failed": [],
        "frames_written": 0,
        "per_scene": {},
    }
    for scene, recs in scenes.items():
        if all(writer.has(r.id) for r in recs):
            summary["skipped"] += 1
            continue
        try:
            new, stats = _fuse_scene(src, out, scene, recs, cfg)
        except (FrameError, FusionError, RuntimeError, ValueError, MemoryError) as err:
            print(f"realdata fuse: scene {scene} failed and was skipped: {err}", file=sys.stderr)
            summary["failed"].append({"scene": scene, "error": str(err)})
            continue
        writer.add(new)
        summary["fused"] += 1
        summary["frames_written"] += len(new)
        summary["per_scene"][scene] = stats
    return summary


def cmd_fuse(args: argparse.Namespace) -> int:
    """``realdata fuse``: print the summary JSON; 1 if a scene failed, 2 on a bad input."""
    try:
        cfg = load_config(FusionConfig, args.config, args.set)
        summary = fuse_dataset(args.src, args.out, cfg)
    except (FrameError, ConfigError) as err:
        print(f"realdata fuse: {err}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=1))
    if summary["failed"]:
        print(
            f"realdata fuse: {len(summary['failed'])} scene(s) failed and were skipped; "
            "a rerun retries them",
            file=sys.stderr,
        )
        return 1
    return 0


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``fuse SRC --out DST [--config YAML] [--set key=value ...]`` to ``sub``."""
    p = sub.add_parser(
        "fuse", help="TSDF-fuse each scene's views into a new dataset whose depth_gt is fused"
    )
    p.add_argument("src", type=Path, help="source dataset root (multi-view scenes)")
    p.add_argument("--out", type=Path, required=True, help="new dataset root (resumes)")
    p.add_argument("--config", type=Path, default=None, help="YAML preset of FusionConfig")
    p.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="config overrides, e.g. voxel_m=0.002",
    )
    p.set_defaults(func=cmd_fuse)
    return p
