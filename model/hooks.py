"""The trainer's hooks, in the manner of detectron2: each is called ``before_train``, after every
step (``after_step``) and ``after_train`` with the :class:`model.train.Trainer`, and keeps its
own state; everything around the step (the per-step log, TensorBoard, progress, validation
with the best checkpoint and early stopping, checkpoints) is one of them.

Every hook runs on every rank; those that write do it on rank 0 (``trainer.d.main``), and
decisions that stop the run (early stopping) are broadcast so all ranks stop together. The
order in :func:`default_hooks` matters: validation runs before the checkpoint of the same
step, so ``last.pt`` holds the best score that step found.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from model.data import MixedDataset
from model.distributed import broadcast_flag
from realdata.frames import json_line

if TYPE_CHECKING:
    from model.train import TrainConfig, Trainer, TrainState


class Hook:
    """Does nothing; a hook overrides what it needs."""

    def before_train(self, trainer: Trainer) -> None:
        pass

    def after_step(self, trainer: Trainer) -> None:
        pass

    def after_train(self, trainer: Trainer) -> None:
        pass


class StepFunction(Hook):
    """A plain ``f(state)`` called after every step (the ``hooks`` argument of ``train``)."""

    def __init__(self, f: Callable[[TrainState], None]):
        self.f = f

    def after_step(self, trainer: Trainer) -> None:
        self.f(trainer.state)


class StepLog(Hook):
    """``log.jsonl`` (one line per step: loss terms, lr), TensorBoard scalars and the progress
    bar with its ETA, on rank 0."""

    def before_train(self, trainer: Trainer) -> None:
        self.log = open(trainer.out / "log.jsonl", "a") if trainer.d.main else None
        cfg = trainer.cfg
        self.progress = Progress(cfg.optim.steps, cfg.log_every, trainer.state.step)

    def after_step(self, trainer: Trainer) -> None:
        if self.log is None:
            return
        s = trainer.state
        record = {"step": s.step, "loss": s.loss, "lr": s.lr}
        record.update({f"loss_{k}": v for k, v in s.terms.items()})
        self.log.write(json_line(record))
        if trainer.tb is not None:
            trainer.tb.scalars(s.step, {"train/loss": s.loss, "train/lr": s.lr})
            trainer.tb.scalars(s.step, {f"train/{k}": v for k, v in s.terms.items()})
        self.progress.update(s, trainer.seconds_per_step)
        if trainer.last or s.step % trainer.cfg.checkpoint_every == 0:
            self.log.flush()  # the log is as far as the checkpoint a resume starts from

    def after_train(self, trainer: Trainer) -> None:
        if self.log is not None:
            self.log.close()


class Validation(Hook):
    """Every ``eval.every`` steps and at the last: rank 0 scores the val split
    (:class:`Evaluator`), appends ``eval.jsonl``, keeps ``best.pt``; after ``eval.patience``
    evaluations without a better score every rank stops."""

    def before_train(self, trainer: Trainer) -> None:
        d = trainer.d
        self.evaluator = Evaluator(trainer.cfg, trainer.sources, trainer.dev) if d.main else None
        trainer.evaluator = self.evaluator

    def after_step(self, trainer: Trainer) -> None:
        s, every = trainer.state, trainer.cfg.eval.every
        if not ((every and s.step % every == 0) or trainer.last):
            return
        stop = False
        if trainer.d.main:
            stop = self._evaluate(trainer)
        s.stop = broadcast_flag(stop, trainer.d, trainer.dev)
        trainer.net.train()

    def _evaluate(self, trainer: Trainer) -> bool:
        s, out, tb = trainer.state, trainer.out, trainer.tb
        result = self.evaluator.run(trainer.net)
        score = result["score"]
        s.history.append({"step": s.step, **result})
        with open(out / "eval.jsonl", "a") as f:
            f.write(json_line({"step": s.step, **result}))
        if tb is not None:
            tb.scalars(s.step, {"val/score": score})
            for dom, m in result["domains"].items():
                tb.scalars(s.step, {f"val/{dom}/{k}": v for k, v in m.items()})
            if self.evaluator.grid is not None:
                tb.image(s.step, "val/samples", self.evaluator.grid)
        if score < s.best_score:
            s.best_score, s.best_step, s.bad_evals = score, s.step, 0
            trainer.save(out / "checkpoints" / "best.pt")
        else:
            s.bad_evals += 1
        pat = trainer.cfg.eval.patience
        return pat > 0 and s.bad_evals >= pat


class Checkpoints(Hook):
    """``last.pt`` every ``checkpoint_every`` steps, at the last step and on an early stop;
    ``step_N.pt`` every ``keep_every`` steps; rank 0."""

    def after_step(self, trainer: Trainer) -> None:
        if not trainer.d.main:
            return
        s, cfg = trainer.state, trainer.cfg
        if s.step % cfg.checkpoint_every == 0 or trainer.last or s.stop:
            trainer.save(trainer.ckpt_path)
        if cfg.keep_every and s.step % cfg.keep_every == 0:
            trainer.save(trainer.out / "checkpoints" / f"step_{s.step:07d}.pt")


class TensorBoardWriter(Hook):
    """Opens ``trainer.tb`` (``out/tensorboard``, rank 0, when ``cfg.tensorboard``) before
    training, for the other hooks to write to, and closes it after."""

    def before_train(self, trainer: Trainer) -> None:
        on = trainer.cfg.tensorboard and trainer.d.main
        trainer.tb = TensorBoard(trainer.out / "tensorboard") if on else None

    def after_train(self, trainer: Trainer) -> None:
        if trainer.tb is not None:
            trainer.tb.close()


def default_hooks() -> list[Hook]:
    """The trainer's own hooks, in their order: TensorBoard, the step log, validation,
    checkpoints."""
    return [TensorBoardWriter(), StepLog(), Validation(), Checkpoints()]


# ----------------------------------------------------------------------------- helpers


class Evaluator:
    """Validation on the val split of the sources: pooled MAE per domain in the configured
    region, weighted into the score; the same for the input fill, once, to tell whether the
    network ever left it."""

    def __init__(self, cfg: TrainConfig, sources, dev: torch.device):
        self.cfg, self.dev = cfg, dev
        self.skipped: list[tuple[str, str]] = []
        try:
            self.data = MixedDataset(sources, "val", cfg.model.fill, None, cfg.data.cache)
            self.skipped = self.data.skipped
        except ValueError as err:
            print(f"no validation: {err}", file=sys.stderr)
            self.data = None
            self.skipped = getattr(err, "skipped", [])
        self.weights = {}
        self.grid = None
        self.fill_result: dict | None = None
        self.region = cfg.eval.region
        if self.data is not None:
            self.weights = self.data.domain_weights("val_weight")
            per_domain: dict[str, list[int]] = {}
            for i, dom in enumerate(self.data.domains):
                per_domain.setdefault(dom, []).append(i)
            k = cfg.eval.max_frames
            self.indices = sorted(i for idx in per_domain.values() for i in (idx[:k] if k else idx))
            fill_metrics = self._metrics(lambda b: b["fill"].mean(dim=1, keepdim=True))
            self.fill_result = self._summary(fill_metrics)
            if not math.isfinite(self.fill_result["score"]) and self.region != "holes":
                print(
                    f"warning: eval.region {self.region!r} is empty on the val frames (no "
                    "pixel of it in any of them: no parts in the ground truth?); the best "
                    "checkpoint is chosen on 'holes' instead",
                    file=sys.stderr,
                )
                self.region = "holes"
                self.fill_result = self._summary(fill_metrics)

    @torch.no_grad()
    def run(self, net: torch.nn.Module) -> dict:
        if self.data is None:
            return {"score": float("nan"), "domains": {}, "frames": 0}
        net.eval()
        result = self._summary(
            self._metrics(lambda b: net(b["rgb"], b["fill"], b["mask"]), grid=True)
        )
        result["fill"] = {k: self.fill_result[k] for k in ("score", "holes_MAE", "parts_holes_MAE")}
        return result

    def _metrics(self, predict, grid: bool = False) -> dict:
        """One pass over the val frames (:func:`model.metrics.score_items`, the loop of ``model
        evaluate``): ``MetricsAccumulator.result()`` of ``predict(batch of one)``."""
        from model.metrics import EvalItem, score_items

        def items():
            for i in self.indices:
                s = self.data[i]
                raw, gt = s["depth_raw"][0].numpy(), s["depth_gt"][0].numpy()
                parts = s["parts"][0].numpy().astype(np.uint8)
                yield EvalItem(raw, gt, self.data.domains[i], s, instance=parts)

        def method(item: EvalItem) -> np.ndarray:
            b = {k: v[None].to(self.dev) for k, v in item.source.items()}
            return predict(b)[0, 0].float().cpu().numpy()

        first = []

        def keep_first(item: EvalItem, preds: dict) -> None:
            if not first:
                first.append((item.source, preds["net"]))

        acc = score_items(items(), {"net": method}, keep_first if grid else None)["net"]
        if grid:
            self.grid = sample_grid(*first[0]) if first else None
        return acc.result()

    def _summary(self, r: dict) -> dict:
        """The score (weighted pooled MAE over domains in ``self.region``) and the per-domain
        figures of one pass's metrics."""
        region = self.region
        domains = {
            g.split(":", 1)[1]: {
                "MAE": r[g][region]["pooled"]["MAE"],
                "RMSE": r[g][region]["pooled"]["RMSE"],
                "holes_MAE": r[g]["holes"]["pooled"]["MAE"],
                "parts_holes_MAE": r[g]["parts_holes"]["pooled"]["MAE"],
            }
            for g in r
            if g.startswith("domain:")
        }
        num = sum(self.weights.get(k, 0.0) * m["MAE"] for k, m in domains.items())
        den = sum(self.weights.get(k, 0.0) for k in domains if np.isfinite(domains[k]["MAE"]))
        return {
            "score": num / den if den else float("nan"),
            "region": region,
            "holes_MAE": r["all"]["holes"]["pooled"]["MAE"],
            "parts_holes_MAE": r["all"]["parts_holes"]["pooled"]["MAE"],
            "domains": domains,
            "frames": len(self.indices),
        }


