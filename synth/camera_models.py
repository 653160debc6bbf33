"""Active-IR stereo cameras as data: optics, geometry, projector pattern, sensor response.

A :class:`StereoCameraModel` is everything the active-stereo simulator needs to know about a
camera; ``d415`` and ``d435`` are presets (:data:`CAMERA_PRESETS`), and a YAML file can hold
another (``base: d415`` plus the fields that differ, see :func:`load_camera_model`).

Frames (OpenCV axes, metres): the left IR imager is the reference (the depth stream's frame);
the right imager sits at ``+baseline_m`` along x; the projector and the colour camera are
given by their positions in the left imager's frame. All three share its orientation.

Sources of the presets: D415 optics and extrinsics from a real unit's ``rs-enumerate-devices
-c`` dump (``../shared/realdata-samples/d3roma-d415``: 1280x720 fx 887.8 px, HFOV 71.6 deg,
baseline 54.78 mm, colour camera 15.06 mm to the left); D435 and both projectors from Intel's
D400 datasheet (D435: HFOV 87 deg, baseline 50 mm; projector FOV D415 67x41 deg, D435
90x63 deg). The projector positions between the imagers are estimates from the housings.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import yaml

from realdata.camera import Intrinsics
from realdata.config import ConfigError, from_dict
from realdata.registry import Registry
from synth import d415
from synth.scenes import SensorSpec


@dataclass(frozen=True)
class DotPatternConfig:
    """The projector's pattern: seeded random dots, or an image file.

    Dots are drawn on a texture that spans the projector's field of view; the texture is
    ``texture_width`` texels wide and as tall as the field of view's aspect gives.
    """

    kind: Literal["random_dots", "image"] = "random_dots"
    """``random_dots`` (drawn from ``seed``) or ``image`` (the grey image at ``path``)."""
    dots: int = 7000
    """Number of dots over the field of view (D415 at 640x360: about 6800 seen, measured on
    the real IR image of the d3roma sample)."""
    dot_sigma_mrad: float = 1.4
    """Angular radius of a dot (Gaussian sigma), milliradians."""
    layout: Literal["stratified", "uniform"] = "stratified"
    """``stratified``: one dot at a random place in each cell of a grid of ``dots`` cells, as
    even as the projector's diffractive pattern (no empty matching blocks, no period);
    ``uniform``: independent uniform positions (clusters and gaps)."""
    dot_jitter: float = 0.3
    """Relative spread of the dots' brightness (0 = all alike)."""
    seed: int = 415
    """Seed of the random dot layout (a physical projector has one fixed pattern)."""
    path: str = ""
    """Image file for ``kind: image`` (any size; resampled to the texture)."""
    texture_width: int = 1280
    """Texels across the projector's horizontal field of view."""


@dataclass(frozen=True)
class IRResponseConfig:
    """The IR imagers' response: photo-electrons, noise, saturation, quantisation."""

    full_well_e: float = 8000.0
    """Electrons at saturation."""
    read_noise_e: float = 6.0
    """Read noise, electrons RMS."""
    bits: int = 8
    """Output bit depth: 8 (stored as uint8) or 10 (stored as uint16, 0-1023)."""
    auto_exposure: bool = True
    """Scale exposure per view so the left image's mean is ``exposure_target`` of full scale
    (D400 auto-exposure); else ``exposure_e`` electrons per unit of rendered radiance."""
    exposure_target: float = 0.2
    """Mean level of the left image under auto exposure, fraction of full scale."""
    exposure_e: float = 40000.0
    """Electrons per unit rendered radiance without auto exposure."""

    def __post_init__(self) -> None:
        if self.bits not in (8, 10):
            raise ValueError(f"bits must be 8 or 10, got {self.bits}")


