"""Material presets of parts and tables, drawn into :class:`MaterialSpec` / :class:`TextureSpec`.

A preset is a material id (> 0, written to the material pass, unique over parts and tables), a
base-colour range (linear RGB), and ranges of the principled-BSDF parameters: metallic,
roughness, anisotropy and its rotation, clear-coat weight and roughness. Every value is drawn
uniformly in its range, in the order colour, roughness, metallic, anisotropy, anisotropic
rotation, coat, coat roughness; colour and roughness are always drawn, the others only when
their range is not a single value (so the first six presets draw exactly two quantities, as
they always have, and adding a range to a preset never changes the draws of the others).

Part presets (``MATERIAL_PRESETS``), with what the ranges model:

============================ ==== ======== =========== =========== ==============================
preset                       id   metallic roughness   anisotropy  notes
============================ ==== ======== =========== =========== ==============================
steel                        1    1        0.15-0.45   0           machined carbon steel
aluminium                    2    1        0.10-0.40   0           bright, high reflectance
chrome                       3    1        0.02-0.08   0           near mirror
brass                        4    1        0.15-0.40   0           yellow metal
copper                       5    1        0.15-0.40   0           red metal
painted                      6    0        0.30-0.70   0           opaque paint, any colour
brushed_stainless            7    1        0.20-0.40   0.5-0.9     brushed/turned; any rotation
zinc_plated                  8    1        0.20-0.45   0           bluish bright zinc
black_oxide                  9    1        0.30-0.55   0           near black; coat 0-0.5, an oil
                                                                   film (coat roughness 0.1-0.3)
painted_metal                14   0.3-0.7  0.30-0.60   0           metallic (flake) paint of any
                                                                   colour under a clear coat
                                                                   (coat 0.8-1, rough 0.02-0.15)
plastic                      15   0        0.20-0.60   0           moulded plastic, any colour
============================ ==== ======== =========== =========== ==============================

Table presets (``TABLE_PRESETS``): the paper's three backgrounds, ``white`` (10), ``blue``
(11) and ``metal`` sheet (12), plus ``textured`` (13): a dielectric top of any colour that
always carries a random procedural texture (:func:`sample_texture`). Textures only vary the
colour, so a table's metallic and roughness are uniform and the per-pixel material maps of
``synth.render.material_maps`` stay exact.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from synth.scenes import TEXTURE_KINDS, MaterialSpec, TextureSpec

Range = tuple[float, float]


class MaterialPreset(NamedTuple):
    material_id: int
    color_low: tuple[float, float, float]
    color_high: tuple[float, float, float]
    metallic: float | Range
    """A value, or a range drawn uniformly."""
    roughness: Range
    anisotropy: Range = (0.0, 0.0)
    anisotropic_rotation: Range = (0.0, 0.0)
    coat: Range = (0.0, 0.0)
    coat_roughness: Range = (0.03, 0.03)


MATERIAL_PRESETS: dict[str, MaterialPreset] = {
    "steel": MaterialPreset(1, (0.50, 0.50, 0.52), (0.62, 0.62, 0.64), 1.0, (0.15, 0.45)),
    "aluminium": MaterialPreset(2, (0.85, 0.86, 0.87), (0.92, 0.92, 0.93), 1.0, (0.10, 0.40)),
    "chrome": MaterialPreset(3, (0.55, 0.56, 0.58), (0.60, 0.60, 0.62), 1.0, (0.02, 0.08)),
    "brass": MaterialPreset(4, (0.80, 0.60, 0.25), (0.90, 0.70, 0.35), 1.0, (0.15, 0.40)),
    "copper": MaterialPreset(5, (0.85, 0.45, 0.30), (0.95, 0.55, 0.38), 1.0, (0.15, 0.40)),
    "painted": MaterialPreset(6, (0.05, 0.05, 0.05), (0.70, 0.70, 0.70), 0.0, (0.30, 0.70)),
    "brushed_stainless": MaterialPreset(
        7,
        (0.55, 0.55, 0.56),
        (0.66, 0.66, 0.67),
        1.0,
        (0.20, 0.40),
        anisotropy=(0.5, 0.9),
        anisotropic_rotation=(0.0, 0.5),  # a brushing direction: rotation 0.5 is rotation 0
    ),
    "zinc_plated": MaterialPreset(8, (0.62, 0.65, 0.70), (0.75, 0.78, 0.84), 1.0, (0.20, 0.45)),
    "black_oxide": MaterialPreset(
        9,
        (0.03, 0.03, 0.035),
        (0.08, 0.08, 0.09),
        1.0,
        (0.30, 0.55),
        coat=(0.0, 0.5),
        coat_roughness=(0.10, 0.30),
    ),
    "painted_metal": MaterialPreset(
        14,
        (0.03, 0.03, 0.03),
        (0.80, 0.80, 0.80),
        (0.3, 0.7),
        (0.30, 0.60),
        coat=(0.8, 1.0),
        coat_roughness=(0.02, 0.15),
    ),
    "plastic": MaterialPreset(15, (0.02, 0.02, 0.02), (0.85, 0.85, 0.85), 0.0, (0.20, 0.60)),
}
# Table tops: the paper's three backgrounds, and a random-texture one.
TABLE_PRESETS: dict[str, MaterialPreset] = {
    "white": MaterialPreset(10, (0.75, 0.75, 0.75), (0.85, 0.85, 0.85), 0.0, (0.5, 0.8)),
    "blue": MaterialPreset(11, (0.05, 0.10, 0.45), (0.10, 0.18, 0.60), 0.0, (0.5, 0.8)),
    "metal": MaterialPreset(12, (0.55, 0.55, 0.57), (0.65, 0.65, 0.67), 1.0, (0.20, 0.40)),
    "textured": MaterialPreset(13, (0.03, 0.03, 0.03), (0.90, 0.90, 0.90), 0.0, (0.4, 0.9)),
}
TEXTURED_TABLES = ("textured",)
"""Table presets that always carry a texture."""
KIND_SCALE = {"brushed": 8.0}
"""Frequency multiplier of a texture kind: brushing streaks are finer than blotches."""


def _draw(r: float | Range, rng: np.random.Generator) -> float:
    """A value of ``r``: itself when a number or a one-value range (no draw), else uniform."""
    if isinstance(r, int | float):
        return float(r)
    lo, hi = r
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def sample_material(name: str, preset: MaterialPreset, rng: np.random.Generator) -> MaterialSpec:
    """Draw a material of ``preset`` (the order of the draws is in the module docstring)."""
    color = tuple(float(c) for c in rng.uniform(preset.color_low, preset.color_high))
    roughness = float(rng.uniform(*preset.roughness))
    metallic = _draw(preset.metallic, rng)
    anisotropy = _draw(preset.anisotropy, rng)
    rotation = _draw(preset.anisotropic_rotation, rng)
    coat = _draw(preset.coat, rng)
    coat_roughness = _draw(preset.coat_roughness, rng)
    return MaterialSpec(
        name,
        preset.material_id,
        color,
        metallic,
        roughness,
        anisotropy=anisotropy,
        anisotropic_rotation=rotation,
        coat=coat,
        coat_roughness=coat_roughness,
    )


def sample_texture(
    kinds: tuple[str, ...],
    scale_per_m: Range,
    preset: MaterialPreset,
    rng: np.random.Generator,
) -> TextureSpec:
    """A random colour texture: kind uniformly of ``kinds``, scale log-uniform in
    ``scale_per_m`` (times ``KIND_SCALE`` of the kind), second colour uniformly in the preset's
    colour range, a seed in [0, 1000), a turn in [0, 360) degrees.
    """
    if not kinds:
        raise ValueError("no texture kinds to draw from")
    kind = kinds[int(rng.integers(len(kinds)))]
    lo, hi = np.log(scale_per_m[0]), np.log(scale_per_m[1])
    scale = float(np.exp(rng.uniform(lo, hi)) * KIND_SCALE.get(kind, 1.0))
    color2 = tuple(float(c) for c in rng.uniform(preset.color_low, preset.color_high))
    seed = float(rng.uniform(0.0, 1000.0))
    rotation = float(rng.uniform(0.0, 360.0))
    return TextureSpec(kind=kind, scale=scale, color2=color2, seed=seed, rotation_deg=rotation)


def check_texture_kinds(kinds: tuple[str, ...]) -> None:
    """Raise ValueError for a kind that is not a drawable texture (``none`` is not one)."""
    for k in kinds:
        if k not in TEXTURE_KINDS or k == "none":
            known = [t for t in TEXTURE_KINDS if t != "none"]
            raise ValueError(f"unknown texture kind {k!r} (known: {known})")