def fill_warnings(history: list[dict], tolerance: float = 0.01) -> list[str]:
    """Warnings about evaluations (``eval.jsonl`` lines with the fill's scores) in which the
    network's holes MAE never left the fill it corrects (within ``tolerance``, relative), or
    never beat it: the run learned nothing on the holes, whatever its other figures."""
    rows = [
        h for h in history if "fill" in h and math.isfinite(h["fill"].get("holes_MAE", math.nan))
    ]
    if not rows:
        return []
    ref = rows[0]["fill"]["holes_MAE"]
    nets = [h["holes_MAE"] for h in rows if math.isfinite(h.get("holes_MAE", math.nan))]
    if not nets or ref <= 0:
        return []
    best = min(nets)
    if all(abs(n - ref) <= tolerance * ref for n in nets):
        return [
            f"the network's holes MAE never left its fill in {len(nets)} evaluation(s): "
            f"best {best * 1000:.2f} mm, fill {ref * 1000:.2f} mm (within {tolerance:.0%}); "
            "it has learned nothing on the holes"
        ]
    if best >= ref:
        return [
            f"the network never beat its fill on holes: best {best * 1000:.2f} mm, fill "
            f"{ref * 1000:.2f} mm"
        ]
    return []


def mixing_hint(domains: Sequence[str], norm: str) -> list[str]:
    """A hint to add to :func:`fill_warnings`' when a run that did not learn mixed several
    ``domains`` under BatchNorm (``norm``): batch statistics shared by frames as different as
    NYUv2's and a sensor's stopped learning on every domain in the sim-to-real runs of
    docs/experiments.md, and GroupNorm did not."""
    if norm != "batch" or len(set(domains)) < 2:
        return []
    return [
        f"this run mixes the domains {', '.join(sorted(set(domains)))} under BatchNorm, whose "
        "batch statistics they share: in docs/experiments.md a 1:1 NYUv2 mix learned nothing "
        "on any domain with BatchNorm and left the fill with model.norm=group"
    ]


