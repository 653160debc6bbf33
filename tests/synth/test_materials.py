"""Material and table presets, table textures, lighting levels and HDRIs in the sampler."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from realdata.config import ConfigError, from_dict
from synth.lighting import STUDIO_HDRIS, LightingConfig, at_level
from synth.materials import (
    MATERIAL_PRESETS,
    TABLE_PRESETS,
    MaterialPreset,
    sample_material,
    sample_texture,
)
from synth.sampler import SceneConfig, sample_scene
from synth.scenes import TEXTURE_KINDS, EnvironmentSpec, SceneSpec, TextureSpec

PART_PRESETS = {
    "steel",
    "brushed_stainless",
    "aluminium",
    "copper",
    "brass",
    "chrome",
    "zinc_plated",
    "black_oxide",
    "painted_metal",
    "plastic",
    "painted",
}
NEW_PARTS = ["brushed_stainless", "zinc_plated", "black_oxide", "painted_metal", "plastic"]
ALL_ON = {
    "tables": ["white", "blue", "metal", "textured"],
    "textures": {"probability": 0.5},
    "parts": {"materials": NEW_PARTS, "count": [1, 2]},
    "lighting": {"levels": {"bright": 0.5, "dark": 0.5}, "hdri_probability": 0.7},
}


def _plain(levels=None) -> SceneConfig:
    """The defaults with every new option off: bright only, no HDRI, the paper's tables."""
    return from_dict(
        SceneConfig,
        {
            "tables": ["white", "blue", "metal"],
            "lighting": {"levels": levels or {"bright": 1.0}, "hdri_probability": 0.0},
        },
        "plain",
    )


def _range(r):
    return (r, r) if isinstance(r, int | float) else r


def test_presets_are_complete_with_unique_positive_ids():
    assert set(MATERIAL_PRESETS) == PART_PRESETS
    assert set(TABLE_PRESETS) == {"white", "blue", "metal", "textured"}
    ids = [p.material_id for p in [*MATERIAL_PRESETS.values(), *TABLE_PRESETS.values()]]
    assert len(set(ids)) == len(ids) and min(ids) > 0 and max(ids) < 2**16
    # The first six part presets and the three tables keep their ids (README figures).
    old = {"steel": 1, "aluminium": 2, "chrome": 3, "brass": 4, "copper": 5, "painted": 6}
    assert {k: MATERIAL_PRESETS[k].material_id for k in old} == old
    assert [TABLE_PRESETS[k].material_id for k in ("white", "blue", "metal")] == [10, 11, 12]


@pytest.mark.parametrize("name", sorted(PART_PRESETS | set(TABLE_PRESETS)))
def test_draws_stay_in_the_preset_ranges(name):
    preset = MATERIAL_PRESETS.get(name) or TABLE_PRESETS[name]
    ranges = {
        "metallic": _range(preset.metallic),
        "roughness": preset.roughness,
        "anisotropy": preset.anisotropy,
        "anisotropic_rotation": preset.anisotropic_rotation,
        "coat": preset.coat,
        "coat_roughness": preset.coat_roughness,
    }
    for lo, hi in ranges.values():
        assert 0.0 <= lo <= hi <= 1.0
    assert np.all(np.array(preset.color_low) <= preset.color_high)
    rng = np.random.default_rng(1)
    for _ in range(50):
        m = sample_material(name, preset, rng)
        assert m.name == name and m.material_id == preset.material_id
        assert np.all(np.array(m.base_color) >= preset.color_low)
        assert np.all(np.array(m.base_color) <= preset.color_high)
        for field, (lo, hi) in ranges.items():
            assert lo <= getattr(m, field) <= hi, field


def test_new_presets_model_their_finish():
    rng = np.random.default_rng(0)
    draw = {k: sample_material(k, MATERIAL_PRESETS[k], rng) for k in PART_PRESETS}
    assert MATERIAL_PRESETS["brushed_stainless"].anisotropy[0] > 0
    assert draw["brushed_stainless"].anisotropy > 0 and draw["brushed_stainless"].metallic == 1
    assert all(draw[k].anisotropy == 0 for k in PART_PRESETS - {"brushed_stainless"})
    assert draw["painted_metal"].coat >= 0.8 and 0 < draw["painted_metal"].metallic < 1
    assert draw["plastic"].metallic == 0 and draw["plastic"].coat == 0
    assert max(draw["black_oxide"].base_color) < 0.1 and draw["black_oxide"].metallic == 1
    zinc = draw["zinc_plated"].base_color
    assert zinc[2] > zinc[0] and draw["zinc_plated"].metallic == 1  # bluish


def test_old_presets_draw_only_colour_and_roughness():
    """Their draws are unchanged: the same generator state after a draw as two uniforms."""
    for name in ["steel", "aluminium", "chrome", "brass", "copper", "painted"]:
        a, b = np.random.default_rng(5), np.random.default_rng(5)
        m = sample_material(name, MATERIAL_PRESETS[name], a)
        preset = MATERIAL_PRESETS[name]
        color = tuple(float(c) for c in b.uniform(preset.color_low, preset.color_high))
        assert m.base_color == color and m.roughness == float(b.uniform(*preset.roughness))
        assert a.uniform() == b.uniform()
        assert (m.anisotropy, m.anisotropic_rotation, m.coat) == (0.0, 0.0, 0.0)


def test_a_range_on_one_preset_draws_it():
    preset = MaterialPreset(99, (0.5, 0.5, 0.5), (0.5, 0.5, 0.5), (0.2, 0.4), (0.1, 0.1), (0, 1))
    m = sample_material("x", preset, np.random.default_rng(0))
    assert 0.2 < m.metallic < 0.4 and m.roughness == 0.1 and 0 < m.anisotropy < 1


