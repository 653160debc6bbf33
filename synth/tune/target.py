"""The target a tune fits: frames of a dataset (simulated or real) with the geometry passes the
parametric model needs, and their artifact statistics against the simulated ones."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from realdata.camera import CameraInfo
from realdata.config import ConfigError
from realdata.frames import (
    Frame,
    FrameError,
    FrameRecord,
    load_frame,
    read_manifest,
    report_broken_frame,
)
from synth.artifact_stats import (
    ArtifactStats,
    FrameBins,
    StatsConfig,
    frame_bins,
    normals_from_depth,
)
from synth.artifacts import GeometryPasses, SensorView
from synth.artifacts.parametric import ParametricConfig, degrade
from synth.scenes import SceneSpec, SensorSpec
from synth.tune.config import TuneConfig


@dataclass(frozen=True)
class TargetFrame:
    """A target frame ready for the model: its geometry, sensor, measurement and bins."""

    id: str
    passes: GeometryPasses
    sensor: SensorView
    measured: np.ndarray
    bins: FrameBins


def _scene(root: Path, scene: str) -> SceneSpec | None:
    path = root / "scenes" / scene / "scene.json"
    if not path.exists():
        return None
    try:
        return SceneSpec.from_json(path.read_text(), str(path))
    except (ConfigError, ValueError, KeyError, TypeError):
        return None  # a capture description, not a SceneSpec


def _sensor_from_camera(camera: CameraInfo) -> SensorView:
    s = camera.sensor
    baseline = float(s.get("baseline_m", SensorSpec().baseline_m))  # the D415 default
    ir_left = (0.0, 0.0, 0.0)
    if "T_world_ir_left" in s:
        T = np.linalg.inv(camera.T_world_cam) @ np.asarray(s["T_world_ir_left"])
        ir_left = tuple(float(x) for x in T[:3, 3])
    projector = (ir_left[0] + baseline / 2, ir_left[1], ir_left[2])
    return SensorView(camera.intrinsics, baseline, projector, (), ir_left)


def target_frame(
    root: Path, rec: FrameRecord, f: Frame, cfg: TuneConfig, spec: SceneSpec | None
) -> TargetFrame:
    """A loaded frame (with whichever of its normals, instance and material passes exist) and
    its scene's SceneSpec (None for a capture) as a :class:`TargetFrame`."""
    from synth.artifacts.models import sensor_view
    from synth.render import surface_maps

    intr = f.camera.intrinsics
    truth = f.depth_gt.astype(np.float32)
    h, w = truth.shape
    normals = f.extras.get("normals")
    instance = f.extras.get("instance", np.zeros((h, w), np.uint16))
    material = f.extras.get("material")
    sensor = None
    legend = _materials_legend(root)
    if spec is not None and "instance" in f.extras:
        _, metallic, rough = surface_maps(spec, instance, truth)
        views = [v.name for v in spec.views]
        sensor = sensor_view(spec, views.index(rec.view)) if rec.view in views else None
    elif material is not None and legend:
        metallic = np.full((h, w), cfg.assume_metallic, np.float32)
        rough = np.full((h, w), cfg.assume_roughness, np.float32)
        for mid, props in legend.items():
            sel = material == mid
            metallic[sel] = props["metallic"]
            rough[sel] = props["roughness"]
    else:
        metallic = np.full((h, w), cfg.assume_metallic, np.float32)
        rough = np.full((h, w), cfg.assume_roughness, np.float32)
    if sensor is None:
        sensor = _sensor_from_camera(f.camera)
    n = normals if normals is not None else normals_from_depth(truth, intr)
    passes = GeometryPasses(truth, n.astype(np.float32), instance, metallic, rough)
    bins = frame_bins(truth, n, material, intr, cfg.stats)
    return TargetFrame(rec.id, passes, sensor, f.depth_raw.astype(np.float32), bins)


def _materials_legend(root: Path) -> dict[int, dict[str, float]]:
    """``root/materials.json`` of a real capture with material masks: ``{id: {"metallic",
    "roughness"}}`` (ids of its ``material`` images, 0 = unknown); {} without one."""
    path = root / "materials.json"
    if not path.is_file():
        return {}
    try:
        raw = json.loads(path.read_text())
        return {
            int(k): {"metallic": float(v["metallic"]), "roughness": float(v["roughness"])}
            for k, v in raw.items()
        }
    except (ValueError, KeyError, TypeError) as err:
        raise FrameError(
            path, f"must map material ids to {{metallic, roughness}} in [0, 1]: {err}"
        ) from err


def iter_target(root: str | Path, cfg: TuneConfig, recs: list[FrameRecord] | None = None):
    """(record, loaded frame, TargetFrame) of each frame of ``recs`` (default: the manifest),
    each file read once and each scene.json parsed once; broken frames are reported on stderr
    and skipped."""
    root = Path(root)
    scenes: dict[str, SceneSpec | None] = {}
    for rec in read_manifest(root) if recs is None else recs:
        extras = [n for n in ("normals", "instance", "material") if n in rec.paths]
        try:
            f = load_frame(root, rec, extras)
        except FrameError as err:
            report_broken_frame(rec, err)
            continue
        if rec.scene not in scenes:
            scenes[rec.scene] = _scene(root, rec.scene)
        yield rec, f, target_frame(root, rec, f, cfg, scenes[rec.scene])


def load_target(root: str | Path, cfg: TuneConfig) -> list[TargetFrame]:
    """The target frames (broken ones reported on stderr and skipped)."""
    root = Path(root)
    recs = [r for r in read_manifest(root) if not cfg.split or r.split == cfg.split]
    if cfg.max_frames and len(recs) > cfg.max_frames:
        pick = np.linspace(0, len(recs) - 1, cfg.max_frames).round().astype(int)
        recs = [recs[i] for i in pick]
    frames = [t for _, _, t in iter_target(root, cfg, recs)]
    if not frames:
        raise FrameError(root / "frames.jsonl", "no usable target frames")
    return frames


def target_summary(frames: list[TargetFrame], cfg: StatsConfig) -> dict:
    st = ArtifactStats(cfg)
    for f in frames:
        st.add(f.measured, f.bins)
    return st.summary()


def simulated_summary(
    frames: list[TargetFrame], pcfg: ParametricConfig, cfg: StatsConfig, seed: int
) -> dict:
    """Statistics of the model with ``pcfg`` on the target's geometry (fixed generators)."""
    st = ArtifactStats(cfg)
    for i, f in enumerate(frames):
        rng = np.random.default_rng(np.random.SeedSequence([seed, i]))
        st.add(degrade(f.passes, f.sensor, pcfg, rng), f.bins)
    return st.summary()