def sample_grid(sample: dict, pred: np.ndarray) -> np.ndarray:
    """(H, 5W, 3) uint8: RGB | input | prediction | ground truth | error."""
    from model.evaluate import sample_figure

    rgb = (sample["rgb"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    return sample_figure(
        rgb, sample["depth_raw"][0].numpy(), pred, sample["depth_gt"][0].numpy(), 0.02
    )


class TensorBoard:
    """TensorBoard scalars and images; silently off (with one message) without tensorboard."""

    def __init__(self, path: Path):
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError as err:
            print(f"tensorboard logging off: {err}", file=sys.stderr)
            self.w = None
            return
        self.w = SummaryWriter(str(path))

    def scalars(self, step: int, values: dict[str, float]) -> None:
        if self.w is not None:
            for k, v in values.items():
                if np.isfinite(v):
                    self.w.add_scalar(k, v, step)

    def image(self, step: int, tag: str, img: np.ndarray) -> None:
        if self.w is not None:
            self.w.add_image(tag, img, step, dataformats="HWC")

    def close(self) -> None:
        if self.w is not None:
            self.w.close()


class Progress:
    """A progress bar with ETA on stderr (one line every ``every`` steps when not a tty)."""

    def __init__(self, total: int, every: int, start: int):
        self.total, self.every, self.start = total, max(1, every), start
        self.tty = sys.stderr.isatty()

    def update(self, state: TrainState, sec_per_step: float) -> None:
        s = state.step
        if not self.tty and s % self.every and s != self.total:
            return
        budget = state.cfg.optim.time_budget_s
        frac = min(1.0, state.train_seconds / budget) if budget > 0 else s / self.total
        bar = "#" * int(frac * 24) + "." * (24 - int(frac * 24))
        eta = budget - state.train_seconds if budget > 0 else sec_per_step * (self.total - s)
        eta = max(0.0, eta)
        done = f"{state.train_seconds / 60:.1f}/{budget / 60:.1f} min" if budget > 0 else ""
        steps = f"step {s}" if budget > 0 else f"{s}/{self.total}"  # a budget's total is nominal
        line = (
            f"[{bar}] {steps} {done} loss {state.loss * 1000:.2f} mm lr {state.lr:.2e} "
            f"{sec_per_step:.2f} s/step ETA {int(eta // 60)}m{int(eta % 60):02d}s"
        )
        end = "\n" if (not self.tty or s == self.total) else ""
        print(("\r" if self.tty else "") + line, end=end, file=sys.stderr, flush=True)
