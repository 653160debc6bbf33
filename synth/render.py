"""``synth render``: scene batches into the frame format, resumable, one scene per worker.

For each scene index ``k``: draw the SceneSpec from (config, seed, k), render its views in
Blender, degrade each view's true depth with the artifact model (generator from
``(seed, k, view)``), write the frames. Worker processes write a scene's files; the parent
alone appends to ``frames.jsonl``. A scene whose frames are all in the manifest is skipped,
so a killed batch resumes where it stopped; a scene that fails is reported (stderr and
``errors.jsonl``) and skipped, and the next run retries it.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import sys
import tempfile
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from realdata import __version__
from realdata.camera import CameraInfo
from realdata.config import to_dict, write_resolved
from realdata.frames import (
    SYNTHETIC_DEPTH_SCALE,
    DatasetWriter,
    FrameError,
    FrameRecord,
    read_dataset_meta,
    write_frame_files,
    write_scene_json,
)
from synth.artifacts import GeometryPasses, SensorView
from synth.artifacts.parametric import ParametricConfig, degrade
from synth.blender import BlenderConfig, ViewPasses, render_scene
from synth.sampler import SceneConfig, sample_scene
from synth.scenes import SceneSpec


@dataclass(frozen=True)
class ArtifactsConfig:
    """Which artifact model makes ``depth_raw``, and its parameters."""

    model: Literal["parametric"] = "parametric"
    """Artifact model name (the active-stereo simulator is a later addition)."""
    parametric: ParametricConfig = field(default_factory=ParametricConfig)


@dataclass(frozen=True)
class SynthConfig:
    """A synthetic batch: what scenes look like, how they are rendered and degraded."""

    name: str = "synthetic"
    """Dataset name written to ``dataset.json``."""
    scene: SceneConfig = field(default_factory=SceneConfig)
    render: BlenderConfig = field(default_factory=BlenderConfig)
    artifacts: ArtifactsConfig = field(default_factory=ArtifactsConfig)
    val_fraction: float = 0.2
    """Fraction of scenes in the ``val`` split, spread evenly over the indices."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.val_fraction <= 1.0:
            raise ValueError(f"val_fraction must be in [0, 1], got {self.val_fraction}")


def scene_split(index: int, val_fraction: float) -> str:
    """``val`` for an evenly spread ``val_fraction`` of scene indices, else ``train``."""
    return "val" if int((index + 1) * val_fraction) > int(index * val_fraction) else "train"


