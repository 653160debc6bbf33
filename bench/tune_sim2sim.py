"""Sim-to-sim benchmark of ``synth tune``: the tuned parametric model against the physically
based active-stereo simulator, in its statistics and in the networks trained on it.

    .venv/bin/python bench/tune_sim2sim.py --work /work/runs/sim2sim [--steps 300]

The reference is an ``active_stereo`` batch (``--data``, default ``/work/runs/as16``): its
``depth_raw`` is what the physically based simulator measured (Mitsuba IR pair + SGBM), its
``depth_gt`` the truth; it is split by scene into train and val. Runs, in one command:

1. ``synth tune`` of the parametric model (starting from ``--config``'s, the defaults) on the
   TRAIN split of the reference, seeded, with ``--maxiter`` / ``--popsize`` / ``--max-frames``
   sized to take about 5 minutes on 2 CPU cores; writes ``tune/tuned.yaml`` and its report.
2. ``synth degrade`` of the reference twice, on the same geometry with the same seed: with the
   default parametric model (``--config``'s ``artifacts.parametric``) and with the tuned one.
3. The statistic distance of ``synth.artifact_stats`` (``StatsConfig()``, as the tuner used)
   of each degraded dataset's VAL frames (not used for tuning) against the reference's val
   frames, and the ratio tuned / default (goal: at most 0.5); the train split too.
4. ``model train`` (``configs/train/demo.yaml``, same seed and ``--steps``) on the train split
   of each of the three datasets: physical (the reference), default, tuned; one after another.
5. The three networks on the reference's VAL frames (the physically simulated ``depth_raw`` as
   input): the mean absolute difference, mm, of the default and of the tuned network's
   prediction from the physical network's, over valid-truth pixels and over holes
   (``depth_raw == 0`` and truth > 0), and each network's MAE against the truth.

Claims: (1) the tuned model is much closer to the simulator than the default (ratio <= 0.5);
(2) the tuned-data network is closer to the physical-data network than the default-data one.

Writes ``tune_sim2sim.json``, ``tune_sim2sim.md`` and ``tune_sim2sim_stats.png`` (the tuner's
figure: hole rates per bin and error quantiles, target / before / after) under ``--out``.
``--work`` keeps the tuned config, the datasets and the runs: a rerun skips the tuning when
its report exists, resumes ``synth degrade`` and ``model train`` (which resume themselves),
and skips finished runs. Delete ``--work`` to start over.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model.checkpoint import load_checkpoint  # noqa: E402
from model.completers import NearestFill  # noqa: E402
from model.evaluate import NetworkCompleter  # noqa: E402
from model.metrics import REGIONS, RegionMetrics, region_masks  # noqa: E402
from realdata.config import load_config, to_dict  # noqa: E402
from realdata.frames import iter_frames, read_dataset_meta, read_manifest  # noqa: E402
from synth.artifact_stats import FAMILIES, StatsConfig, distance  # noqa: E402
from synth.render import SynthConfig  # noqa: E402
from synth.tune import TuneConfig, load_target, target_summary  # noqa: E402

NETS = ("physical", "default", "tuned")


def run(cmd: list[str]) -> float:
    """Run a CLI (``python -m PKG.cli ...``) in the repository root; its wall seconds."""
    print("+ " + " ".join(cmd[2:]), file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True)
    return time.perf_counter() - t0


def cli(package: str, *args) -> list[str]:
    return [sys.executable, "-m", f"{package}.cli", *[str(a) for a in args]]


def shown(cmd: list[str]) -> str:
    """A CLI call as typed: ``synth tune ...``."""
    return " ".join([cmd[2].split(".")[0], *[a.removeprefix(f"{ROOT}/") for a in cmd[3:]]])


class Timings:
    """Seconds of each stage, kept in ``--work`` so that a rerun still reports them."""

    def __init__(self, path: Path):
        self.path = path
        self.recorded = json.loads(path.read_text()) if path.exists() else {}
        self.this_run: dict[str, float] = {}

    def set(self, stage: str, seconds: float) -> None:
        self.recorded[stage] = seconds
        self.this_run[stage] = seconds
        self.path.write_text(json.dumps(self.recorded, indent=1))


def tune_step(args, work: Path, timings: Timings) -> tuple[Path, dict, str]:
    out = work / "tune" / "tuned.yaml"
    cmd = cli(
        "synth",
        "tune",
        "--target",
        args.data,
        "--config",
        args.config,
        "--out",
        out,
        "--tune-set",
        "split=train",
        f"maxiter={args.maxiter}",
        f"popsize={args.popsize}",
        f"max_frames={args.max_frames}",
        f"seed={args.seed}",
    )
    report = out.with_name("tuned_report.json")  # written last by synth tune
    if report.exists():
        print(f"tuning done before: {report}", file=sys.stderr)
    else:
        timings.set("tune", run(cmd))
        print(f"tuning took {timings.recorded['tune']:.0f} s", file=sys.stderr)
    return out, json.loads(report.read_text()), shown(cmd)


def degrade_step(args, config: Path, out: Path, stage: str, timings: Timings) -> str:
    cmd = cli("synth", "degrade", "--source", args.data, "--config", config, "--out", out)
    cmd += ["--seed", str(args.seed)]
    want = json.loads(json.dumps(to_dict(load_config(SynthConfig, config).artifacts.parametric)))
    if (out / "dataset.json").exists():
        have = read_dataset_meta(out).get("generator", {}).get("parametric")
        if have != want:
            raise SystemExit(
                f"{out} was degraded with another parametric config than {config}; delete it"
            )
        if len(read_manifest(out)) == len(read_manifest(args.data)):
            print(f"{out}: complete", file=sys.stderr)
            return shown(cmd)
    timings.set(stage, run(cmd))
    return shown(cmd)


def train_step(args, data: Path, run_dir: Path, stage: str, timings: Timings) -> tuple[Path, str]:
    ckpt = run_dir / "checkpoints" / "last.pt"
    cmd = cli("model", "train", "--config", args.train_config, "--data", data, "--out", run_dir)
    cmd += ["--device", args.device, "--set", f"optim.steps={args.steps}", "optim.time_budget_s=0"]
    if ckpt.exists() and int(load_checkpoint(ckpt)["step"]) >= args.steps:
        print(f"{run_dir}: trained", file=sys.stderr)
    else:
        timings.set(stage, run(cmd))
    return ckpt, shown(cmd)


def val_distances(args, datasets: dict[str, Path]) -> dict:
    """Statistic distance of each degraded dataset to the reference, per split."""
    scfg = StatsConfig()
    out = {}
    for split in ("val", "train"):
        tcfg = TuneConfig(split=split, max_frames=0)
        target = target_summary(load_target(args.data, tcfg), scfg)
        out[split] = {
            name: distance(target_summary(load_target(root, tcfg), scfg), target, scfg)
            for name, root in datasets.items()
        }
        out[split]["ratio_tuned_default"] = (
            out[split]["tuned"]["total"] / out[split]["default"]["total"]
        )
    return out


def compare_networks(args, ckpts: dict[str, Path]) -> dict:
    """The networks on the reference's val frames: differences from the physical network's
    prediction and errors against the truth, pooled over pixels, in metres."""
    nets = {name: NetworkCompleter(ckpts[name], args.device) for name in NETS}
    metrics = {name: RegionMetrics() for name in (*NETS, "nearest_fill")}
    sums = {n: {r: [0.0, 0] for r in REGIONS} for n in ("default", "tuned")}
    per_frame = []
    fill = NearestFill()
    for frame in iter_frames(args.data, split="val"):
        preds = {n: c.complete(frame.rgb, frame.depth_raw, frame.camera) for n, c in nets.items()}
        preds["nearest_fill"] = fill.complete(frame.rgb, frame.depth_raw, frame.camera)
        for name, m in metrics.items():
            m.add(preds[name], frame.depth_raw, frame.depth_gt)
        masks = region_masks(frame.depth_raw, frame.depth_gt)
        row = {"frame": frame.record.id}
        for name in ("default", "tuned"):
            d = np.abs(preds[name].astype(np.float64) - preds["physical"])
            for region, mask in masks.items():
                sums[name][region][0] += float(d[mask].sum())
                sums[name][region][1] += int(mask.sum())
                row[f"{name}_{region}"] = float(d[mask].mean()) if mask.any() else float("nan")
        per_frame.append(row)
    diff = {
        name: {r: {"MAD": s / n if n else float("nan"), "pixels": n} for r, (s, n) in reg.items()}
        for name, reg in sums.items()
    }
    closer = {r: sum(f[f"tuned_{r}"] < f[f"default_{r}"] for f in per_frame) for r in REGIONS}
    return {
        "frames": len(per_frame),
        "difference_from_physical": diff,
        "frames_tuned_closer": closer,
        "vs_truth": {name: m.result() for name, m in metrics.items()},
        "per_frame": per_frame,
    }


def git_state() -> str:
    """HEAD and the modified tracked files of the repository the benchmark ran in."""

    def git(*a: str) -> str:
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True).stdout

    dirty = git("status", "--porcelain", "--untracked-files=no").split()[1::2]
    return git("rev-parse", "--short", "HEAD").strip() + (
        f" + uncommitted changes to {', '.join(dirty)}" if dirty else ""
    )


def final_loss(run_dir: Path) -> float:
    lines = (run_dir / "log.jsonl").read_text().splitlines()
    return json.loads(lines[-1])["loss"] if lines else float("nan")


def markdown(res: dict) -> str:
    d, c, t = res["distances"], res["networks"], res["timings_s"]
    lines = [
        "# Sim-to-sim: tuned vs default parametric model against the physical simulator",
        "",
        f"Command: `{res['command']}` (`bench/tune_sim2sim.py`; module docstring for the method).",
        "",
        f"Machine: {res['machine']}. Code: {res['git']}.",
        "",
        f"Reference: `{res['data']}` ({res['frames']['train']} train "
        f"/ {res['frames']['val']} val frames, split by scene, 320x180). Seed {res['seed']}.",
        "",
        "## 1. Statistic distance to the physical simulator (`synth.artifact_stats`)",
        "",
        "Hole rates by depth / angle / material / edge distance and error quantiles per depth "
        f"bin (`StatsConfig()`, error scale {res['error_scale_mm_per_m2']:g} mm/m^2); 0 = the "
        "simulator's own statistics. "
        "Tuned on the train split only.",
        "",
        "| split | model | total | holes | errors | depth | angle | material | edge |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for split in ("val", "train"):
        for name in ("default", "tuned"):
            x = d[split][name]
            fam = " | ".join(f"{x['per_family'][f]:.4f}" for f in FAMILIES)
            lines.append(
                f"| {split} | {name} | {x['total']:.4f} | {x['holes']:.4f} | "
                f"{x['errors']:.4f} | {fam} |"
            )
    lines += [
        "",
        f"Ratio tuned / default of the total distance: **{d['val']['ratio_tuned_default']:.3f}"
        f"** on val (goal <= 0.5), {d['train']['ratio_tuned_default']:.3f} on train. "
        f"Claim 1 {'holds' if res['claims']['1_distance'] else 'does NOT hold'}.",
        "",
        f"Tuning: `{res['commands']['tune']}`: {res['tune']['evaluations']} evaluations over "
        f"{len(res['tune']['frames'])} train frames, {res['tune']['seconds']:.0f} s in the "
        f"optimiser; the tuner's own distance (its frames) {res['tune']['before']:.4f} -> "
        f"{res['tune']['after']:.4f}.",
        "",
        "| parameter | default | tuned | bounds |",
        "|---|---:|---:|---|",
    ]
    for n, p in res["tune"]["params"].items():
        lines.append(f"| {n} | {p['before']:.4g} | {p['after']:.4g} | {p['bounds']} |")
    lines += [
        "",
        "![target (physical), before (default) and after (tuned), per bin](tune_sim2sim_stats.png)",
        "",
        f"## 2. Networks ({res['steps']} steps each, same seed and batches) on the physical "
        f"val frames ({c['frames']} frames)",
        "",
        "Mean absolute difference from the physical-data network's prediction, mm, pooled over "
        "pixels (`all` = valid truth, `holes` = valid truth where the physical `depth_raw` is "
        "0):",
        "",
        "| network trained on | all (mm) | holes (mm) | frames closer than default (all / holes) |",
        "|---|---:|---:|---:|",
    ]
    diff, closer = c["difference_from_physical"], c["frames_tuned_closer"]
    for name in ("default", "tuned"):
        k = f"{closer['all']} / {closer['holes']} of {c['frames']}" if name == "tuned" else ""
        lines.append(
            f"| {name} parametric | {diff[name]['all']['MAD'] * 1000:.3f} | "
            f"{diff[name]['holes']['MAD'] * 1000:.3f} | {k} |"
        )
    lines += [
        "",
        f"Pixels: {diff['tuned']['all']['pixels']} valid, {diff['tuned']['holes']['pixels']} "
        f"holes. Claim 2 {'holds' if res['claims']['2_networks'] else 'does NOT hold'} "
        f"(all: {res['claims']['2_networks_all']}, holes: {res['claims']['2_networks_holes']}).",
        "",
        "Error against the truth on the same frames (physical `depth_raw` as input):",
        "",
        "| method | MAE all (mm) | MAE holes (mm) | RMSE all (mm) | RMSE holes (mm) | last loss |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, r in c["vs_truth"].items():
        label = f"network, {name} data" if name in NETS else name
        loss = f"{res['final_loss'][name] * 1000:.2f} mm" if name in NETS else ""
        lines.append(
            f"| {label} | {r['all']['MAE'] * 1000:.2f} | {r['holes']['MAE'] * 1000:.2f} | "
            f"{r['all']['RMSE'] * 1000:.2f} | {r['holes']['RMSE'] * 1000:.2f} | {loss} |"
        )
    lines += [
        "",
        "## Timings",
        "",
        "Wall seconds of each stage when it ran (a rerun skips finished stages).",
        "",
        "| stage | seconds |",
        "|---|---:|",
    ]
    for stage, s in t.items():
        lines.append(f"| {stage} | {s:.0f} |")
    lines += [
        f"| this invocation, total | {res['total_s']:.0f} |",
        "",
        "Commands:",
        "",
    ]
    lines += [f"- `{v}`" for v in res["commands"].values()]
    return "\n".join(lines) + "\n"


def main() -> int:
    t_start = time.perf_counter()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="folder for datasets and runs")
    ap.add_argument("--steps", type=int, default=300, help="training steps of each network")
    ap.add_argument("--data", type=Path, default=Path("/work/runs/as16"))
    ap.add_argument("--config", type=Path, default=ROOT / "configs/synth/active_stereo.yaml")
    ap.add_argument("--train-config", type=Path, default=ROOT / "configs/train/demo.yaml")
    ap.add_argument("--maxiter", type=int, default=12, help="tuning generations")
    ap.add_argument("--popsize", type=int, default=3, help="tuning population per parameter")
    ap.add_argument("--max-frames", type=int, default=26, help="train frames tuned on")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    timings = Timings(args.work / "timings.json")
    commands = {}

    tuned_yaml, record, commands["tune"] = tune_step(args, args.work, timings)
    datasets = {"default": args.work / "data_default", "tuned": args.work / "data_tuned"}
    for name, config in (("default", args.config), ("tuned", tuned_yaml)):
        commands[f"degrade_{name}"] = degrade_step(
            args, config, datasets[name], f"degrade_{name}", timings
        )

    t0 = time.perf_counter()
    dist = val_distances(args, datasets)
    timings.set("distances", time.perf_counter() - t0)
    print(
        f"val distance: default {dist['val']['default']['total']:.4f}, tuned "
        f"{dist['val']['tuned']['total']:.4f}, ratio {dist['val']['ratio_tuned_default']:.3f}",
        file=sys.stderr,
    )

    train_data = {"physical": args.data, **datasets}
    runs = {n: args.work / "train" / f"{n}_s{args.steps}" for n in NETS}
    ckpts = {}
    for name in NETS:
        ckpts[name], commands[f"train_{name}"] = train_step(
            args, train_data[name], runs[name], f"train_{name}", timings
        )

    t0 = time.perf_counter()
    nets = compare_networks(args, ckpts)
    timings.set("compare_networks", time.perf_counter() - t0)
    diff = nets["difference_from_physical"]
    closer = {r: diff["tuned"][r]["MAD"] < diff["default"][r]["MAD"] for r in REGIONS}

    recs = read_manifest(args.data)
    result = {
        "command": " ".join([".venv/bin/python bench/tune_sim2sim.py", *sys.argv[1:]]),
        "machine": f"{os.cpu_count()} CPU cores, "
        + (torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no GPU"),
        "git": git_state(),
        "error_scale_mm_per_m2": StatsConfig().error_scale_mm_per_m2,
        "data": str(args.data),
        "frames": {s: sum(r.split == s for r in recs) for s in ("train", "val")},
        "seed": args.seed,
        "steps": args.steps,
        "tune_settings": {
            "maxiter": args.maxiter,
            "popsize": args.popsize,
            "max_frames": args.max_frames,
            "split": "train",
        },
        "tune": {
            "evaluations": record["evaluations"],
            "seconds": record["seconds"],
            "frames": record["frames"],
            "before": record["distance_before"]["total"],
            "after": record["distance_after"]["total"],
            "params": record["params"],
        },
        "distances": dist,
        "networks": nets,
        "final_loss": {n: final_loss(runs[n]) for n in NETS},
        "claims": {
            "1_distance": dist["val"]["ratio_tuned_default"] <= 0.5,
            "2_networks": all(closer.values()),
            "2_networks_all": closer["all"],
            "2_networks_holes": closer["holes"],
        },
        "commands": commands,
        "timings_s": timings.recorded,
        "timings_this_run_s": timings.this_run,
    }
    result["total_s"] = time.perf_counter() - t_start
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tune_sim2sim.json").write_text(json.dumps(result, indent=1))
    (args.out / "tune_sim2sim.md").write_text(markdown(result))
    shutil.copyfile(tuned_yaml.with_name("tuned_stats.png"), args.out / "tune_sim2sim_stats.png")
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
