"""Real training for a few dozen steps on frames made by the test; exact resume; evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from model.evaluate import evaluate
from model.network import ModelConfig
from model.train import OptimConfig, TrainConfig, read_log, train


def _cfg(steps: int) -> TrainConfig:
    """The trainer at a quarter width (its checkpoints a sixteenth of the full network's)."""
    return TrainConfig(
        model=ModelConfig(width=0.25),
        optim=OptimConfig(steps=steps, batch_size=4, lr=2e-3, warmup_steps=3),
        log_every=5,
        checkpoint_every=5,
    )


def test_training_lowers_the_masked_loss(toy_dataset, tmp_path):
    summary = train(_cfg(40), toy_dataset, tmp_path / "run", device="cpu")
    losses = [r["loss"] for r in read_log(tmp_path / "run")]
    assert summary["step"] == 40 and len(losses) == 40
    assert np.mean(losses[-5:]) < 0.8 * np.mean(losses[:5])
    cfg_text = (tmp_path / "run" / "config.yaml").read_text()
    assert "package_version" in cfg_text and "steps: 40" in cfg_text


def test_killed_run_resumes_to_the_same_loss_curve(toy_dataset, tmp_path):
    train(_cfg(10), toy_dataset, tmp_path / "full", device="cpu")
    train(_cfg(10), toy_dataset, tmp_path / "killed", device="cpu", max_steps=5)
    train(_cfg(10), toy_dataset, tmp_path / "killed", device="cpu")
    full = [r["loss"] for r in read_log(tmp_path / "full")]
    resumed = [r["loss"] for r in read_log(tmp_path / "killed")]
    assert len(resumed) == 10
    np.testing.assert_allclose(resumed, full, rtol=1e-5, atol=1e-7)


def test_evaluate_writes_metrics_report_and_figures(toy_dataset, tmp_path):
    train(_cfg(5), toy_dataset, tmp_path / "run", device="cpu")
    res = evaluate(
        tmp_path / "run" / "checkpoints" / "last.pt",
        toy_dataset,
        tmp_path / "eval",
        split="val",
        device="cpu",
        figures=2,
    )
    assert res["frames"] == 4
    saved = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert set(saved["methods"]) == {
        "input",
        "nearest",
        "telea",
        "ip_basic",
        "joint_bilateral",
        "colorization",
        "network",
    }
    holes = saved["methods"]["input"]["all"]["holes"]["pooled"]
    # the raw input has no depth on holes: its MAE there is the mean true depth
    assert holes["MAE"] == pytest.approx(holes["MAE"]) and holes["MAE"] > 0.5
    assert saved["methods"]["nearest"]["all"]["holes"]["pooled"]["MAE"] < holes["MAE"]
    report = (tmp_path / "eval" / "report.md").read_text()
    assert "| network | holes |" in report and len(saved["figures"]) == 2
    assert all((tmp_path / "eval" / p).is_file() for p in saved["figures"])


def test_missing_checkpoint_is_named(toy_dataset, tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.pt: checkpoint not found"):
        evaluate(tmp_path / "nope.pt", toy_dataset, tmp_path / "eval", device="cpu")


def test_broken_frame_is_reported_and_skipped(toy_dataset, tmp_path, capsys):
    from model.data import FrameDataset

    bad = next((toy_dataset / "scenes" / "scene_000").glob("view_00/depth_raw.png"))
    bad.write_bytes(b"garbage")
    ds = FrameDataset(toy_dataset, split="train")
    assert len(ds) == 3 and ds.skipped[0][0] == "scene_000/view_00"
    assert str(bad) in capsys.readouterr().err


def test_resuming_with_another_config_is_refused(toy_dataset, tmp_path):
    train(_cfg(2), toy_dataset, tmp_path / "run", device="cpu")
    with pytest.raises(ValueError, match="holds a run with another config"):
        train(_cfg(3), toy_dataset, tmp_path / "run", device="cpu")


def test_dataset_order_does_not_depend_on_manifest_order(toy_dataset):
    from model.data import FrameDataset

    a = FrameDataset(toy_dataset, split="train")
    manifest = toy_dataset / "frames.jsonl"
    lines = manifest.read_text().splitlines()
    manifest.write_text("\n".join(reversed(lines)) + "\n")
    b = FrameDataset(toy_dataset, split="train")
    assert [r.id for r in a.records] == [r.id for r in b.records]
    assert all(torch.equal(a[i]["depth_raw"], b[i]["depth_raw"]) for i in range(len(a)))


def test_checkpoints_hold_every_state_and_best_follows_the_score(toy_dataset, tmp_path):
    from model.checkpoint import load_checkpoint
    from model.train import EvalConfig

    cfg = TrainConfig(
        model=ModelConfig(width=0.25),  # five checkpoints: ~11 MB each, not ~180
        optim=OptimConfig(steps=6, batch_size=2, lr=2e-3, warmup_steps=1),
        eval=EvalConfig(every=2, max_frames=2),
        checkpoint_every=3,
        keep_every=2,
        tensorboard=True,
    )
    seen = []

    def hook(state):
        # the resolved config is on disk before the first step ends
        seen.append((state.step, (tmp_path / "run" / "config.yaml").is_file()))

    train(cfg, toy_dataset, tmp_path / "run", device="cpu", hooks=[hook])
    assert seen[0] == (1, True) and len(seen) == 6
    run = tmp_path / "run"
    last = load_checkpoint(run / "checkpoints" / "last.pt")
    assert {"model", "optimizer", "scheduler", "scaler", "rng_cpu", "best_score"} <= set(last)
    assert last["step"] == 6
    # the training frames' pixel scale, for inference on other cameras (toy: 64 px, fx 0.9 w)
    assert last["pixel_scale"] == {"width": 64, "fx": pytest.approx(57.6)}
    evals = read_log(run, "eval.jsonl")
    assert [e["step"] for e in evals] == [2, 4, 6]
    best = min(evals, key=lambda e: e["score"])
    assert load_checkpoint(run / "checkpoints" / "best.pt")["step"] == best["step"]
    assert last["best_step"] == best["step"]
    assert sorted(p.name for p in (run / "checkpoints").glob("step_*.pt")) == [
        "step_0000002.pt",
        "step_0000004.pt",
        "step_0000006.pt",
    ]
    assert list((run / "tensorboard").glob("events.out.tfevents.*"))
    assert "synthetic" in evals[0]["domains"]


def test_early_stopping_stops_after_patience_evaluations(toy_dataset, tmp_path):
    from model.network import ModelConfig
    from model.train import EvalConfig

    # lr ~0 and GroupNorm (no running statistics): the score cannot improve after the first

    cfg = TrainConfig(
        model=ModelConfig(norm="group", width=0.25),
        optim=OptimConfig(steps=20, batch_size=2, lr=1e-12, warmup_steps=1),
        eval=EvalConfig(every=1, max_frames=1, patience=2),
        tensorboard=False,
    )
    summary = train(cfg, toy_dataset, tmp_path / "run", device="cpu")
    assert summary["early_stopped"] and summary["step"] == 3


def test_parts_region_without_parts_falls_back_to_holes_with_a_warning(
    toy_dataset, tmp_path, capsys
):
    from model.network import ModelConfig
    from model.train import EvalConfig

    # the toy frames have no instance pass: parts_holes is empty, so no score would ever be
    # finite and no best checkpoint written
    cfg = TrainConfig(
        model=ModelConfig(width=0.25),
        optim=OptimConfig(steps=2, batch_size=2, lr=1e-3, warmup_steps=1),
        eval=EvalConfig(every=1, max_frames=1, region="parts_holes"),
        tensorboard=False,
    )
    train(cfg, toy_dataset, tmp_path / "run", device="cpu")
    assert "eval.region 'parts_holes' is empty" in capsys.readouterr().err
    evals = read_log(tmp_path / "run", "eval.jsonl")
    assert all(e["region"] == "holes" and np.isfinite(e["score"]) for e in evals)
    assert (tmp_path / "run" / "checkpoints" / "best.pt").is_file()


def test_time_budget_drives_the_schedule_and_the_stop(toy_dataset, tmp_path):
    import time

    from model.network import ModelConfig

    cfg = TrainConfig(
        model=ModelConfig(width=0.25),
        optim=OptimConfig(steps=10**5, batch_size=2, lr=1e-3, warmup_steps=2, time_budget_s=3.0),
        tensorboard=False,
        checkpoint_every=10**6,
    )
    t0 = time.perf_counter()
    summary = train(cfg, toy_dataset, tmp_path / "run", "cpu", hooks=[lambda s: time.sleep(0.2)])
    wall = time.perf_counter() - t0
    steps, spent = summary["step"], summary["train_seconds"]
    assert 3 < steps < 10**5 and 3.0 <= spent < 3.0 + spent / (steps - 1) * 2
    assert wall > spent + 0.2 * steps  # hooks (like evaluations) are not training time
    lrs = [r["lr"] for r in read_log(tmp_path / "run")]
    assert lrs[0] < lrs[1] and max(lrs) <= 1e-3
    after = lrs[cfg.optim.warmup_steps :]
    assert all(b <= a for a, b in zip(after, after[1:], strict=False))  # cosine over the time
    assert after[-1] < 0.2e-3  # the budget's end is the cosine's end


def _material_dataset(root, labelled: bool):
    """Two val frames of the toy whose top rows are material 1 and the rest 10; the names in
    the manifest (``labelled``) or only in scene.json (a dataset written before labels)."""
    from realdata.camera import CameraInfo, Intrinsics
    from realdata.frames import SYNTHETIC_DEPTH_SCALE, DatasetWriter, write_scene_json
    from realdata.toy import toy_view

    rng = np.random.default_rng(2)
    w, h = 64, 48
    writer = DatasetWriter(root, name="mat", domain="synthetic")
    intr = Intrinsics(fx=57.6, fy=57.6, cx=31.5, cy=23.5, width=w, height=h)
    material = np.full((h, w), 10, np.uint16)
    material[:16] = 1
    desc = {
        "table": {"material": {"name": "white", "material_id": 10}},
        "objects": [{"mesh": {"kind": "washer"}, "material": {"name": "steel", "material_id": 1}}],
    }
    labels = {"objects": ["washer"], "materials": {"1": "steel", "10": "white"}}
    for v in range(2):
        rgb, gt, raw = toy_view(rng, w, h)
        if not labelled:
            write_scene_json(root, "scene_000", desc)
        writer.add_view(
            scene="scene_000",
            view=f"view_{v:02d}",
            split="val",
            rgb=rgb,
            depth_raw=raw,
            depth_gt=gt,
            camera=CameraInfo(intr, np.eye(4), SYNTHETIC_DEPTH_SCALE),
            extras={"material": material},
            labels=labels if labelled else None,
        )
    return root


def test_evaluate_groups_by_the_frames_material_names(toy_dataset, tmp_path):
    train(_cfg(2), toy_dataset, tmp_path / "run", device="cpu")
    ckpt = tmp_path / "run" / "checkpoints" / "last.pt"
    got = {}
    for labelled in (True, False):
        data = _material_dataset(tmp_path / f"mat_{labelled}", labelled)
        res = evaluate(ckpt, data, tmp_path / f"ev_{labelled}", device="cpu", figures=0,
                       baselines=("input",))  # fmt: skip
        groups = res["methods"]["input"]
        assert {"material:steel", "material:white"} <= set(groups)
        assert 0 < groups["material:steel"]["all"]["pixels"] <= 2 * 16 * 64
        got[labelled] = {g: groups[g]["all"]["pooled"]["MAE"] for g in groups}
    assert got[True] == got[False]


def test_a_run_that_did_not_learn_is_named_and_a_batchnorm_mix_gets_a_hint():
    from model.hooks import fill_warnings, mixing_hint

    fill = {"holes_MAE": 0.02}
    stuck = [{"holes_MAE": 0.0201, "fill": fill}, {"holes_MAE": 0.0199, "fill": fill}]
    assert "never left its fill in 2 evaluation(s)" in fill_warnings(stuck)[0]
    assert "never beat its fill" in fill_warnings([{"holes_MAE": 0.03, "fill": fill}])[0]
    assert fill_warnings([{"holes_MAE": 0.01, "fill": fill}]) == []
    hint = mixing_hint(["real", "nyuv2", "real"], "batch")
    assert len(hint) == 1 and "nyuv2, real under BatchNorm" in hint[0]
    assert "model.norm=group" in hint[0]
    assert mixing_hint(["real", "nyuv2"], "group") == [] and mixing_hint(["real"], "batch") == []


@pytest.mark.parametrize(
    ("fill", "w_base"),
    [
        ("nearest|joint_bilateral", 0.0),
        ("nearest|telea|joint_bilateral", 0.0),
        ("nearest|telea|joint_bilateral", 0.5),
    ],
)
def test_a_choice_of_fills_trains_its_gate_and_evaluates(toy_dataset, tmp_path, fill, w_base):
    """``nearest|joint_bilateral`` (a pair) and a choice of three, the latter also with the
    base term: the samples carry every fill, the gate channels of the head learn, the run's
    validation reports the fills' mean as its fill, evaluation runs."""
    import dataclasses

    from model.checkpoint import load_network
    from model.losses import LossConfig

    pair = ModelConfig(width=0.25, fill=fill, inputs=("rgb", "depth", "mask", "spread"))
    cfg = dataclasses.replace(_cfg(10), model=pair, loss=LossConfig(w_base=w_base))
    train(cfg, toy_dataset, tmp_path / "run", device="cpu")
    logged = read_log(tmp_path / "run")
    assert all(("loss_base" in r) == (w_base > 0) for r in logged)
    if w_base:  # the total is pred + w * base; a single fill refuses the term
        r = logged[-1]
        assert r["loss"] == pytest.approx(r["loss_pred"] + w_base * r["loss_base"], rel=1e-5)
        with pytest.raises(ValueError, match=r"w_base > 0 .* a choice of fills"):
            dataclasses.replace(cfg, model=ModelConfig(width=0.25))
    best = tmp_path / "run" / "checkpoints" / "last.pt"
    head = load_network(best, "cpu").head
    k = fill.count("|") + 1
    assert head.out_channels == k
    assert all(head.weight[g].abs().max() > 0 for g in range(1, k))  # every gate moved
    res = evaluate(best, toy_dataset, tmp_path / "eval", split="val", device="cpu", figures=0)
    net_holes = res["methods"]["network"]["all"]["holes"]["pooled"]["MAE"]
    nearest = res["methods"]["nearest"]["all"]["holes"]["pooled"]["MAE"]
    assert res["frames"] == 4 and np.isfinite(net_holes) and net_holes < 2 * nearest


def test_init_from_starts_from_a_checkpoints_weights_and_refuses_another_network(
    toy_dataset, tmp_path
):
    from dataclasses import replace

    first = train(_cfg(40), toy_dataset, tmp_path / "first", device="cpu")
    ckpt = str(tmp_path / "first" / "checkpoints" / "last.pt")
    fresh = train(_cfg(1), toy_dataset, tmp_path / "fresh", device="cpu")
    tuned = train(replace(_cfg(1), init_from=ckpt), toy_dataset, tmp_path / "tuned", "cpu")
    # the same first batch (same seed) and val frames: the trained start scores as its source
    assert tuned["first_loss"] < 0.8 * fresh["first_loss"]
    assert tuned["best_score"] < 0.85 * fresh["best_score"]
    assert abs(tuned["best_score"] - first["best_score"]) < 0.05 * first["best_score"]
    assert f"init_from: {ckpt}" in (tmp_path / "tuned" / "config.yaml").read_text()
    wider = replace(_cfg(1), model=ModelConfig(width=0.5), init_from=ckpt)
    with pytest.raises(ValueError, match=r"last\.pt: init_from holds another network.*width"):
        train(wider, toy_dataset, tmp_path / "wider", device="cpu")
    # another fill of as many channels: the same network, fine-tuned onto it
    telea = replace(_cfg(1), model=replace(_cfg(1).model, fill="telea"))
    train(telea, toy_dataset, tmp_path / "fresh_telea", device="cpu")
    other_fill = replace(telea, init_from=ckpt)
    train(other_fill, toy_dataset, tmp_path / "refilled", device="cpu")
    from model.checkpoint import load_checkpoint

    def weights(run: str) -> torch.Tensor:
        sd = load_checkpoint(tmp_path / run / "checkpoints" / "last.pt")["model"]
        return torch.cat([v.flatten().float() for k, v in sorted(sd.items()) if "weight" in k])

    moved, apart = (weights(r) - weights("first") for r in ("refilled", "fresh_telea"))
    assert moved.norm() < 0.1 * apart.norm()  # one step from first's weights, not fresh ones
    two = replace(_cfg(1).model, fill="nearest|telea", inputs=("rgb", "depth", "mask", "spread"))
    pair = replace(other_fill, model=two)
    with pytest.raises(ValueError, match=r"init_from holds another network.*fill"):
        train(pair, toy_dataset, tmp_path / "pair", device="cpu")
    missing = replace(_cfg(1), init_from=str(tmp_path / "nowhere.pt"))
    with pytest.raises(FileNotFoundError, match="nowhere.pt: checkpoint not found"):
        train(missing, toy_dataset, tmp_path / "missing", device="cpu")
    assert not (tmp_path / "wider").exists() and not (tmp_path / "missing").exists()


def test_freeze_norm_stats_keeps_the_init_networks_batchnorm_statistics(toy_dataset, tmp_path):
    from dataclasses import replace

    from model.checkpoint import load_checkpoint

    train(_cfg(5), toy_dataset, tmp_path / "first", device="cpu")
    ckpt = str(tmp_path / "first" / "checkpoints" / "last.pt")
    base = replace(_cfg(5), init_from=ckpt)
    train(base, toy_dataset, tmp_path / "moving", device="cpu")
    train(replace(base, freeze_norm_stats=True), toy_dataset, tmp_path / "frozen", device="cpu")

    def stats(run):
        sd = load_checkpoint(tmp_path / run / "checkpoints" / "last.pt")["model"]
        return {k: v for k, v in sd.items() if k.endswith(("running_mean", "running_var"))}

    src, moving, frozen = stats("first"), stats("moving"), stats("frozen")
    assert src and all(torch.equal(src[k], frozen[k]) for k in src)
    assert not all(torch.equal(src[k], moving[k]) for k in src)
    # the weights, BatchNorm's scale among them, still learn
    a = load_checkpoint(ckpt)["model"]
    b = load_checkpoint(tmp_path / "frozen" / "checkpoints" / "last.pt")["model"]
    scales = [k.removesuffix("running_mean") + "weight" for k in src if k.endswith("running_mean")]
    assert any(not torch.equal(a[k], b[k]) for k in scales)
    with pytest.raises(ValueError, match="freeze_norm_stats .* needs init_from"):
        replace(_cfg(5), freeze_norm_stats=True)