@dataclass(frozen=True)
class StereoCameraModel:
    """An active-IR stereo depth camera (see the module docstring for frames and sources)."""

    name: str = "d415"
    ir_width: int = d415.IR_SIZE_PX[0]
    """Native IR image width, pixels."""
    ir_height: int = d415.IR_SIZE_PX[1]
    """Native IR image height, pixels."""
    ir_hfov_deg: float = d415.IR_HFOV_DEG
    """Horizontal field of view of the IR imagers, degrees (square pixels, centred axis)."""
    baseline_m: float = d415.BASELINE_M
    """Distance from the left to the right IR imager, metres (right at +x)."""
    projector_m: tuple[float, float, float] = d415.PROJECTOR_IN_IR_LEFT_M
    """Dot projector position in the left IR frame, metres."""
    projector_hfov_deg: float = 67.0
    """Projector horizontal field of view, degrees."""
    projector_vfov_deg: float = 41.0
    """Projector vertical field of view, degrees."""
    projector_power: float = 1.0
    """Projector irradiance at 1 m on the dots' centres, in the renderer's radiometric units
    (only its ratio to the ambient IR matters under auto exposure)."""
    rgb_m: tuple[float, float, float] = d415.RGB_IN_IR_LEFT_M
    """Colour camera position in the left IR frame, metres (same orientation)."""
    min_depth_m: float = 0.3
    """Nearest reported depth, metres."""
    max_depth_m: float = 10.0
    """Farthest reported depth, metres."""
    min_disparity_px: int = 0
    """Smallest disparity searched, native IR pixels."""
    num_disparities: int = 128
    """Disparities searched (a multiple of 16), in IR pixels of whatever resolution is
    simulated, as the D400 ASIC searches the same count at every resolution."""
    block_px: int = 17
    """Matching window edge at the native resolution, pixels; scaled with the simulated IR
    width (to the nearest odd size, at least 3), so a window always spans the same number of
    dots (17 at 1280x720, 9 at 640x360: a 9 px window at 1280 holds under one dot and fills
    only 93-96% of a wall)."""
    subpixel_px: float = 1.0 / 32.0
    """Disparity quantisation, IR pixels."""
    depth_unit_m: float = 0.001
    """Depth quantisation of the depth stream, metres (D400 default 1 mm)."""
    pattern: DotPatternConfig = field(default_factory=DotPatternConfig)
    response: IRResponseConfig = field(default_factory=IRResponseConfig)

    def __post_init__(self) -> None:
        if self.num_disparities <= 0 or self.num_disparities % 16:
            raise ValueError(
                f"num_disparities must be a positive multiple of 16, got {self.num_disparities}"
            )
        if not 0 < self.min_depth_m < self.max_depth_m:
            raise ValueError(
                f"need 0 < min_depth_m < max_depth_m, got {self.min_depth_m}, {self.max_depth_m}"
            )

    def ir_intrinsics(self, width: int = 0) -> Intrinsics:
        """Intrinsics of the IR imagers at ``width`` pixels (0: native), same field of view."""
        w = width or self.ir_width
        h = round(self.ir_height * w / self.ir_width)
        f = (w / 2) / math.tan(math.radians(self.ir_hfov_deg) / 2)
        return Intrinsics(fx=f, fy=f, cx=(w - 1) / 2, cy=(h - 1) / 2, width=w, height=h)

    def block_px_at(self, width: int) -> int:
        """The matching window edge for IR images ``width`` pixels wide (odd, >= 3)."""
        size = self.block_px * (width or self.ir_width) / self.ir_width
        return max(3, 2 * int(round((size - 1) / 2)) + 1)

    def sensor_spec(self) -> SensorSpec:
        """The geometry a SceneSpec carries: positions relative to the colour camera."""
        rgb = self.rgb_m
        return SensorSpec(
            model=self.name,
            baseline_m=self.baseline_m,
            projector_offset_m=tuple(
                round(p - r, 9) + 0.0 for p, r in zip(self.projector_m, rgb, strict=True)
            ),
            ir_left_offset_m=tuple(round(-r, 9) + 0.0 for r in rgb),
        )


D415 = StereoCameraModel()
D435 = StereoCameraModel(
    name="d435",
    ir_hfov_deg=87.0,
    baseline_m=0.050,
    projector_m=(0.025, 0.0, 0.0),
    projector_hfov_deg=90.0,
    projector_vfov_deg=63.0,
    rgb_m=(-0.0147, 0.0, 0.0),
    min_depth_m=0.28,
    pattern=DotPatternConfig(dots=5000, seed=435),
    # Global-shutter OV9282 imagers: larger pixels than the D415's OV2740.
    response=IRResponseConfig(full_well_e=12000.0, read_noise_e=5.0),
)
CAMERA_PRESETS: Registry[StereoCameraModel] = Registry(
    "camera preset", {"d415": D415, "d435": D435}
)


def load_camera_model(name_or_path: str) -> StereoCameraModel:
    """A preset by name (``d415``, ``d435``), or a YAML file of a :class:`StereoCameraModel`.

    A file may start from a preset with ``base: <name>`` and list only the fields that
    differ; nested sections (``pattern``, ``response``) are merged field by field.
    """
    if name_or_path in CAMERA_PRESETS:
        return CAMERA_PRESETS.lookup(name_or_path)
    path = Path(name_or_path)
    if not path.is_file():
        raise ConfigError(
            f"camera model {name_or_path!r}: not a preset "
            f"({sorted(CAMERA_PRESETS)}) and no such file"
        )
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from err
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of camera model fields")
    base_name = data.pop("base", None)
    base = {}
    if base_name is not None:
        if base_name not in CAMERA_PRESETS:
            raise ConfigError(
                f"{path}: base {base_name!r} is not a preset ({sorted(CAMERA_PRESETS)})"
            )
        base = dataclasses.asdict(CAMERA_PRESETS.lookup(base_name))
    for key, value in data.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            base[key] = {**base[key], **value}
        else:
            base[key] = value
    return from_dict(StereoCameraModel, base, str(path))
