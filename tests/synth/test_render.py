"""The render pipeline: a broken scene is reported and skipped, a rerun repairs the batch."""

from __future__ import annotations

import json

import numpy as np
import pytest

import synth.render as render_mod
from realdata.config import load_config
from realdata.frames import read_manifest
from realdata.splits import even_split
from synth.render import SynthConfig, render_batch


def test_scene_split_spreads_the_val_fraction_evenly():
    splits = [even_split(k, 0.2) for k in range(20)]
    assert splits.count("val") == 4
    assert all(even_split(k, 0.0) == "train" for k in range(5))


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
    err = capsys.readouterr().err
    assert "scene_000001: attempt 1 failed, retrying: RuntimeError: simulated Blender crash" in err
    assert "scene_000001: FAILED after 2 attempts, skipped" in err
    errors = [json.loads(ln) for ln in (tmp_path / "failures.jsonl").read_text().splitlines()]
    assert errors[0]["scene"] == "scene_000001" and "simulated" in errors[0]["error"]
    assert errors[0]["attempts"] == 2
    assert {r.scene for r in read_manifest(tmp_path)} == {"scene_000000", "scene_000002"}

    monkeypatch.setattr(render_mod, "render_scene", real_render)
    again = render_batch(cfg, tmp_path, scenes=3, seed=0, workers=0)
    assert again["rendered"] == 1 and again["skipped"] == 2 and not again["failed"]
    assert len(read_manifest(tmp_path)) == 12


def _frame_bytes(root, names=("depth_gt.png", "instance.png", "rgb.png", "depth_raw.png")):
    out = {}
    for rec in read_manifest(root):
        for key in ("depth_gt", "instance", "rgb", "depth_raw"):
            out[(rec.id, key)] = (root / rec.paths[key]).read_bytes()
        out[(rec.scene, "scene.json")] = (root / "scenes" / rec.scene / "scene.json").read_bytes()
    return out


@pytest.mark.blender
def test_crashed_and_hung_workers_are_retried_then_recorded(tmp_path, monkeypatch, capsys):
    cfg = load_config(SynthConfig, "configs/synth/tiny.yaml")
    monkeypatch.setenv("METALDEPTH_FAULT_SCENES", "1:crash,2:hang")
    summary = render_batch(cfg, tmp_path, scenes=3, seed=0, workers=2, timeout_s=8)
    err = capsys.readouterr().err
    assert summary["rendered"] == 1 and sorted(f["index"] for f in summary["failed"]) == [1, 2]
    assert "scene_000001: attempt 1 failed, retrying: worker process died" in err
    assert "scene_000002: FAILED after 2 attempts, skipped: timed out after 8 s" in err
    failures = {
        json.loads(ln)["scene"] for ln in (tmp_path / "failures.jsonl").read_text().splitlines()
    }
    assert failures == {"scene_000001", "scene_000002"}
    assert {r.scene for r in read_manifest(tmp_path)} == {"scene_000000"}


@pytest.mark.blender
def test_shards_and_worker_counts_give_the_same_batch(tmp_path):
    cfg = load_config(SynthConfig, "configs/synth/tiny.yaml")
    render_batch(cfg, tmp_path / "one", scenes=4, seed=5, workers=1)
    for i in range(2):  # two shards into one folder
        render_batch(cfg, tmp_path / "sharded", scenes=4, seed=5, workers=2, shard=(i, 2))
    a, b = _frame_bytes(tmp_path / "one"), _frame_bytes(tmp_path / "sharded")
    assert len(a) == 4 * 4 * 4 + 4 and a == b
    cam = json.loads(next((tmp_path / "one" / "scenes").glob("*/view_00/camera.json")).read_text())
    T_rgb = np.array(cam["T_world_cam"])
    T_left, T_right = (
        np.array(cam["sensor"]["T_world_ir_left"]),
        np.array(cam["sensor"]["T_world_ir_right"]),
    )
    baseline = np.linalg.inv(T_left) @ T_right
    np.testing.assert_allclose(baseline[:3, 3], [cam["sensor"]["baseline_m"], 0, 0], atol=1e-12)
    offset = np.linalg.inv(T_rgb) @ T_left  # D415: the colour camera is 15 mm left of it
    np.testing.assert_allclose(offset[:3, 3], [0.01506, 0, 0], atol=1e-9)
    # Every frame's manifest line carries its scene's objects and material names.
    for rec in read_manifest(tmp_path / "one"):
        desc = json.loads((tmp_path / "one" / "scenes" / rec.scene / "scene.json").read_text())
        kinds = {o["mesh"]["kind"] for o in desc["objects"]}
        assert rec.labels["objects"] == sorted(kinds)
        mats = {str(o["material"]["material_id"]): o["material"]["name"] for o in desc["objects"]}
        mats[str(desc["table"]["material"]["material_id"])] = desc["table"]["material"]["name"]
        assert rec.labels["materials"] == mats


@pytest.mark.blender
def test_ray_local_cluster_renders_the_same_batch_as_the_process_pool(tmp_path):
    ray = pytest.importorskip("ray")
    cfg = load_config(SynthConfig, "configs/synth/tiny.yaml")
    render_batch(cfg, tmp_path / "pool", scenes=2, seed=9, workers=2)
    try:
        summary = render_batch(
            cfg, tmp_path / "ray", scenes=2, seed=9, workers=2, ray_address="auto"
        )
    finally:
        ray.shutdown()
    assert summary["rendered"] == 2 and not summary["failed"]
    assert _frame_bytes(tmp_path / "pool") == _frame_bytes(tmp_path / "ray")


@pytest.mark.blender
def test_killed_render_resumes_to_the_uninterrupted_batch(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    cfg = load_config(SynthConfig, "configs/synth/tiny.yaml")
    render_batch(cfg, tmp_path / "whole", scenes=3, seed=2, workers=1)
    cmd = [str(Path(sys.executable).parent / "synth"), "render", "--config",
           "configs/synth/tiny.yaml", "--out", str(tmp_path / "killed"), "--scenes", "3",
           "--seed", "2", "--workers", "1"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    manifest = tmp_path / "killed" / "frames.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if manifest.exists() and manifest.read_text().count("\n") >= 4:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the parent and its Blender worker, mid-batch
    proc.wait()
    partial = read_manifest(tmp_path / "killed")
    assert 4 <= len(partial) < 12, "killed after the first scene and before the last"
    again = render_batch(cfg, tmp_path / "killed", scenes=3, seed=2, workers=1)
    assert again["skipped"] >= 1 and not again["failed"]
    assert _frame_bytes(tmp_path / "killed") == _frame_bytes(tmp_path / "whole")
