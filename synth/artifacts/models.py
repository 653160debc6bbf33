"""One interface for the artifact models: a config builds its model for a scene, and the model
makes each view's measurement. ``synth render`` calls only this.

:meth:`ArtifactsConfig.setup` (in the manner of nerfstudio's configs) returns an
:class:`ArtifactModel` for one scene: :class:`ParametricModel` (the fast statistical model,
from the true geometry) or :class:`ActiveStereoModel` (a Mitsuba IR pair under the dot
projector matched by SGBM). Each returns, per view, a :class:`MeasuredView`: ``depth_raw`` in
metres plus the images and ``camera.json`` sensor entries that model adds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from realdata.frames import BEYOND_FORMAT_KEY, SYNTHETIC_DEPTH_SCALE, drop_beyond_format
from realdata.registry import Registry
from synth.artifacts import GeometryPasses, SensorView
from synth.artifacts.active_stereo import ActiveStereoConfig, ActiveStereoSimulator
from synth.artifacts.parametric import ParametricConfig
from synth.artifacts.parametric import degrade as parametric_degrade
from synth.scenes import SceneSpec


def sensor_view(spec: SceneSpec, view_index: int) -> SensorView:
    """The sensor of view ``view_index``: projector and lights in its camera frame."""
    view = spec.views[view_index]
    T_cam_world = np.linalg.inv(np.asarray(view.T_world_cam))
    lights = tuple(
        tuple(float(x) for x in (T_cam_world @ np.array([*light.position, 1.0]))[:3])
        for light in spec.lights
    )
    return SensorView(
        view.intrinsics,
        spec.sensor.baseline_m,
        spec.sensor.projector_offset_m,
        lights,
        spec.sensor.ir_left_offset_m,
    )


@dataclass
class MeasuredView:
    """What the simulated camera measured in one view.

    ``depth_raw``: (H, W) float32 metres at the RGB camera's pixels, 0 = hole; ``extras``:
    optional images of the frame format (``ir_left``, ``ir_right``); ``sensor``: entries for
    ``camera.json``'s ``sensor``."""

    depth_raw: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    sensor: dict = field(default_factory=dict)


class ArtifactModel(Protocol):
    """An artifact model set up for one scene (``ArtifactsConfig.setup``; DESIGN.md,
    "Artifact models")."""

    def degrade(
        self, view_index: int, geometry: GeometryPasses, rng: np.random.Generator
    ) -> MeasuredView:
        """The measurement of view ``view_index`` (its true ``geometry``; ``rng`` seeds it)."""
        ...

    def close(self) -> None:
        """Free what the model holds for the scene (renderers, threads)."""
        ...


class ParametricModel:
    """The parametric model (:func:`synth.artifacts.parametric.degrade`) on one scene."""

    def __init__(self, spec: SceneSpec, cfg: ParametricConfig):
        self.spec, self.cfg = spec, cfg

    def degrade(
        self, view_index: int, geometry: GeometryPasses, rng: np.random.Generator
    ) -> MeasuredView:
        sensor = sensor_view(self.spec, view_index)
        return MeasuredView(parametric_degrade(geometry, sensor, self.cfg, rng))

    def close(self) -> None:
        pass


class ActiveStereoModel:
    """The active-stereo simulator on one scene (it renders its own IR pair: ``geometry`` is
    not used). Matches beyond what the frame format's 0.1 mm units hold (6.55 m) become holes,
    counted in ``sensor["depth_dropped_beyond_format_px"]``
    (:func:`realdata.frames.drop_beyond_format`)."""

    def __init__(self, spec: SceneSpec, cfg: ActiveStereoConfig):
        self.simulator = ActiveStereoSimulator(spec, cfg)

    def degrade(
        self, view_index: int, geometry: GeometryPasses, rng: np.random.Generator
    ) -> MeasuredView:
        sim = self.simulator.degrade(view_index, rng)
        depth_raw, far = drop_beyond_format(sim.depth_raw, SYNTHETIC_DEPTH_SCALE)
        return MeasuredView(
            depth_raw,
            {"ir_left": sim.ir_left, "ir_right": sim.ir_right},
            {
                BEYOND_FORMAT_KEY: far,
                "ir_intrinsics": sim.ir_intrinsics.to_dict(),
                "ir_exposure_e": sim.exposure_e,
            },
        )

    def close(self) -> None:
        self.simulator.close()


@dataclass(frozen=True)
class ArtifactsConfig:
    """Which artifact model makes ``depth_raw``, and its parameters."""

    model: Literal["parametric", "active_stereo"] = "parametric"
    """``parametric`` (fast statistical model) or ``active_stereo`` (Mitsuba IR pair under the
    dot projector, matched with SGBM; also writes ``ir_left.png`` / ``ir_right.png``)."""
    parametric: ParametricConfig = field(default_factory=ParametricConfig)
    active_stereo: ActiveStereoConfig = field(default_factory=ActiveStereoConfig)

    def setup(self, spec: SceneSpec, camera: str = "", threads: int = 0) -> ArtifactModel:
        """The configured model for scene ``spec``. ``camera``: the camera model the scene was
        drawn for (a preset or a YAML path) and ``threads``: the render threads, each used by
        the active-stereo simulator unless its own config sets it."""
        return ARTIFACT_MODELS.lookup(self.model)(self, spec, camera, threads)


def _active_stereo(cfg: ArtifactsConfig, spec: SceneSpec, camera: str, threads: int):
    sub = cfg.active_stereo
    sub = dataclasses.replace(sub, camera=sub.camera or camera, threads=sub.threads or threads)
    return ActiveStereoModel(spec, sub)


ARTIFACT_MODELS: Registry[Callable[[ArtifactsConfig, SceneSpec, str, int], ArtifactModel]] = (
    Registry(
        "artifact model",
        {
            "parametric": lambda cfg, spec, camera, threads: ParametricModel(spec, cfg.parametric),
            "active_stereo": _active_stereo,
        },
    )
)
"""``ArtifactsConfig.model`` -> a builder ``(config, spec, camera, threads) -> model``."""
