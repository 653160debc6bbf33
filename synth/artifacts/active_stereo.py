"""The physically based active-stereo simulator: IR pair in Mitsuba, SGBM, registration.

Per view of a scene: render the left and right IR images under the camera's dot projector
(:mod:`synth.ir_render`), turn radiance into grey levels with shot and read noise, saturation
and quantisation (:mod:`synth.ir_sensor`), match them (:mod:`synth.artifacts.stereo_matching`),
turn disparity into depth in the left IR frame and register it into the colour camera with a
z-buffer. Holes and outliers come out of the physics: dots reflected away from the imagers by
polished metal, mirrored dots that match at the wrong depth, saturated highlights, occlusion
of the projector or of one imager, and alignment.

This is the second implementation of the artifact-model interface next to
:mod:`synth.artifacts.parametric`; it needs the scene's meshes, so it is built per scene
(:class:`ActiveStereoSimulator`) and then degrades each view.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from realdata.camera import Intrinsics
from synth.artifacts.stereo_matching import (
    MatchConfig,
    disparity_to_depth,
    match_disparity,
    register_depth,
)
from synth.camera_models import StereoCameraModel, load_camera_model
from synth.ir_render import IRMaterialConfig, IRSceneRenderer
from synth.ir_sensor import exposure_for, sensor_response
from synth.scenes import SceneSpec


@dataclass(frozen=True)
class ActiveStereoConfig:
    """The active-stereo simulator: which camera, how finely to render, how to match."""

    camera: str = ""
    """Camera model: a preset (``d415``, ``d435``) or a YAML file (see
    ``synth.camera_models.load_camera_model``); ``""`` = the scene's own sensor model."""
    ir_width: int = 0
    """IR image width, pixels (0: the camera's native width; the field of view is kept)."""
    spp: int = 16
    """Mitsuba samples per pixel."""
    variant: str = "auto"
    """Mitsuba variant (``auto``: ``cuda_ad_rgb`` with a GPU, else ``llvm_ad_rgb``)."""
    max_depth: int = 4
    """Longest light path, in segments (3 = one inter-reflection)."""
    ambient_bright: float = 0.03
    """Ambient IR radiance of the ``bright`` lighting level, in units of the projector power."""
    ambient_dark: float = 0.003
    """Ambient IR radiance of the ``dark`` lighting level."""
    materials: IRMaterialConfig = field(default_factory=IRMaterialConfig)
    match: MatchConfig = field(default_factory=MatchConfig)
    """Matcher; its disparity range, subpixel step and window size (scaled to ``ir_width``)
    are replaced by the camera model's."""
    threads: int = 0
    """Mitsuba render threads (0: Dr.Jit's default, all cores). Only one thread renders
    bit-for-bit the same IR pair again: with more, the threads splat the reconstruction
    filter in varying order (radiance differs by ~1e-7), which now and then flips a grey
    level and so a few depth pixels (``bench/mitsuba_determinism.py``)."""


@dataclass(frozen=True)
class ActiveStereoView:
    """What the simulated camera measured in one view.

    Attributes:
        depth_raw: (H, W) float32 z-depth in the colour camera, metres, 0 = hole.
        depth_ir: (h, w) float32 z-depth in the left IR camera, metres, 0 = hole.
        disparity: (h, w) float32 disparity, IR pixels, 0 = invalid.
        ir_left, ir_right: (h, w) uint8 (8 bits) or uint16 (10 bits) IR images.
        ir_intrinsics: of the IR images.
        exposure_e: electrons per unit radiance used for both images.
    """

    depth_raw: np.ndarray
    depth_ir: np.ndarray
    disparity: np.ndarray
    ir_left: np.ndarray
    ir_right: np.ndarray
    ir_intrinsics: Intrinsics
    exposure_e: float


def check_sensor(spec: SceneSpec, cam: StereoCameraModel) -> None:
    """Raise ValueError when the scene was drawn for another camera geometry than ``cam``."""
    want, have = cam.sensor_spec(), spec.sensor
    same = (
        abs(want.baseline_m - have.baseline_m) < 1e-6
        and np.allclose(want.projector_offset_m, have.projector_offset_m, atol=1e-6)
        and np.allclose(want.ir_left_offset_m, have.ir_left_offset_m, atol=1e-6)
    )
    if not same:
        raise ValueError(
            f"{spec.scene_id}: the scene's sensor geometry {have} is not that of camera model "
            f"{cam.name!r} {want}; draw the scenes with scene.sensor={cam.name} or simulate "
            "with the scene's own camera (artifacts.active_stereo.camera='')"
        )


class ActiveStereoSimulator:
    """The active-stereo camera looking at one scene; :meth:`degrade` simulates a view.

    Args:
        spec: the scene (its meshes are exported to Mitsuba once, here).
        cfg: simulator settings.
    """

    def __init__(self, spec: SceneSpec, cfg: ActiveStereoConfig):
        self.spec, self.cfg = spec, cfg
        self.camera = load_camera_model(cfg.camera or spec.sensor.model)
        check_sensor(spec, self.camera)
        cam = self.camera
        self.match = dataclasses.replace(
            cfg.match,
            min_disparity_px=cam.min_disparity_px,
            num_disparities=cam.num_disparities,
            subpixel_px=cam.subpixel_px,
            block_px=cam.block_px_at(cfg.ir_width),
        )
        ambient = cfg.ambient_dark if spec.lighting_level == "dark" else cfg.ambient_bright
        if cfg.threads > 0:
            import drjit as dr

            dr.set_thread_count(cfg.threads)
        self.renderer = IRSceneRenderer(
            spec,
            cam,
            ir_width=cfg.ir_width,
            spp=cfg.spp,
            ambient=ambient,
            materials=cfg.materials,
            variant=cfg.variant,
            max_depth=cfg.max_depth,
        )

    def degrade(self, view_index: int, rng: np.random.Generator) -> ActiveStereoView:
        """Simulate view ``view_index``; ``rng`` seeds the renderer and the sensor noise."""
        cam, intr = self.camera, self.renderer.intrinsics
        left_l, right_l = self.renderer.render(view_index, int(rng.integers(2**31 - 2)))
        exposure = exposure_for(left_l, cam.response)
        left = sensor_response(left_l, exposure, cam.response, rng)
        right = sensor_response(right_l, exposure, cam.response, rng)
        disparity = match_disparity(left, right, self.match)
        depth_ir = disparity_to_depth(
            disparity,
            intr.fx,
            cam.baseline_m,
            cam.min_depth_m,
            cam.max_depth_m,
            cam.depth_unit_m,
        )
        view = self.spec.views[view_index]
        depth_raw = register_depth(
            depth_ir, intr, view.intrinsics, self.spec.sensor.T_cam_ir("left")
        )
        return ActiveStereoView(depth_raw, depth_ir, disparity, left, right, intr, exposure)

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> ActiveStereoSimulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
