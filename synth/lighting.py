"""Lighting: area lights above the table, a uniform ambient term, studio HDRIs, two levels.

The paper captured every real scene twice, at a bright and a dark lighting level. A scene
here is drawn at one level (``LightingConfig.levels``, probabilities); ``dark`` scales the
area lights' power by ``dark_power_scale`` and the world light (uniform ambient and HDRI) by
``dark_ambient_scale``. :func:`at_level` turns a drawn scene into the same scene at the other
level, for bright/dark pairs.

The world light is a uniform white one of strength ``ambient``, or, with probability
``hdri_probability``, one of the CC0 studio HDRIs that ship inside the bpy wheel
(``bpy/<version>/datafiles/studiolights/world``: Poly Haven images, see their
``license.txt``), with a random strength and turn about the vertical; the uniform ambient is
then 0.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from synth.scenes import EnvironmentSpec, LightSpec, SceneSpec

LIGHTING_LEVELS = ("bright", "dark")
STUDIO_HDRIS = (
    "city.exr",
    "courtyard.exr",
    "forest.exr",
    "interior.exr",
    "night.exr",
    "studio.exr",
    "sunrise.exr",
    "sunset.exr",
)
"""The HDRIs in bpy 5.0's ``datafiles/studiolights/world`` (1K equirectangular, CC0)."""


@dataclass(frozen=True)
class LightingConfig:
    """Area lights above the table, a uniform ambient term or an HDRI, the lighting level."""

    count: tuple[int, int] = (1, 2)
    """Inclusive range of the number of area lights."""
    power_w: tuple[float, float] = (3.0, 20.0)
    """Range of each light's power at the bright level, watts."""
    height_m: tuple[float, float] = (0.9, 1.6)
    """Range of light heights above the table, metres."""
    size_m: tuple[float, float] = (0.2, 0.6)
    """Range of light edge lengths, metres."""
    ambient: tuple[float, float] = (0.05, 0.4)
    """Range of the world light's strength at the bright level (0 = dark room)."""
    levels: dict[str, float] = field(default_factory=lambda: {"bright": 0.7, "dark": 0.3})
    """Lighting level -> probability (normalised); one level with a positive weight is fixed.
    Levels: ``bright`` (the ranges above) and ``dark``."""
    dark_power_scale: float = 0.2
    """Area-light power at the dark level, as a fraction of the bright power."""
    dark_ambient_scale: float = 0.2
    """Uniform ambient and HDRI strength at the dark level, as a fraction of the bright."""
    hdri_probability: float = 0.3
    """Probability that the world light is a studio HDRI instead of the uniform ambient."""
    hdris: tuple[str, ...] = STUDIO_HDRIS
    """HDRIs to draw from, uniformly: names in bpy's studio lights or paths to images."""
    hdri_strength: tuple[float, float] = (0.1, 0.5)
    """Range of the HDRI's strength at the bright level (the images' sky is about 1-2)."""
    hdri_rotation_deg: tuple[float, float] = (0.0, 360.0)
    """Range of the HDRI's turn about the vertical, degrees."""

    def __post_init__(self) -> None:
        unknown = sorted(set(self.levels) - set(LIGHTING_LEVELS))
        if unknown:
            raise ValueError(f"unknown lighting level {unknown[0]!r} (known: {LIGHTING_LEVELS})")
        if any(p < 0 for p in self.levels.values()) or sum(self.levels.values()) <= 0:
            raise ValueError(f"levels needs probabilities >= 0, not all 0, got {self.levels}")
        if not 0.0 <= self.hdri_probability <= 1.0:
            raise ValueError(f"hdri_probability must be in [0, 1], got {self.hdri_probability}")
        if self.hdri_probability > 0 and not self.hdris:
            raise ValueError("hdri_probability > 0 needs at least one HDRI in hdris")
        for name in self.hdris:
            if "/" not in name and name not in STUDIO_HDRIS:
                raise ValueError(f"unknown studio HDRI {name!r} (known: {STUDIO_HDRIS})")
        if self.dark_power_scale < 0 or self.dark_ambient_scale < 0:
            raise ValueError("dark_power_scale and dark_ambient_scale must be >= 0")


