"""Lighting: area lights above the table and a uniform ambient term."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.scenes import LightSpec


@dataclass(frozen=True)
class LightingConfig:
    """Area lights above the table and a uniform ambient term."""

    count: tuple[int, int] = (1, 2)
    """Inclusive range of the number of area lights."""
    power_w: tuple[float, float] = (3.0, 20.0)
    """Range of each light's power, watts."""
    height_m: tuple[float, float] = (0.9, 1.6)
    """Range of light heights above the table, metres."""
    size_m: tuple[float, float] = (0.2, 0.6)
    """Range of light edge lengths, metres."""
    ambient: tuple[float, float] = (0.05, 0.4)
    """Range of the world light's strength (0 = dark room)."""


def sample_lights(cfg: LightingConfig, rng: np.random.Generator) -> tuple[LightSpec, ...]:
    """Area lights at random positions above the table, facing its centre."""
    n = int(rng.integers(cfg.count[0], cfg.count[1] + 1))
    lights = []
    for _ in range(n):
        xy = rng.uniform(-0.6, 0.6, 2)
        pos = (float(xy[0]), float(xy[1]), float(rng.uniform(*cfg.height_m)))
        power, size = float(rng.uniform(*cfg.power_w)), float(rng.uniform(*cfg.size_m))
        lights.append(LightSpec(pos, (0.0, 0.0, 0.0), power, size))
    return tuple(lights)