def material_maps(spec: SceneSpec, passes: ViewPasses) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(H, W) material id (uint16), metallic and roughness (float32) of each pixel."""
    h, w = passes.depth.shape
    mat_id = np.zeros((h, w), np.uint16)
    metallic = np.zeros((h, w), np.float32)
    rough = np.ones((h, w), np.float32)
    table = (passes.instance == 0) & (passes.depth > 0)
    for mask, m in [(table, spec.table.material)] + [
        (passes.instance == o.instance_id, o.material) for o in spec.objects
    ]:
        mat_id[mask], metallic[mask], rough[mask] = m.material_id, m.metallic, m.roughness
    return mat_id, metallic, rough


def sensor_view(spec: SceneSpec, view_index: int) -> SensorView:
    """The sensor of view ``view_index``: projector and lights in its camera frame."""
    view = spec.views[view_index]
    T_cam_world = np.linalg.inv(np.asarray(view.T_world_cam))
    lights = tuple(
        tuple(float(x) for x in (T_cam_world @ np.array([*light.position, 1.0]))[:3])
        for light in spec.lights
    )
    return SensorView(
        view.intrinsics, spec.sensor.baseline_m, spec.sensor.projector_offset_m, lights
    )


def artifact_rng(seed: int, index: int, view_index: int) -> np.random.Generator:
    """The artifact model's generator for one view: independent of the scene sampler's."""
    return np.random.default_rng(
        np.random.SeedSequence([int(seed), int(index), 1 + int(view_index)])
    )


def render_one_scene(cfg: SynthConfig, out: str | Path, seed: int, index: int) -> list[FrameRecord]:
    """Sample, render, degrade and write scene ``index``; returns its frame records."""
    spec = sample_scene(cfg.scene, seed, index)
    write_scene_json(out, spec.scene_id, spec.to_dict())
    split = scene_split(index, cfg.val_fraction)
    with tempfile.TemporaryDirectory(prefix=f"{spec.scene_id}-") as tmp:
        passes = render_scene(spec, cfg.render, Path(tmp))
    records = []
    for vi, view in enumerate(spec.views):
        p = passes[view.name]
        mat_id, metallic, rough = material_maps(spec, p)
        geo = GeometryPasses(p.depth, p.normals, p.instance, metallic, rough)
        depth_raw = degrade(
            geo, sensor_view(spec, vi), cfg.artifacts.parametric, artifact_rng(seed, index, vi)
        )
        camera = CameraInfo(
            intrinsics=view.intrinsics,
            T_world_cam=np.asarray(view.T_world_cam),
            depth_scale=SYNTHETIC_DEPTH_SCALE,
            sensor={
                "model": spec.sensor.model,
                "baseline_m": spec.sensor.baseline_m,
                "artifacts": cfg.artifacts.model,
            },
        )
        records.append(
            write_frame_files(
                out,
                scene=spec.scene_id,
                view=view.name,
                split=split,
                domain="synthetic",
                rgb=p.rgb,
                depth_raw=depth_raw,
                depth_gt=p.depth,
                camera=camera,
                extras={"normals": p.normals, "instance": p.instance, "material": mat_id},
            )
        )
    return records


def _job(cfg: SynthConfig, out: str, seed: int, index: int) -> tuple[int, list[FrameRecord], float]:
    t0 = time.perf_counter()
    return index, render_one_scene(cfg, out, seed, index), time.perf_counter() - t0


def render_batch(
    cfg: SynthConfig, out: str | Path, scenes: int, seed: int, workers: int = 1
) -> dict:
    """Render scenes ``0..scenes-1`` of the batch ``seed`` into the dataset ``out``.

    Args:
        workers: worker processes (each renders one scene at a time); 0 = this process.

    Returns:
        ``{"rendered", "skipped", "failed": [{index, error}], "frames", "seconds"}``.
    """
    out = Path(out)
    t0 = time.perf_counter()
    generator = {
        "package": "metaldepth",
        "version": __version__,
        "seed": seed,
        "config": to_dict(cfg),
    }
    meta_path = out / "dataset.json"
    if meta_path.exists():
        old = read_dataset_meta(out).get("generator", {})
        if (old.get("seed"), old.get("config")) != (seed, generator["config"]):
            raise FrameError(
                meta_path,
                "this dataset was made with another seed or config; resuming into it would mix "
                "batches: use the same --seed and --config, or a new --out",
            )
    writer = DatasetWriter(
        out, name=cfg.name, domain="synthetic", generator=generator, licence="CC0-1.0"
    )
    write_resolved(cfg, out / "config.yaml", {"package_version": __version__, "seed": seed})
    todo = []
    for k in range(scenes):
        ids = [f"scene_{k:06d}/view_{v:02d}" for v in range(cfg.scene.rig.views)]
        if not all(writer.has(i) for i in ids):
            todo.append(k)
    summary = {"rendered": 0, "skipped": scenes - len(todo), "failed": [], "frames": 0}
    errors_path = out / "errors.jsonl"

    def done(index: int, records: list[FrameRecord], seconds: float) -> None:
        writer.add(records)
        summary["rendered"] += 1
        summary["frames"] += len(records)
        print(f"scene {index:6d}: {len(records)} frames in {seconds:.1f} s", file=sys.stderr)

    def failed(index: int, err: BaseException) -> None:
        msg = "".join(traceback.format_exception_only(type(err), err)).strip()
        summary["failed"].append({"index": index, "error": msg})
        print(f"scene {index:6d}: FAILED, skipped: {msg}", file=sys.stderr)
        with open(errors_path, "a") as f:
            f.write(json.dumps({"scene": f"scene_{index:06d}", "seed": seed, "error": msg}) + "\n")

    if workers <= 0:
        for k in todo:
            try:
                done(*_job(cfg, str(out), seed, k))
            except Exception as err:  # a broken scene is reported and skipped
                failed(k, err)
    elif todo:
        per_worker = dataclasses.replace(
            cfg,
            render=dataclasses.replace(
                cfg.render, threads=cfg.render.threads or max(1, (os.cpu_count() or 1) // workers)
            ),
        )
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(_job, per_worker, str(out), seed, k): k for k in todo}
            for fut in as_completed(futures):
                try:
                    done(*fut.result())
                except Exception as err:
                    failed(futures[fut], err)
    summary["seconds"] = time.perf_counter() - t0
    return summary