def test_textures():
    rng = np.random.default_rng(3)
    kinds = [k for k in TEXTURE_KINDS if k != "none"]
    seen = set()
    for _ in range(40):
        t = sample_texture(tuple(kinds), (3.0, 40.0), TABLE_PRESETS["textured"], rng)
        seen.add(t.kind)
        assert 3.0 <= t.scale <= 8 * 40.0 and 0 <= t.seed < 1000 and 0 <= t.rotation_deg < 360
    assert seen == set(kinds)
    with pytest.raises(ValueError, match="unknown texture kind 'plaid'"):
        TextureSpec(kind="plaid")
    with pytest.raises(ConfigError, match="unknown texture kind 'none'"):
        from_dict(SceneConfig, {"textures": {"kinds": ["none"]}}, "test.yaml")


def test_spec_with_every_new_option_round_trips_through_json():
    cfg = from_dict(SceneConfig, ALL_ON, "test.yaml")
    specs = [sample_scene(cfg, 2, k) for k in range(16)]
    for spec in specs:
        assert SceneSpec.from_json(spec.to_json()) == spec
    # Every new option was drawn somewhere in these scenes.
    assert {s.lighting_level for s in specs} == {"bright", "dark"}
    assert any(s.environment.hdri for s in specs) and not all(s.environment.hdri for s in specs)
    assert {s.table.material.name for s in specs} == {"white", "blue", "metal", "textured"}
    assert all(s.table.texture.kind != "none" for s in specs if s.table.material.name == "textured")
    assert any(s.table.texture.kind != "none" for s in specs if s.table.material.name == "white")
    materials = {o.material.name for s in specs for o in s.objects}
    assert len(materials) >= 3 and materials <= set(NEW_PARTS)
    for s in specs:
        if s.environment.hdri:
            assert s.environment.hdri in STUDIO_HDRIS and s.ambient == 0.0
            assert 0 < s.environment.strength <= 0.5 and 0 <= s.environment.rotation_deg < 360


def test_old_json_loads_with_neutral_new_fields():
    spec = sample_scene(_plain(), 0, 1)
    d = spec.to_dict()
    for key in ("environment", "lighting_level"):
        del d[key]
    del d["table"]["texture"]
    for obj in [d["table"], *d["objects"]]:
        for key in ("anisotropy", "anisotropic_rotation", "coat", "coat_roughness"):
            del obj["material"][key]
    old = SceneSpec.from_json(json.dumps(d))
    assert old == spec
    assert old.environment == EnvironmentSpec() and old.lighting_level == "bright"
    assert old.table.texture.kind == "none"


def test_new_options_keep_the_scene_and_only_add_to_it():
    """Turning on levels, HDRIs and table textures keeps each scene's parts, views, lights."""
    base = from_dict(
        SceneConfig,
        {
            "parts": {"count": [1, 2]},
            "tables": ["white", "blue", "metal", "textured"],
            "lighting": {"levels": {"bright": 1.0}, "hdri_probability": 0.0},
        },
        "test.yaml",
    )
    on = from_dict(
        SceneConfig,
        {
            "parts": {"count": [1, 2]},
            "textures": {"probability": 1.0},
            "lighting": {"levels": {"bright": 0.5, "dark": 0.5}, "hdri_probability": 0.5},
        },
        "test.yaml",
    )
    for k in range(8):
        a, b = sample_scene(base, 4, k), sample_scene(on, 4, k)
        assert a.objects == b.objects and a.views == b.views
        assert a.table.material == b.table.material and b.table.texture.kind != "none"
        assert [li.position for li in a.lights] == [li.position for li in b.lights]
        dark = b.lighting_level == "dark"
        power = on.lighting.dark_power_scale if dark else 1.0
        ambient = on.lighting.dark_ambient_scale if dark else 1.0
        assert [li.power for li in b.lights] == pytest.approx([li.power * power for li in a.lights])
        assert b.ambient == (0.0 if b.environment.hdri else pytest.approx(a.ambient * ambient))


def test_fixed_dark_level_and_relighting():
    cfg = _plain({"dark": 1.0})
    bright = sample_scene(_plain(), 0, 3)
    dark = sample_scene(cfg, 0, 3)
    assert dark.lighting_level == "dark"
    assert dark.objects == bright.objects and dark.views == bright.views  # no extra draw
    assert dark.ambient == pytest.approx(bright.ambient * cfg.lighting.dark_ambient_scale)
    back = at_level(dark, cfg.lighting, "bright")
    assert back.lighting_level == "bright" and back.ambient == pytest.approx(bright.ambient)
    assert [li.power for li in back.lights] == pytest.approx([li.power for li in bright.lights])
    assert dataclasses.replace(back, lights=bright.lights, ambient=bright.ambient) == bright
    assert at_level(dark, cfg.lighting, "dark") is dark


@pytest.mark.parametrize(
    ("lighting", "match"),
    [
        ({"levels": {"dim": 1.0}}, "unknown lighting level 'dim'"),
        ({"levels": {"bright": 0.0}}, "not all 0"),
        ({"hdri_probability": 1.5}, "hdri_probability must be in"),
        ({"hdri_probability": 0.5, "hdris": []}, "at least one HDRI"),
        ({"hdris": ["studio.hdr"]}, "unknown studio HDRI 'studio.hdr'"),
    ],
)
def test_bad_lighting_config_is_an_error(lighting, match):
    with pytest.raises(ConfigError, match=match):
        from_dict(LightingConfig, lighting, "test.yaml")


def test_unknown_table_is_an_error():
    with pytest.raises(ConfigError, match="unknown table 'wood'"):
        from_dict(SceneConfig, {"tables": ["wood"]}, "test.yaml")
