"""``synth render``: scene batches into the frame format, resumable, one scene per worker.

For each scene index ``k``: draw the SceneSpec from (config, seed, k), render its views in
Blender, make each view's ``depth_raw`` with the artifact model the config sets up
(:meth:`synth.artifacts.models.ArtifactsConfig.setup`; generator from ``(seed, k, view)``):
the parametric model degrades the true depth, the active-stereo simulator renders and
matches the IR pair; write the frames. Worker processes write a scene's files; the
parent alone appends to ``frames.jsonl``. A scene whose frames are all in the manifest is
skipped, so a killed batch resumes where it stopped. A scene that fails (an exception, a
crashed or hung Blender process) is retried once, then reported on stderr and in
``failures.jsonl`` and skipped; the batch completes, and the next run tries the failed
scenes again.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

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
    scene_labels,
    write_frame_files,
    write_scene_json,
)
from realdata.splits import even_split
from synth.artifacts import GeometryPasses
from synth.artifacts.models import ArtifactsConfig
from synth.blender import BlenderConfig, ViewPasses, render_scene
from synth.placement import part_choices
from synth.sampler import SceneConfig, sample_scene
from synth.scenes import SceneSpec
from synth.scheduler import InlineBackend, ProcessBackend, RayBackend, run_jobs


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


def material_maps(spec: SceneSpec, passes: ViewPasses) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(H, W) material id (uint16), metallic and roughness (float32) of each pixel."""
    return surface_maps(spec, passes.instance, passes.depth)


def surface_maps(
    spec: SceneSpec, instance: np.ndarray, depth: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(H, W) material id (uint16), metallic and roughness (float32) from the instance pass
    (0 = table where there is depth) and the scene's materials."""
    h, w = depth.shape
    mat_id = np.zeros((h, w), np.uint16)
    metallic = np.zeros((h, w), np.float32)
    rough = np.ones((h, w), np.float32)
    table = (instance == 0) & (depth > 0)
    for mask, m in [(table, spec.table.material)] + [
        (instance == o.instance_id, o.material) for o in spec.objects
    ]:
        mat_id[mask], metallic[mask], rough[mask] = m.material_id, m.metallic, m.roughness
    return mat_id, metallic, rough


def artifact_rng(seed: int, index: int, view_index: int) -> np.random.Generator:
    """The artifact model's generator for one view: independent of the scene sampler's."""
    return np.random.default_rng(
        np.random.SeedSequence([int(seed), int(index), 1 + int(view_index)])
    )


def render_one_scene(cfg: SynthConfig, out: str | Path, seed: int, index: int) -> list[FrameRecord]:
    """Sample, render, degrade and write scene ``index``; returns its frame records."""
    spec = sample_scene(cfg.scene, seed, index)
    desc = spec.to_dict()
    write_scene_json(out, spec.scene_id, desc)
    labels = scene_labels(desc)
    split = even_split(index, cfg.val_fraction)
    with tempfile.TemporaryDirectory(prefix=f"{spec.scene_id}-") as tmp:
        passes = render_scene(spec, cfg.render, Path(tmp))
    model = cfg.artifacts.setup(spec, camera=cfg.scene.sensor, threads=cfg.render.threads)
    records = []
    try:
        for vi, view in enumerate(spec.views):
            p = passes[view.name]
            mat_id, metallic, rough = material_maps(spec, p)
            extras = {"normals": p.normals, "instance": p.instance, "material": mat_id}
            T_world_cam = np.asarray(view.T_world_cam)
            sensor = {
                "model": spec.sensor.model,
                "baseline_m": spec.sensor.baseline_m,
                "artifacts": cfg.artifacts.model,
                # IR imagers (OpenCV axes, camera-to-world), as the depth stream's frames.
                "T_world_ir_left": (T_world_cam @ spec.sensor.T_cam_ir("left")).tolist(),
                "T_world_ir_right": (T_world_cam @ spec.sensor.T_cam_ir("right")).tolist(),
            }
            geo = GeometryPasses(p.depth, p.normals, p.instance, metallic, rough)
            measured = model.degrade(vi, geo, artifact_rng(seed, index, vi))
            depth_raw = measured.depth_raw
            extras.update(measured.extras)
            sensor.update(measured.sensor)
            camera = CameraInfo(
                intrinsics=view.intrinsics,
                T_world_cam=T_world_cam,
                depth_scale=SYNTHETIC_DEPTH_SCALE,
                sensor=sensor,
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
                    extras=extras,
                    labels=labels,
                )
            )
    finally:
        model.close()
    return records


def _scene_job(cfg: SynthConfig, out: str, seed: int, index: int) -> list[FrameRecord]:
    return render_one_scene(cfg, out, seed, index)


def parse_shard(text: str) -> tuple[int, int]:
    """``"i/N"`` -> (i, N) with 0 <= i < N: this shard renders the indices k with k % N == i."""
    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError as err:
        raise ValueError(f"--shard {text!r}: expected i/N, e.g. 0/4") from err
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(f"--shard {text!r}: need 0 <= i < N")
    return i, n


