"""Ablation, sim-to-real and hyperparameter search, with real training of 2 steps per run."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import pytest

from model.cli import main
from model.experiments import (
    SearchSpace,
    ablate,
    sim2real,
    sim2real_sources,
    suggest_config,
    tune_hparams,
)
from model.train import TrainConfig, read_log, train
from realdata.config import load_config, to_dict
from realdata.toy import make_toy_dataset

ROOT = Path(__file__).resolve().parents[2]
TINY = [
    "optim.batch_size=2",
    "optim.warmup_steps=1",
    "data.augment.crop_hw=[32,32]",
    "eval.max_frames=1",
    "tensorboard=false",
    "log_every=1",
]


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("data")
    return {n: make_toy_dataset(root / n, seed=i) for i, n in enumerate(("real", "nyu", "syn"))}


def test_ablate_writes_table_and_curves_and_a_rerun_skips(datasets, tmp_path, capsys):
    sets = tmp_path / "configs" / "incremental"
    sets.mkdir(parents=True)
    for name in ("unet", "mask"):
        shutil.copy(ROOT / "configs" / "ablation" / "incremental" / f"{name}.yaml", sets)
    res = ablate(sets, datasets["real"], tmp_path / "out", device="cpu", steps=2, overrides=TINY)
    folder = tmp_path / "out" / "incremental"
    assert res["baseline"] == "unet" and [r["name"] for r in res["rows"]] == ["unet", "mask"]
    assert all(r["trained"] and r["step"] == 2 for r in res["rows"])
    assert all(len(read_log(folder / n)) == 2 for n in ("unet", "mask"))
    saved = json.loads((folder / "ablation.json").read_text())
    mask = saved["rows"][1]
    assert mask["what"].startswith("+mask: the binary validity mask")
    assert mask["train_mae"] > 0 and mask["val_score"] > 0
    assert mask["domains"]["synthetic"]["MAE"] == pytest.approx(mask["val_score"])
    assert mask["regions"]["holes"] > 0 and mask["fill"]["holes"] > 0
    table = (folder / "ablation.md").read_text()
    assert "| experiment | what changes | train MAE mm | val score mm |" in table
    assert "val holes mm (its fill) |" in table
    assert f"{mask['regions']['holes'] * 1000:.2f} ({mask['fill']['holes'] * 1000:.2f})" in table
    assert "| **unet** |" in table and "| mask | +mask" in table
    img = cv2.imread(str(folder / "curves.png"))
    assert img is not None and img.shape[2] == 3 and img.std() > 0

    # a rerun through the CLI trains nothing: both runs are finished
    before = (folder / "unet" / "checkpoints" / "last.pt").stat().st_mtime_ns
    rc = main(["ablate", "--set", str(sets), "--data", str(datasets["real"]),
               "--out", str(tmp_path / "out"), "--steps", "2", "--device", "cpu",
               "--set-override", *TINY])  # fmt: skip
    assert rc == 0 and "| **unet** |" in capsys.readouterr().out
    again = json.loads((folder / "ablation.json").read_text())
    assert not any(r["trained"] for r in again["rows"])
    assert (folder / "unet" / "checkpoints" / "last.pt").stat().st_mtime_ns == before

    # another budget into the same folders is refused, naming the run folder
    with pytest.raises(ValueError, match="another config"):
        ablate(sets, datasets["real"], tmp_path / "out", device="cpu", steps=3, overrides=TINY)


def _leaves(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out.update(_leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v})
    return out


def test_ablate_on_ray_runs_each_config_as_a_task_of_the_renderers_runner(datasets, tmp_path):
    pytest.importorskip("ray")
    sets = tmp_path / "configs" / "incremental"
    sets.mkdir(parents=True)
    for name in ("unet", "mask"):
        shutil.copy(ROOT / "configs" / "ablation" / "incremental" / f"{name}.yaml", sets)
    res = ablate(sets, datasets["real"], tmp_path / "out", device="cpu", steps=2, overrides=TINY,
                 ray=True)  # fmt: skip
    assert all(r["trained"] and r["step"] == 2 for r in res["rows"])
    assert all(len(read_log(tmp_path / "out" / "incremental" / n)) == 2 for n in ("unet", "mask"))
    import ray

    assert not ray.is_initialized()  # the runner shut down the instance it started


def test_network_ablation_set_removes_one_switch_of_the_shipped_network_per_run():
    folder = ROOT / "configs" / "ablation" / "network"
    full = _leaves(to_dict(load_config(TrainConfig, ROOT / "configs" / "train" / "learning.yaml")))
    assert _leaves(to_dict(load_config(TrainConfig, folder / "full.yaml"))) == full
    others = sorted(f for f in folder.glob("*.yaml") if f.stem != "full")
    assert len(others) >= 8
    for f in others:
        cfg = _leaves(to_dict(load_config(TrainConfig, f)))
        changed = {k for k in full if cfg[k] != full[k]}
        assert len(changed) == 1, (f.name, changed)


def test_sim2real_writes_three_runs_scored_on_real_val(datasets, tmp_path, capsys):
    cfg = load_config(TrainConfig, ROOT / "configs" / "train" / "ours.yaml", TINY)
    d = datasets
    res = sim2real(cfg, d["real"], d["nyu"], d["syn"], tmp_path / "s2r", steps=2, device="cpu")
    names = [r["name"] for r in res["rows"]]
    assert names == ["real", "real+nyuv2", "real+nyuv2+synthetic"]
    assert [len(r["sources"]) for r in res["rows"]] == [1, 2, 3]
    assert [s["weight"] for s in res["rows"][2]["sources"]] == pytest.approx([1, 1, 1])
    last = read_log(tmp_path / "s2r" / "real+nyuv2+synthetic", "eval.jsonl")[-1]
    assert set(last["domains"]) == {"real", "nyuv2", "synthetic"}
    assert last["score"] == pytest.approx(last["domains"]["real"]["MAE"])  # real val only
    assert all(r["val_mae"] > 0 and r["val_holes_mae"] > 0 for r in res["rows"])
    table = (tmp_path / "s2r" / "sim2real.md").read_text()
    assert table.count("\n| real") == 3 and "| real+nyuv2+synthetic | real 33%" in table

    rc = main(["sim2real", "--config", str(ROOT / "configs" / "train" / "ours.yaml"),
               "--real", str(d["real"]), "--nyuv2", str(d["nyu"]), "--synthetic", str(d["syn"]),
               "--out", str(tmp_path / "s2r"), "--steps", "2", "--device", "cpu",
               "--set", *TINY])  # fmt: skip
    assert rc == 0 and "Δ vs real-only" in capsys.readouterr().out
    saved = json.loads((tmp_path / "s2r" / "sim2real.json").read_text())
    assert not any(r["trained"] for r in saved["rows"])


def test_sim2real_redegrades_only_the_synthetic_frames(datasets):
    d = datasets
    srcs = sim2real_sources(d["real"], d["nyu"], d["syn"], redegrade_synthetic=True)
    assert [(s.domain, s.redegrade) for s in srcs] == [
        ("real", False),
        ("nyuv2", False),
        ("synthetic", True),
    ]
    assert not any(s.redegrade for s in sim2real_sources(d["real"], d["nyu"], d["syn"]))


def test_search_space_fits_any_preset():
    import optuna

    params = {"lr": 1e-3, "weight_decay": 1e-4, "schedule": "step", "step_gamma": 0.3,
              "step_every": 0.25, "criterion": "berhu", "w_smooth": 0.01, "w_grad": 0.1,
              "w_early": 0.2}  # fmt: skip
    ours = load_config(TrainConfig, ROOT / "configs" / "train" / "ours.yaml")
    cfg = suggest_config(optuna.trial.FixedTrial(params), ours, 40)
    assert (cfg.optim.steps, cfg.optim.step_every, cfg.optim.schedule) == (40, 10, "step")
    assert (cfg.loss.criterion, cfg.loss.w_early, cfg.model) == ("berhu", 0.2, ours.model)
    mk = load_config(TrainConfig, ROOT / "configs" / "train" / "ma_karaman.yaml")
    no_early = {k: v for k, v in params.items() if k != "w_early"}
    cfg = suggest_config(optuna.trial.FixedTrial(no_early), mk, 40, SearchSpace())
    assert cfg.optim.optimizer == "sgd" and cfg.loss.w_early == 0.0 and cfg.loss.w_grad == 0.1
    # the learning rate is searched around each preset's own: SGD 0.01, AdamW 3e-4
    for preset in (mk, ours):
        trial = optuna.create_study().ask()
        suggest_config(trial, preset, 40)
        lr = trial.distributions["lr"]
        assert (lr.low, lr.high) == pytest.approx((preset.optim.lr / 10, preset.optim.lr * 10))


def test_tune_hparams_writes_best_yaml_and_resumes_from_the_study(datasets, tmp_path, capsys):
    import optuna

    preset = ROOT / "configs" / "train" / "ma_karaman.yaml"
    cfg = load_config(TrainConfig, preset, TINY)
    out = tmp_path / "tune"
    first = tune_hparams(cfg, datasets["real"], out, trials=1, steps=2, device="cpu", seed=3)
    assert first["completed"] == 1
    # a search killed mid-trial leaves it RUNNING in the study, its run half done
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    killed = study.ask()
    killed.set_user_attr("run_dir", "trial_001")
    train(suggest_config(killed, cfg, 2), datasets["real"], out / "trial_001", "cpu", max_steps=1)
    res = tune_hparams(cfg, datasets["real"], out, trials=2, steps=2, device="cpu", seed=3)
    states = [t["state"] for t in res["trials"]]
    assert states == ["COMPLETE", "FAIL", "COMPLETE"] and res["completed"] == 2
    rerun = res["trials"][2]
    assert rerun["params"] == res["trials"][1]["params"] != res["trials"][0]["params"]
    assert rerun["user_attrs"]["run_dir"] == "trial_001" and not (out / "trial_002").exists()
    assert [r["step"] for r in read_log(out / "trial_001")] == [1, 2]  # resumed, not restarted
    assert res["best_score"] == min(t["value"] for t in res["trials"] if t["value"])

    best = load_config(TrainConfig, out / "best.yaml")
    assert best.optim.lr == pytest.approx(res["best_params"]["lr"])
    assert best.loss.criterion == res["best_params"]["criterion"]
    assert best.optim.steps == cfg.optim.steps and best.model == cfg.model
    table = (out / "trials.md").read_text()
    assert "| trial | state | score mm |" in table and table.count("| complete |") == 2

    # enough trials are done: the CLI only rewrites the tables
    rc = main(["tune-hparams", "--config", str(preset), "--data", str(datasets["real"]),
               "--out", str(out), "--trials", "2", "--steps", "2", "--device", "cpu",
               "--seed", "3", "--set", *TINY])  # fmt: skip
    assert rc == 0 and "| complete |" in capsys.readouterr().out
    assert len(optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
               .trials) == 3  # fmt: skip
    with pytest.raises(ValueError, match="another config or step budget"):
        tune_hparams(cfg, datasets["real"], out, trials=3, steps=5, device="cpu")
