"""``synth tune``: fit the parametric artifact model to a target's (measured, truth) pairs.

The target is any dataset in the frame format whose ``depth_raw`` is what a camera (or the
physically based simulator) measured and ``depth_gt`` the truth: the user's own captures with
fused ground truth, or an ``active_stereo`` batch. For each target frame the model degrades
the truth with the frame's own geometry (normals, instance and material passes where the
frame has them; the scene's materials, lights and sensor from ``scene.json`` where there is
one), and the statistics of :mod:`synth.artifact_stats` of the result are compared with the
target's. SciPy's differential evolution (seeded) minimises their distance over the chosen
parameters within their bounds. Each frame's generator is the same in every evaluation
(common random numbers), so the objective is a deterministic function of the parameters.

Frames without material information are treated as ``assume_metallic`` /
``assume_roughness`` everywhere; without normals, normals come from the truth's gradients.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy.optimize import differential_evolution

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
    FAMILIES,
    ArtifactStats,
    FrameBins,
    StatsConfig,
    distance,
    frame_bins,
    normals_from_depth,
)
from synth.artifacts import GeometryPasses, SensorView
from synth.artifacts.parametric import ParametricConfig, degrade
from synth.scenes import SceneSpec, SensorSpec

TUNABLE: dict[str, tuple[float, float]] = {
    "edge_band_px": (0.0, 6.0),
    "edge_band_jitter": (0.0, 1.0),
    "flying_pixel_fraction": (0.0, 1.0),
    "occlusion_tolerance_px": (0.0, 3.0),
    "specular_lobe_deg": (1.0, 30.0),
    "specular_dropout": (0.0, 1.0),
    "smooth_metal_dropout": (0.0, 1.0),
    "smooth_metal_roughness": (0.05, 1.0),
    "grazing_start_deg": (40.0, 85.0),
    "grazing_full_deg": (60.0, 90.0),
    "grazing_max_dropout": (0.0, 1.0),
    "dropout_blob_px": (0.0, 8.0),
    "dent_weight": (0.0, 1.0),
    "disparity_noise_px": (0.01, 0.5),
    "disparity_offset_px": (-0.5, 0.5),
    "blob_noise_px": (0.0, 0.5),
}
"""Parameters ``synth tune`` can fit, with their default search bounds (their units are in
:class:`~synth.artifacts.parametric.ParametricConfig`)."""

METAL_ONLY = (
    "specular_lobe_deg",
    "specular_dropout",
    "smooth_metal_dropout",
    "smooth_metal_roughness",
    "dent_weight",
)
"""Parameters that act on metallic pixels only: a target without metal pixels (no material
passes, no material masks, ``assume_metallic`` 0) cannot identify them."""


@dataclass(frozen=True)
class TuneConfig:
    """What to fit, how hard to search, and how target frames without passes are read."""

    params: tuple[str, ...] = (
        "edge_band_px",
        "flying_pixel_fraction",
        "specular_dropout",
        "smooth_metal_dropout",
        "smooth_metal_roughness",
        "grazing_start_deg",
        "grazing_full_deg",
        "grazing_max_dropout",
        "dropout_blob_px",
        "disparity_noise_px",
        "disparity_offset_px",
        "blob_noise_px",
    )
    """Parameters to fit (keys of ``synth.tune.TUNABLE``); the others keep the start config's
    values."""
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Search bounds replacing ``TUNABLE``'s, by parameter."""
    stats: StatsConfig = field(default_factory=StatsConfig)
    seed: int = 0
    """Seed of the optimiser and of the model's generators."""
    maxiter: int = 15
    """Differential-evolution generations."""
    popsize: int = 6
    """Population per parameter (population = popsize x number of parameters)."""
    max_frames: int = 48
    """Target frames used, evenly spaced over the manifest (0: all)."""
    split: str = ""
    """Only frames of this split (``""``: all)."""
    assume_metallic: float = 0.0
    """Metallic value of frames without material passes, 0-1."""
    assume_roughness: float = 0.5
    """Roughness of frames without material passes, 0-1."""

    def __post_init__(self) -> None:
        unknown = [p for p in (*self.params, *self.bounds) if p not in TUNABLE]
        if unknown:
            raise ValueError(f"cannot tune {unknown}: tunable are {sorted(TUNABLE)}")
        if not self.params:
            raise ValueError("no parameters to tune")

    def bounds_of(self, name: str) -> tuple[float, float]:
        return tuple(self.bounds.get(name, TUNABLE[name]))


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
    from synth.render import sensor_view, surface_maps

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


