"""The render pipeline: a broken scene is reported and skipped, a rerun repairs the batch."""

from __future__ import annotations

import json

import pytest

import synth.render as render_mod
from realdata.config import load_config
from realdata.frames import read_manifest
from synth.render import SynthConfig, render_batch, scene_split


def test_scene_split_spreads_the_val_fraction_evenly():
    splits = [scene_split(k, 0.2) for k in range(20)]
    assert splits.count("val") == 4
    assert all(scene_split(k, 0.0) == "train" for k in range(5))


@pytest.mark.blender
def test_broken_scene_is_reported_skipped_and_retried(tmp_path, monkeypatch, capsys):
    cfg = load_config(SynthConfig, "configs/synth/tiny.yaml")
    real_render = render_mod.render_scene

    def failing(spec, *args, **kwargs):
        if spec.index == 1:
            raise RuntimeError("simulated Blender crash")
        return real_render(spec, *args, **kwargs)

    monkeypatch.setattr(render_mod, "render_scene", failing)
    summary = render_batch(cfg, tmp_path, scenes=3, seed=0, workers=0)
    assert summary["rendered"] == 2 and [f["index"] for f in summary["failed"]] == [1]
    assert (
        "scene      1: FAILED, skipped: RuntimeError: simulated Blender crash"
        in capsys.readouterr().err
    )
    errors = [json.loads(ln) for ln in (tmp_path / "errors.jsonl").read_text().splitlines()]
    assert errors[0]["scene"] == "scene_000001" and "simulated" in errors[0]["error"]
    assert {r.scene for r in read_manifest(tmp_path)} == {"scene_000000", "scene_000002"}

    monkeypatch.setattr(render_mod, "render_scene", real_render)
    again = render_batch(cfg, tmp_path, scenes=3, seed=0, workers=0)
    assert again["rendered"] == 1 and again["skipped"] == 2 and not again["failed"]
    assert len(read_manifest(tmp_path)) == 12
