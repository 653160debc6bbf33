"""Online re-degradation: a fresh measured depth for a stored synthetic frame at every use.

A rendered frame carries one draw of the artifact model. For training, the true geometry of
the frame (``depth_gt`` and its normals and instance passes, the scene's materials, lights and
sensor from ``scene.json``) is turned once into the parametric model's inputs
(:func:`frame_geometry`); each training sample then draws a new ``depth_raw`` from it with its
own generator (:func:`redegrade`), so a run never sees the same holes twice. Frames the
active-stereo simulator made (``camera.json`` sensor ``artifacts: active_stereo``) are
physically simulated: they are never re-degraded and keep their rendered measurement.

The parametric parameters are the dataset's own (the ``artifacts.parametric`` of the render
config in ``dataset.json``, or the config ``synth degrade`` used), or a YAML file of
:class:`~synth.artifacts.parametric.ParametricConfig` such as ``synth tune`` writes
(:func:`parametric_config`). Nothing here imports bpy or Mitsuba.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from realdata.config import ConfigError, from_dict, load_config
from realdata.frames import Frame, FrameError, FrameRecord, read_dataset_meta
from synth.artifacts import GeometryPasses, SensorView
from synth.artifacts.parametric import ParametricConfig, degrade
from synth.scenes import SceneSpec

PASSES = ("normals", "instance")
"""The passes a frame needs for re-degradation, besides its depth_gt."""


@dataclass(frozen=True)
class FrameGeometry:
    """The parametric model's inputs for one stored frame."""

    passes: GeometryPasses
    sensor: SensorView


def physically_simulated(frame: Frame) -> bool:
    """Whether the frame's ``depth_raw`` came from the active-stereo simulator."""
    return frame.camera.sensor.get("artifacts") == "active_stereo"


def frame_geometry(frame: Frame, spec: SceneSpec | None) -> FrameGeometry | None:
    """The geometry of a loaded frame (with its ``normals`` and ``instance`` extras) and its
    scene's SceneSpec; None when the frame cannot be re-degraded: physically simulated, no
    SceneSpec (a real capture), no such view in it, or a pass missing."""
    from synth.artifacts.models import sensor_view
    from synth.render import surface_maps

    if spec is None or physically_simulated(frame) or any(p not in frame.extras for p in PASSES):
        return None
    views = [v.name for v in spec.views]
    if frame.record.view not in views:
        return None
    truth = frame.depth_gt.astype(np.float32)
    instance = frame.extras["instance"]
    _, metallic, rough = surface_maps(spec, instance, truth)
    normals = frame.extras["normals"].astype(np.float32)
    passes = GeometryPasses(truth, normals, instance, metallic, rough)
    return FrameGeometry(passes, sensor_view(spec, views.index(frame.record.view)))


def read_scene_spec(root: str | Path, scene: str) -> SceneSpec | None:
    """The SceneSpec in ``root/scenes/<scene>/scene.json``, or None (no file, or a capture
    description that is not a SceneSpec)."""
    path = Path(root) / "scenes" / scene / "scene.json"
    if not path.is_file():
        return None
    try:
        return SceneSpec.from_json(path.read_text(), str(path))
    except (ConfigError, ValueError, KeyError, TypeError):
        return None


def parametric_config(root: str | Path, path: str = "") -> ParametricConfig:
    """The parametric parameters for re-degrading dataset ``root``: the YAML file ``path``
    when given (a :class:`ParametricConfig` of its own keys, or a render config with an
    ``artifacts`` section, as ``synth tune`` writes: its ``artifacts.parametric``), else those
    the dataset was made with (``dataset.json``: the render config's ``artifacts.parametric``,
    or ``synth degrade``'s ``parametric``), else the defaults."""
    if path:
        return _parametric_yaml(Path(path))
    gen = read_dataset_meta(root).get("generator", {})
    params = gen.get("parametric")
    if params is None:
        params = gen.get("config", {}).get("artifacts", {}).get("parametric")
    if params is None:
        return ParametricConfig()
    try:
        return from_dict(ParametricConfig, params, source=f"{Path(root) / 'dataset.json'}")
    except (ConfigError, ValueError, TypeError) as err:
        raise FrameError(
            Path(root) / "dataset.json", f"its parametric artifact config does not load: {err}"
        ) from err


def _parametric_yaml(path: Path) -> ParametricConfig:
    try:
        data = yaml.safe_load(path.read_text()) if path.is_file() else None
    except yaml.YAMLError:
        data = None  # load_config names the file and the YAML error
    if isinstance(data, dict) and "artifacts" in data:
        arts = data["artifacts"] if data["artifacts"] is not None else {}
        if not isinstance(arts, dict):
            raise ConfigError(f"{path}: 'artifacts' must be a mapping, got {type(arts).__name__}")
        params = arts.get("parametric") or {}
        return from_dict(ParametricConfig, params, source=f"{path} (artifacts.parametric)")
    return load_config(ParametricConfig, path)


def redegrade(geometry: FrameGeometry, cfg: ParametricConfig, rng: np.random.Generator):
    """A new (H, W) float32 ``depth_raw`` in metres (0 = no depth) for the frame."""
    return degrade(geometry.passes, geometry.sensor, cfg, rng)


def frame_record_passes(rec: FrameRecord) -> tuple[str, ...]:
    """The extras to load with a frame for re-degradation (those its record has)."""
    return tuple(p for p in PASSES if p in rec.paths)
