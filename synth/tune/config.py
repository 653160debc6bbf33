"""What ``synth tune`` may fit (parameters and their bounds) and its config."""

from __future__ import annotations

from dataclasses import dataclass, field

from synth.artifact_stats import (
    StatsConfig,
)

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