def with_params(base: ParametricConfig, names: tuple[str, ...], x) -> ParametricConfig:
    return dataclasses.replace(base, **{n: float(v) for n, v in zip(names, x, strict=True)})


def tune(
    frames: list[TargetFrame], base: ParametricConfig, cfg: TuneConfig, log=sys.stderr
) -> dict:
    """Fit ``cfg.params`` of ``base`` to the target; returns the tuned config and the record
    (distances, statistics before and after, evaluations, seconds)."""
    target = target_summary(frames, cfg.stats)
    has_metal = any((f.passes.metallic > 0).any() for f in frames)
    unidentified = {
        n: {
            "value": getattr(base, n),
            "reason": "no metal pixels in the target (no material passes or material masks, "
            "assume_metallic 0): kept at the start config's value",
        }
        for n in cfg.params
        if n in METAL_ONLY and not has_metal
    }
    names = tuple(n for n in cfg.params if n not in unidentified)
    for n in unidentified:
        print(f"  {n}: not identifiable without metal pixels; kept at {getattr(base, n)}", file=log)
    if not names:
        raise ValueError(
            f"none of {list(cfg.params)} can be identified on this target (no metal pixels): "
            "add material masks to the capture or tune other parameters"
        )
    bounds = [cfg.bounds_of(n) for n in names]
    x0 = [
        float(np.clip(getattr(base, n), lo, hi)) for n, (lo, hi) in zip(names, bounds, strict=True)
    ]
    evals = {"n": 0, "best": np.inf}
    t0 = time.perf_counter()

    def objective(x) -> float:
        d = distance(
            simulated_summary(frames, with_params(base, names, x), cfg.stats, cfg.seed),
            target,
            cfg.stats,
        )["total"]
        evals["n"] += 1
        if d < evals["best"]:
            evals["best"] = d
            print(f"  eval {evals['n']}: distance {d:.4f}", file=log, flush=True)
        return d

    before_stats = simulated_summary(frames, base, cfg.stats, cfg.seed)
    before = distance(before_stats, target, cfg.stats)
    print(f"target: {len(frames)} frames; start distance {before['total']:.4f}", file=log)
    res = differential_evolution(
        objective,
        bounds,
        seed=cfg.seed,
        maxiter=cfg.maxiter,
        popsize=cfg.popsize,
        x0=x0,
        polish=False,
        tol=1e-6,
        init="latinhypercube",
    )
    tuned = with_params(base, names, res.x)
    after_stats = simulated_summary(frames, tuned, cfg.stats, cfg.seed)
    after = distance(after_stats, target, cfg.stats)
    return {
        "tuned": tuned,
        "params": {
            n: {"before": getattr(base, n), "after": getattr(tuned, n), "bounds": list(b)}
            for n, b in zip(names, bounds, strict=True)
        },
        "distance_before": before,
        "distance_after": after,
        "target": target,
        "before": before_stats,
        "after": after_stats,
        "unidentified": unidentified,
        "evaluations": evals["n"],
        "seconds": time.perf_counter() - t0,
        "frames": [f.id for f in frames],
    }


