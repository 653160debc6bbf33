"""Material presets of parts and tables, drawn into :class:`MaterialSpec`.

A preset is a material id (> 0, written to the material pass), a base-colour range (linear
RGB), a metallic value and a roughness range (principled-BSDF convention).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from synth.scenes import MaterialSpec


class MaterialPreset(NamedTuple):
    material_id: int
    color_low: tuple[float, float, float]
    color_high: tuple[float, float, float]
    metallic: float
    roughness: tuple[float, float]


MATERIAL_PRESETS: dict[str, MaterialPreset] = {
    "steel": MaterialPreset(1, (0.50, 0.50, 0.52), (0.62, 0.62, 0.64), 1.0, (0.15, 0.45)),
    "aluminium": MaterialPreset(2, (0.85, 0.86, 0.87), (0.92, 0.92, 0.93), 1.0, (0.10, 0.40)),
    "chrome": MaterialPreset(3, (0.55, 0.56, 0.58), (0.60, 0.60, 0.62), 1.0, (0.02, 0.08)),
    "brass": MaterialPreset(4, (0.80, 0.60, 0.25), (0.90, 0.70, 0.35), 1.0, (0.15, 0.40)),
    "copper": MaterialPreset(5, (0.85, 0.45, 0.30), (0.95, 0.55, 0.38), 1.0, (0.15, 0.40)),
    "painted": MaterialPreset(6, (0.05, 0.05, 0.05), (0.70, 0.70, 0.70), 0.0, (0.30, 0.70)),
}
# Table tops: the paper's three backgrounds.
TABLE_PRESETS: dict[str, MaterialPreset] = {
    "white": MaterialPreset(10, (0.75, 0.75, 0.75), (0.85, 0.85, 0.85), 0.0, (0.5, 0.8)),
    "blue": MaterialPreset(11, (0.05, 0.10, 0.45), (0.10, 0.18, 0.60), 0.0, (0.5, 0.8)),
    "metal": MaterialPreset(12, (0.55, 0.55, 0.57), (0.65, 0.65, 0.67), 1.0, (0.20, 0.40)),
}


def sample_material(name: str, preset: MaterialPreset, rng: np.random.Generator) -> MaterialSpec:
    """Draw a material of ``preset`` (colour, then roughness, uniformly in their ranges)."""
    color = tuple(float(c) for c in rng.uniform(preset.color_low, preset.color_high))
    roughness = float(rng.uniform(*preset.roughness))
    return MaterialSpec(name, preset.material_id, color, float(preset.metallic), roughness)