class Progress:
    """Scenes done, frames, frames/min and ETA on stderr: one line updated in place on a
    terminal, one line per scene otherwise."""

    def __init__(self, total: int, stream=None):
        self.total, self.stream = total, stream or sys.stderr
        self.done = self.frames = 0
        self.t0 = time.perf_counter()
        self.tty = self.stream.isatty()

    def update(self, scenes: int = 0, frames: int = 0, note: str = "") -> None:
        self.done += scenes
        self.frames += frames
        dt = time.perf_counter() - self.t0
        rate = self.frames / dt * 60 if dt > 0 else 0.0
        eta = dt / self.done * (self.total - self.done) if self.done else float("nan")
        width = 24
        filled = int(width * self.done / max(self.total, 1))
        line = (
            f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} scenes "
            f"{self.frames} frames {rate:.1f} frames/min ETA {_fmt_s(eta)}"
        )
        if note:
            line += f"  {note}"
        if self.tty:
            print("\r" + line, end="", file=self.stream, flush=True)
        else:
            print(line, file=self.stream, flush=True)

    def warn(self, text: str) -> None:
        print(("\n" if self.tty else "") + text, file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=self.stream)


def _fmt_s(s: float) -> str:
    if s != s:  # NaN
        return "--"
    m, sec = divmod(int(round(s)), 60)
    return f"{m}m{sec:02d}s" if m else f"{sec}s"


def render_batch(
    cfg: SynthConfig,
    out: str | Path,
    scenes: int,
    seed: int,
    workers: int = 1,
    shard: tuple[int, int] = (0, 1),
    ray_address: str | None = None,
    timeout_s: float = 1800.0,
    retries: int = 1,
) -> dict:
    """Render the scenes ``k < scenes`` with ``k % N == i`` (shard ``i/N``) into ``out``.

    Args:
        workers: worker processes, each rendering one scene at a time; 0 = this process (no
            time limit); with ``ray_address``, the number of concurrent Ray tasks.
        shard: (i, N); shards may write to the same ``out`` at the same time.
        ray_address: ``"auto"`` (a local Ray cluster) or a cluster address; None = no Ray.
        timeout_s: time limit of one scene, seconds.
        retries: how often a failed scene (exception, crash, time-out) is tried again before
            it is recorded in ``failures.jsonl`` and skipped.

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
    if scenes > 0 and not part_choices(cfg.scene.parts):
        folder = cfg.scene.parts.cad_folder
        raise ValueError(
            "no part to place: scene.parts.families is empty and "
            + (
                f"the CAD folder {folder} has no usable file (reasons above)"
                if folder
                else "no scene.parts.cad_folder is set"
            )
        )
    writer = DatasetWriter(
        out, name=cfg.name, domain="synthetic", generator=generator, licence="CC0-1.0"
    )
    write_resolved(cfg, out / "config.yaml", {"package_version": __version__, "seed": seed})
    shard_i, shard_n = shard
    indices = [k for k in range(scenes) if k % shard_n == shard_i]
    todo = [
        k
        for k in indices
        if not all(writer.has(f"scene_{k:06d}/view_{v:02d}") for v in range(cfg.scene.rig.views))
    ]
    summary = {"rendered": 0, "skipped": len(indices) - len(todo), "failed": [], "frames": 0}
    failures_path = out / "failures.jsonl"
    progress = Progress(len(todo))
    threads = cfg.render.threads or max(1, (os.cpu_count() or 1) // max(workers, 1))
    per_worker = dataclasses.replace(cfg, render=dataclasses.replace(cfg.render, threads=threads))
    job = functools.partial(_scene_job, per_worker, str(out), seed)
    if ray_address is not None:
        backend = RayBackend(job, ray_address, max(workers, 1), threads, timeout_s)
    elif workers <= 0:
        backend = InlineBackend(functools.partial(_scene_job, cfg, str(out), seed))
    else:
        backend = ProcessBackend(job, min(workers, max(len(todo), 1)), timeout_s)
    for res in run_jobs(backend, todo, retries=retries):
        name = f"scene_{res.index:06d}"
        if res.ok:
            writer.add(res.value)
            summary["rendered"] += 1
            summary["frames"] += len(res.value)
            progress.update(1, len(res.value), f"{name} {res.seconds:.1f} s")
        elif res.attempt <= retries:
            progress.warn(f"{name}: attempt {res.attempt} failed, retrying: {res.error}")
        else:
            summary["failed"].append({"index": res.index, "error": res.error})
            progress.warn(f"{name}: FAILED after {res.attempt} attempts, skipped: {res.error}")
            progress.update(1, 0)
            record = {"scene": name, "seed": seed, "attempts": res.attempt, "error": res.error}
            with open(failures_path, "a") as f:
                f.write(json.dumps(record) + "\n")
    progress.close()
    summary["seconds"] = time.perf_counter() - t0
    return summary