def sample_lights(cfg: LightingConfig, rng: np.random.Generator) -> tuple[LightSpec, ...]:
    """Area lights at random positions above the table, facing its centre (bright level)."""
    n = int(rng.integers(cfg.count[0], cfg.count[1] + 1))
    lights = []
    for _ in range(n):
        xy = rng.uniform(-0.6, 0.6, 2)
        pos = (float(xy[0]), float(xy[1]), float(rng.uniform(*cfg.height_m)))
        power, size = float(rng.uniform(*cfg.power_w)), float(rng.uniform(*cfg.size_m))
        lights.append(LightSpec(pos, (0.0, 0.0, 0.0), power, size))
    return tuple(lights)


def sample_level(cfg: LightingConfig, rng: np.random.Generator) -> str:
    """The lighting level; draws from ``rng`` only when two or more levels are possible."""
    names = [k for k in LIGHTING_LEVELS if cfg.levels.get(k, 0.0) > 0]
    if len(names) == 1:
        return names[0]
    p = np.array([cfg.levels[k] for k in names], np.float64)
    return names[int(rng.choice(len(names), p=p / p.sum()))]


def sample_environment(cfg: LightingConfig, rng: np.random.Generator) -> EnvironmentSpec:
    """An HDRI world (bright level) with probability ``hdri_probability``, else none.

    Draws nothing when ``hdri_probability`` is 0.
    """
    if cfg.hdri_probability <= 0 or rng.uniform() >= cfg.hdri_probability:
        return EnvironmentSpec()
    name = cfg.hdris[int(rng.integers(len(cfg.hdris)))]
    strength = float(rng.uniform(*cfg.hdri_strength))
    rotation = float(rng.uniform(*cfg.hdri_rotation_deg))
    return EnvironmentSpec(hdri=name, strength=strength, rotation_deg=rotation)


def level_scales(cfg: LightingConfig, level: str) -> tuple[float, float]:
    """(area-light power scale, world-light scale) of ``level`` relative to ``bright``."""
    if level == "bright":
        return 1.0, 1.0
    if level == "dark":
        return cfg.dark_power_scale, cfg.dark_ambient_scale
    raise ValueError(f"unknown lighting level {level!r} (known: {LIGHTING_LEVELS})")


def at_level(spec: SceneSpec, cfg: LightingConfig, level: str) -> SceneSpec:
    """``spec`` relit at ``level``: light powers, ambient and HDRI strength rescaled from the
    scale of ``spec.lighting_level`` to that of ``level`` (same lights, HDRI and geometry)."""
    if level == spec.lighting_level:
        return spec
    p0, a0 = level_scales(cfg, spec.lighting_level)
    p1, a1 = level_scales(cfg, level)
    if p0 == 0 or a0 == 0:
        raise ValueError(f"cannot relight from a level with a zero scale ({spec.lighting_level})")
    lights = tuple(dataclasses.replace(li, power=li.power / p0 * p1) for li in spec.lights)
    env = dataclasses.replace(spec.environment, strength=spec.environment.strength / a0 * a1)
    return dataclasses.replace(
        spec,
        lights=lights,
        ambient=spec.ambient / a0 * a1,
        environment=env,
        lighting_level=level,
    )


def apply_level(
    cfg: LightingConfig,
    level: str,
    lights: tuple[LightSpec, ...],
    ambient: float,
    env: EnvironmentSpec,
) -> tuple[tuple[LightSpec, ...], float, EnvironmentSpec]:
    """Bright-level lights, ambient and environment scaled to ``level`` (bright: unchanged)."""
    if level == "bright":
        return lights, ambient, env
    p, a = level_scales(cfg, level)
    lights = tuple(dataclasses.replace(li, power=li.power * p) for li in lights)
    return lights, ambient * a, dataclasses.replace(env, strength=env.strength * a)
