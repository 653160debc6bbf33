"""The registry idiom: a read-only mapping whose lookup names the kind and the known names."""

from __future__ import annotations

import pytest

from model.completers import COMPLETERS
from model.network import ENCODERS
from realdata.registry import Registry, UnknownNameError
from realdata.sparsify import SPARSIFIERS
from synth.artifacts.models import ARTIFACT_MODELS
from synth.camera_models import CAMERA_PRESETS
from synth.parts import FAMILIES


def test_lookup_names_the_kind_and_the_known_names():
    r = Registry("colour", {"red": 1, "blue": 2})
    assert r["red"] == 1 and r.lookup("blue") == 2 and list(r) == ["red", "blue"]
    assert "red" in r and "green" not in r and len(r) == 2 and r.check("red") == "red"
    with pytest.raises(UnknownNameError) as err:
        r.lookup("green")
    assert str(err.value) == "unknown colour 'green'; known: blue, red"
    assert isinstance(err.value, ValueError) and isinstance(err.value, KeyError)
    with pytest.raises(UnknownNameError, match="unknown colour 'green'"):
        r["green"]
    with pytest.raises(TypeError):
        r["red"] = 3  # read-only


@pytest.mark.parametrize(
    "registry, kind",
    [
        (COMPLETERS, "completer"),
        (ENCODERS, "encoder"),
        (FAMILIES, "part family"),
        (CAMERA_PRESETS, "camera preset"),
        (ARTIFACT_MODELS, "artifact model"),
        (SPARSIFIERS, "sparsifier"),
    ],
)
def test_every_registry_is_one(registry, kind):
    assert isinstance(registry, Registry) and registry.kind == kind and len(registry) >= 2
    with pytest.raises(UnknownNameError, match=f"unknown {kind} 'nope'; known: "):
        registry.lookup("nope")