def _panel(
    series: dict[str, list[float]],
    labels: list[str],
    title: str,
    ymax: float,
    size: tuple[int, int] = (360, 220),
) -> np.ndarray:
    """A line chart: one polyline per series over the bins, y from 0 to ``ymax``."""
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    x0, x1, y0, y1 = 40, w - 10, 30, h - 30
    cv2.rectangle(img, (x0, y0), (x1, y1), (200, 200, 200), 1)
    cv2.putText(img, title, (x0, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, f"{ymax:g}", (2, y0 + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1)
    cv2.putText(img, "0", (20, y1), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1)
    n = max(len(labels), 2)
    for i, lab in enumerate(labels):
        x = int(x0 + (x1 - x0) * i / (n - 1))
        cv2.putText(img, lab, (x - 8, h - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.3, (0, 0, 0), 1)
    colors = {"target": (0, 0, 0), "before": (0, 0, 220), "after": (0, 160, 0)}
    for k, (name, ys) in enumerate(series.items()):
        pts = [
            (int(x0 + (x1 - x0) * i / (n - 1)), int(y1 - (y1 - y0) * min(y / ymax, 1.0)))
            for i, y in enumerate(ys)
            if y == y
        ]
        color = colors.get(name, (120, 120, 120))
        if len(pts) > 1:
            cv2.polylines(img, [np.array(pts, np.int32)], False, color, 2, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, p, 3, color, -1)
        cv2.putText(
            img,
            name,
            (x1 - 60, y0 + 14 + 14 * k),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.4,
            color,
            1,
            cv2.LINE_AA,
        )
    return img


def report_figure(record: dict, path: Path) -> None:
    """Hole rate per bin of each family and the error quantiles: target, before, after."""
    panels = []
    t = record["target"]
    for fam in FAMILIES:
        keys = [k for k, n in t["count"][fam].items() if n >= 50]
        series = {
            name: [record[name]["hole_rate"][fam].get(k, float("nan")) for k in keys]
            for name in ("target", "before", "after")
        }
        panels.append(_panel(series, keys, f"hole rate by {fam} bin", 1.0))
    keys = [k for k, n in t["error_n"].items() if n >= 50]
    for qi, qname in ((2, "median"), (4, "95%")):
        series = {
            name: [record[name]["error_q"].get(k, [np.nan] * 5)[qi] for k in keys]
            for name in ("target", "before", "after")
        }
        top = max([abs(v) for s in series.values() for v in s if v == v] + [1.0])
        series = {k: [abs(v) for v in s] for k, s in series.items()}
        panels.append(_panel(series, keys, f"|error| {qname} by depth bin, mm/m^2", top))
    grid = np.vstack([np.hstack(panels[:3]), np.hstack(panels[3:6])])
    cv2.imwrite(str(path), grid)


def report_markdown(record: dict, target: str, figure: str) -> str:
    b, a = record["distance_before"], record["distance_after"]
    lines = [
        f"# synth tune: {target}",
        "",
        f"{len(record['frames'])} target frames, {record['evaluations']} evaluations, "
        f"{record['seconds']:.0f} s.",
        "",
        "| distance | before | after |",
        "|---|---:|---:|",
        f"| total | {b['total']:.4f} | {a['total']:.4f} |",
        f"| hole rates (mean abs difference) | {b['holes']:.4f} | {a['holes']:.4f} |",
        f"| error quantiles (/ scale) | {b['errors']:.4f} | {a['errors']:.4f} |",
    ]
    for fam in FAMILIES:
        lines.append(
            f"| holes by {fam} | {b['per_family'][fam]:.4f} | {a['per_family'][fam]:.4f} |"
        )
    lines += ["", "| parameter | before | after | bounds |", "|---|---:|---:|---|"]
    for n, p in record["params"].items():
        lines.append(f"| {n} | {p['before']:.4g} | {p['after']:.4g} | {p['bounds']} |")
    if record.get("unidentified"):
        lines += ["", "Not identified on this target, kept at their start values:", ""]
        lines += [
            f"- `{n}` = {u['value']:.4g}: {u['reason']}" for n, u in record["unidentified"].items()
        ]
    lines += [
        "",
        f"![target vs simulated statistics]({figure})",
        "",
        "Distance and statistics: see `synth.artifact_stats`.",
    ]
    return "\n".join(lines) + "\n"
