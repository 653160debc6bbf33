"""YAML presets into frozen dataclasses: unknown keys and wrong types name key and file."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import pytest

from realdata.config import ConfigError, load_config, to_dict


@dataclass(frozen=True)
class Inner:
    rate: float = 0.1
    names: tuple[str, ...] = ("a",)


@dataclass(frozen=True)
class Outer:
    steps: int = 3
    inner: Inner = field(default_factory=Inner)


def test_loads_nested_yaml_and_overrides(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("steps: 5\ninner:\n  rate: 2\n  names: [x, y]\n")
    cfg = load_config(Outer, p, ["inner.rate=0.5"])
    assert cfg == Outer(steps=5, inner=Inner(rate=0.5, names=("x", "y")))
    assert isinstance(cfg.inner.rate, float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.steps = 1  # type: ignore[misc]
    assert load_config(Outer, None, []) == Outer()
    assert to_dict(cfg) == {"steps": 5, "inner": {"rate": 0.5, "names": ["x", "y"]}}


def test_unknown_key_names_key_and_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("inner:\n  rat: 2\n")
    with pytest.raises(ConfigError, match=r"bad.yaml\.inner: unknown key 'rat'"):
        load_config(Outer, p)


def test_mistyped_value_names_key_and_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("steps: many\n")
    with pytest.raises(ConfigError, match=r"bad.yaml\.steps: expected an integer"):
        load_config(Outer, p)
    with pytest.raises(ConfigError, match="unknown key 'stpes'"):
        load_config(Outer, None, ["stpes=4"])
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        load_config(Outer, None, ["steps"])


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml: config file not found"):
        load_config(Outer, tmp_path / "nope.yaml")
