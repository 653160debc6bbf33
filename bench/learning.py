"""Learning curves: the network against every classical completer and Ma & Karaman, on the parts.

    .venv/bin/python bench/learning.py --train DATA --heldout DATA [--minutes 5 10 20]
        [--seeds 0 1 2] [--config configs/train/learning.yaml] [--out bench/results]

Splits, each a frame-format dataset (written by ``synth render``, not made at train time):

- ``scenes``: the ``val`` split of ``--train`` (held-out scenes of the training part families;
  ``synth render`` assigns whole scenes to ``val``);
- ``objects``: the ``val`` split of ``--heldout``, scenes of part families that are in no
  training scene (``configs/synth/pile_heldout.yaml``, rendered with ``val_fraction=1.0``).

Methods: the classical completers of :data:`model.evaluate.BASELINES` (``input`` is the
measurement as it is; ``minutes`` 0), the network of ``--config`` and the Ma & Karaman preset
(``--mk-config``), both trained on the ``train`` split of ``--train`` with the same data
settings (those of ``--config``: source, online re-degradation, crops, loader workers,
threads), the same batch size and the same wall-clock budget. Each (method, seed) is one run
of ``max(--minutes)`` minutes whose learning rate follows cosine cycles ending at
``--cycles`` minutes (warm restarts, SGDR; default 10 and 20), so the 10- and 20-minute
figures are fully decayed checkpoints of a schedule made for that budget, from scratch for 10;
a budget inside a cycle (5 minutes) is a snapshot at a learning rate not yet decayed
(``cycle_end`` false in its rows). The budgets are training time, not steps: the trainer's
``optim.time_budget_s`` drives the schedule by the minutes spent (evaluations excluded) and
each budget is scored at the first step past it, whatever this machine's speed that day;
each row has its ``train_minutes`` and ``step``. The network is scored as ``model predict``
runs it (flip-averaged; ``--no-flip`` for one pass) with its single pass beside it
(``network_1pass``).

Regions (:mod:`model.metrics`): ``holes``, ``parts``, ``parts_holes``, ``valid_input``; pooled
MAE over the split's frames. Writes ``learning.json`` (a list of rows ``{"split", "region",
"method", "minutes", "seed", "mae_mm", ...}``), ``learning.md`` (the table, mean and spread
over seeds, and the goals of issue 1/5 checked at 10 minutes) and ``learning.png``. Run it
alone: on 2 cores a second job changes the steps a minute buys.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.learning_report import MK, NETWORK, REGIONS, goals, summarise, write_report  # noqa: E402
from bench.machine import cpu_model  # noqa: E402
from model.completers import fill_stack, get_completer  # noqa: E402
from model.evaluate import BASELINES  # noqa: E402
from model.inference import run_network  # noqa: E402
from model.metrics import EvalItem, score_items  # noqa: E402
from model.train import TrainConfig, train  # noqa: E402
from realdata.config import load_config, to_dict  # noqa: E402
from realdata.frames import iter_frames, read_manifest  # noqa: E402


@dataclasses.dataclass
class EvalFrame:
    rgb: np.ndarray
    raw: np.ndarray
    gt: np.ndarray
    instance: np.ndarray | None
    domain: str
    fills: dict = dataclasses.field(default_factory=dict)


def load_split(root: Path) -> list[EvalFrame]:
    """The ``val`` frames of ``root`` with their instance pass."""
    has_instance = all("instance" in r.paths for r in read_manifest(root) if r.split == "val")
    extras = ("instance",) if has_instance else ()
    frames = [
        EvalFrame(f.rgb, f.depth_raw, f.depth_gt, f.extras.get("instance"), f.record.domain)
        for f in iter_frames(root, "val", extras=extras)
    ]
    if not frames:
        raise SystemExit(f"{root}: no val frames")
    return frames


def score(frames: list[EvalFrame], predict) -> dict[str, float]:
    """Pooled MAE in mm per region of ``predict(frame) -> (H, W) metres``
    (:func:`model.metrics.score_items`, the loop of ``model evaluate``)."""
    items = (EvalItem(f.raw, f.gt, f.domain, f, instance=f.instance) for f in frames)
    acc = score_items(items, {"method": lambda item: predict(item.source)})["method"]
    r = acc.result()["all"]
    return {reg: r[reg]["pooled"]["MAE"] * 1000 for reg in REGIONS}


def network_predictor(net: torch.nn.Module, fill: str, device: torch.device, flip: bool = False):
    """``predict(frame)`` of ``net`` (``flip``: averaged with its mirror image's prediction,
    as ``model predict`` does by default)."""

    @torch.inference_mode()
    def predict(f: EvalFrame) -> np.ndarray:
        if fill not in f.fills:  # the input is fixed: fill once per frame
            f.fills[fill] = fill_stack(fill, f.rgb, f.raw)  # (K, H, W): K = 2 for a pair
        rgb = torch.from_numpy(f.rgb.transpose(2, 0, 1).copy()).float()[None] / 255
        d = torch.from_numpy(f.fills[fill])[None]
        m = torch.from_numpy((f.raw > 0).astype(np.float32))[None, None]
        out = run_network(net, rgb.to(device), d.to(device), m.to(device), flip)
        return out[0, 0].float().cpu().numpy()

    return predict


def method_config(base: TrainConfig, mk: TrainConfig | None) -> TrainConfig:
    """``mk``'s model, loss and optimiser with ``base``'s data, batch and machine settings."""
    if mk is None:
        return base
    optim = dataclasses.replace(mk.optim, batch_size=base.optim.batch_size)
    return dataclasses.replace(
        base, model=mk.model, loss=mk.loss, optim=optim, eval=base.eval, seed=base.seed
    )


# The schedule's nominal length: with a time budget the cosine follows the minutes spent, as
# if this many steps were spread over them; it only has to exceed the steps a run can make.
NOMINAL_STEPS = 10**6


def run_method(
    name: str,
    cfg: TrainConfig,
    data: list[str],
    minutes: list[float],
    cycles: list[float],
    seed: int,
    splits: dict[str, list[EvalFrame]],
    out: Path,
    device: str,
    flip: bool,
) -> list[dict]:
    """Train ``name`` for ``max(minutes)`` minutes of training time (the trainer's
    ``optim.time_budget_s``: evaluations not counted), cosine cycles ending at ``cycles``
    minutes, and score it on every split at the first step past each budget."""
    total = max(minutes)
    cycles = sorted({c for c in cycles if c < total}) + [total]
    w = cfg.optim.warmup_steps

    def position(m: float) -> int:
        return round(w + (NOMINAL_STEPS - w) * m / total)

    cfg = dataclasses.replace(
        cfg,
        seed=seed,
        optim=dataclasses.replace(
            cfg.optim,
            steps=NOMINAL_STEPS,
            time_budget_s=total * 60,
            schedule="restarts" if len(cycles) > 1 else "cosine",
            restart_at=tuple(position(c) for c in cycles[:-1]),
        ),
        tensorboard=False,
        checkpoint_every=10**9,  # the last step checkpoints; a kill restarts the run
    )
    rows: list[dict] = []
    pending = sorted(minutes)
    dev = torch.device(device if device != "auto" else "cpu")

    def hook(state) -> None:
        if not pending or state.train_seconds < pending[0] * 60:
            return
        budget = pending.pop(0)
        net = state.net
        was_training = net.training
        net.eval()
        for split, frames in splits.items():
            variants = {name: flip, f"{name}_1pass": False} if flip else {name: False}
            for method, f in variants.items():
                res = score(frames, network_predictor(net, cfg.model.fill, dev, flip=f))
                for region, mae in res.items():
                    rows.append(
                        {
                            "split": split,
                            "region": region,
                            "method": method,
                            "minutes": budget,
                            "seed": seed,
                            "mae_mm": mae,
                            "train_minutes": round(state.train_seconds / 60, 2),
                            "step": state.step,
                            "cycle_end": budget in cycles,
                        }
                    )
        net.train(was_training)
        print(
            f"{name} seed {seed} {budget} min (step {state.step}, "
            f"{state.train_seconds / 60:.2f} min trained): "
            + ", ".join(
                f"{r['split']}/{r['region']} {r['mae_mm']:.2f}"
                for r in rows
                if r["step"] == state.step
                and r["method"] == name
                and r["region"] in ("parts_holes", "holes")
            ),
            file=sys.stderr,
            flush=True,
        )

    run_dir = out / f"{name}_seed{seed}"
    shutil.rmtree(run_dir, ignore_errors=True)
    train(cfg, data, run_dir, device, hooks=[hook])
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--train", type=Path, help="the training dataset (its val split: scenes)")
    ap.add_argument("--heldout", type=Path, help="the held-out-objects dataset")
    ap.add_argument("--config", default="configs/train/learning.yaml")
    ap.add_argument("--mk-config", default="configs/train/ma_karaman.yaml")
    ap.add_argument("--set", nargs="*", default=[], help="dotted overrides of --config")
    ap.add_argument("--minutes", nargs="+", type=float, default=[5.0, 10.0, 20.0])
    ap.add_argument(
        "--cycles",
        nargs="+",
        type=float,
        default=[10.0, 20.0],
        help="minutes at which a cosine cycle of the learning rate ends (then restarts)",
    )
    ap.add_argument(
        "--mk-minutes", nargs="*", type=float, default=[], help="Ma & Karaman's budgets"
    )
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--methods", nargs="+", default=[NETWORK, MK])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--runs", type=Path, default=ROOT / "runs" / "learning")
    ap.add_argument(
        "--resume",
        action="store_true",
        help="keep the rows of an earlier (interrupted) run in --out/learning.json: skip the "
        "classical scoring and every (method, seed) whose budgets are all there",
    )
    ap.add_argument(
        "--no-flip",
        action="store_true",
        help="score the network's single pass only (default: flip-averaged as model predict "
        "runs it, with the single pass beside it as method network_1pass)",
    )
    ap.add_argument(
        "--report",
        action="store_true",
        help="train and score nothing: rewrite learning.md and learning.png from --out's "
        "learning.json and learning_meta.json (--train and --heldout are then not read)",
    )
    args = ap.parse_args(argv)

    if args.report:
        rows = json.loads((args.out / "learning.json").read_text())
        meta = json.loads((args.out / "learning_meta.json").read_text())
        return write_report(rows, meta, args.out)
    if args.train is None or args.heldout is None:
        ap.error("--train and --heldout are required (unless --report)")
    base = load_config(TrainConfig, args.config, args.set)
    if base.threads:
        torch.set_num_threads(base.threads)
    data = [str(args.train)]  # with the config's data.redegrade
    meta = {
        "command": "python bench/learning.py " + " ".join(argv or sys.argv[1:]),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "config": args.config,
        "seeds": args.seeds,
        "loadavg_before": [round(x, 2) for x in os.getloadavg()],
    }
    splits = {"scenes": load_split(args.train), "objects": load_split(args.heldout)}
    meta["frames"] = {k: len(v) for k, v in splits.items()}
    rows: list[dict] = []
    if args.resume and (args.out / "learning.json").is_file():
        rows = json.loads((args.out / "learning.json").read_text())
        print(f"resume: {len(rows)} rows from {args.out / 'learning.json'}", file=sys.stderr)
    have_classical = {(r["split"], r["method"]) for r in rows if r["minutes"] == 0}
    for split, frames in splits.items():
        for name in BASELINES:
            if (split, name) in have_classical:
                continue
            c = get_completer(name)
            res = score(frames, lambda f, c=c: c.complete(f.rgb, f.raw, None))
            rows += [
                {
                    "split": split,
                    "region": reg,
                    "method": name,
                    "minutes": 0,
                    "seed": 0,
                    "mae_mm": v,
                }  # fmt: skip
                for reg, v in res.items()
            ]
        print(f"classical on {split}: done", file=sys.stderr, flush=True)
    mk = load_config(TrainConfig, args.mk_config)
    configs = {NETWORK: base, MK: method_config(base, mk)}
    flip = not args.no_flip
    meta["flip"] = flip
    for name in args.methods:
        cfg = configs[name]
        for seed in args.seeds:
            minutes = args.mk_minutes if name == MK and args.mk_minutes else args.minutes
            mine = [r for r in rows if r["method"] == name and r["seed"] == seed]
            done = {(r["split"], r["minutes"]) for r in mine}
            if all((s, m) in done for s in splits for m in minutes):
                print(f"{name} seed {seed}: kept from the earlier run", file=sys.stderr)
                continue
            rows = [
                r
                for r in rows
                if not (r["method"] in (name, f"{name}_1pass") and r["seed"] == seed)
            ]
            rows += run_method(
                name, cfg, data, minutes, args.cycles, seed, splits, args.runs, args.device, flip
            )
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "learning.json").write_text(json.dumps(rows, indent=1))
    meta["loadavg_after"] = [round(x, 2) for x in os.getloadavg()]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "learning.json").write_text(json.dumps(rows, indent=1))
    (args.out / "learning_meta.json").write_text(
        json.dumps(
            {**meta, "train_config": to_dict(base), "goals": goals(summarise(rows), 10.0)},
            indent=1,
            default=str,
        )  # fmt: skip
    )
    return write_report(rows, meta, args.out)


if __name__ == "__main__":
    sys.exit(main())
