"""The shared trainer: mixed-domain batches, checkpoints, exact resume, evaluation, DDP.

A short loop with hooks. Every step's batch is drawn by :class:`model.data.MixedBatchSampler`
from a generator seeded by ``(seed, step)`` (domains by their configured weights, then frames,
then a per-sample augmentation seed), so a run killed and resumed from its last checkpoint
sees exactly the batches of an uninterrupted one, whatever the number of loader workers.
The resolved config is written to the run folder before training starts.

Run folder::

    config.yaml                 resolved TrainConfig + package version, data, device
    log.jsonl                   one line per step: loss terms, lr
    eval.jsonl                  one line per evaluation: score and metrics per domain
    checkpoints/last.pt         every ``checkpoint_every`` steps and at the end
    checkpoints/best.pt         the best validation score so far
    checkpoints/step_N.pt       every ``keep_every`` steps (0 = none)
    tensorboard/                scalars and image grids (RGB | input | prediction | truth | error)

Under ``torchrun`` (``WORLD_SIZE`` > 1) the model is wrapped in DistributedDataParallel (NCCL
on GPUs, gloo on CPU); each rank takes its slice of the global batch; rank 0 alone writes.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist

from model.checkpoint import load_checkpoint, resolve_device, save_checkpoint
from model.data import (
    DataConfig,
    MixedBatchSampler,
    MixedDataset,
    SourceConfig,
    build_loader,
)
from model.losses import LossConfig, completion_loss
from model.network import DepthCompletionNet, ModelConfig
from realdata import __version__
from realdata.config import to_dict, write_resolved

OPTIMIZERS = ("adamw", "sgd")
SCHEDULES = ("cosine", "step", "constant", "restarts")
SCORE_REGIONS = ("holes", "parts_holes", "parts", "all", "valid_input")


@dataclass(frozen=True)
class OptimConfig:
    """Optimiser and schedule."""

    optimizer: str = "adamw"
    """``adamw`` or ``sgd`` (with momentum, as Ma & Karaman)."""
    steps: int = 500
    """Number of optimisation steps."""
    batch_size: int = 8
    """Frames per step, over all ranks together (the global batch)."""
    lr: float = 1e-3
    """Peak learning rate."""
    momentum: float = 0.9
    """SGD momentum."""
    weight_decay: float = 1e-4
    """Weight decay (decoupled for AdamW, L2 for SGD)."""
    schedule: str = "cosine"
    """``cosine`` (to 0 at ``steps``), ``step`` (x ``step_gamma`` every ``step_every``),
    ``constant``, or ``restarts`` (cosine cycles ending at each step of ``restart_at`` and at
    ``steps``, warm restarts after Loshchilov & Hutter: every cycle's end is a fully decayed
    checkpoint, as for anytime learning curves); all after ``warmup_steps`` of linear warm-up."""
    restart_at: tuple[int, ...] = ()
    """``restarts`` schedule: the steps, increasing and below ``steps``, where a cycle ends."""
    warmup_steps: int = 20
    """Linear warm-up steps."""
    step_every: int = 100
    """``step`` schedule: steps between decays."""
    step_gamma: float = 0.2
    """``step`` schedule: factor of each decay (Ma & Karaman: 0.2 every 5 epochs)."""
    grad_clip: float = 1.0
    """Gradient norm clip (0 = off)."""
    amp: bool = True
    """Mixed precision (float16 autocast + gradient scaling) on CUDA; ignored on the CPU."""
    time_budget_s: float = 0.0
    """Train for this many seconds of training time (steps, loader waits included;
    evaluation, checkpoints and hooks not) instead of a step count (0 = off): the schedule
    after warm-up follows the fraction of the budget spent, as if ``steps`` were spread evenly
    over it (``restart_at`` on the same scale), and the run stops at the first step past the
    budget, or at ``steps``. For learning curves at fixed minutes on machines whose speed
    varies; a resumed run continues from the training time it had, but is not bit-exact."""

    def __post_init__(self):
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer {self.optimizer!r} (known: {OPTIMIZERS})")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {self.schedule!r} (known: {SCHEDULES})")
        if self.steps < 1 or self.batch_size < 1 or self.lr <= 0:
            raise ValueError("optim.steps, optim.batch_size and optim.lr must be positive")
        if not (self.time_budget_s >= 0 and math.isfinite(self.time_budget_s)):
            raise ValueError(f"optim.time_budget_s must be >= 0 seconds, got {self.time_budget_s}")
        ends = list(self.restart_at)
        if ends and self.schedule != "restarts":
            raise ValueError("optim.restart_at is set but optim.schedule is not 'restarts'")
        if ends != sorted(set(ends)) or any(not self.warmup_steps < e < self.steps for e in ends):
            raise ValueError(
                f"optim.restart_at must be increasing steps between warmup_steps "
                f"({self.warmup_steps}) and steps ({self.steps}), got {self.restart_at}"
            )


@dataclass(frozen=True)
class EvalConfig:
    """Validation during training, best checkpoint and early stopping."""

    every: int = 0
    """Steps between evaluations on the val split (0 = only at the end)."""
    max_frames: int = 32
    """Val frames per evaluation (the first ones of each domain, in a fixed order); 0 = all."""
    region: str = "holes"
    """Region whose pooled MAE is the score (the best checkpoint's): ``holes``, ``parts_holes``
    (needs instance passes), ``parts``, ``all`` or ``valid_input``. On ``all`` a network that
    leaves the input as it is scores nearly as well as one that fills holes right."""
    patience: int = 0
    """Stop after this many evaluations without a better score (0 = never stop early)."""

    def __post_init__(self) -> None:
        if self.region not in SCORE_REGIONS:
            raise ValueError(f"eval.region {self.region!r} is not one of {SCORE_REGIONS}")


@dataclass(frozen=True)
class TrainConfig:
    """A training run."""

    model: ModelConfig = field(default_factory=ModelConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    data: DataConfig = field(default_factory=DataConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    seed: int = 0
    """Seed of initialisation and batch order."""
    log_every: int = 10
    """Steps between progress lines (the log file gets every step)."""
    checkpoint_every: int = 100
    """Steps between ``last.pt`` checkpoints (a final one is always written)."""
    keep_every: int = 0
    """Steps between kept ``step_N.pt`` checkpoints (0 = none)."""
    tensorboard: bool = True
    """Write TensorBoard scalars and, at each evaluation, an image grid."""
    threads: int = 0
    """torch intra-op threads of the training process (0 = torch's default, one per core).
    With loader workers on a small machine, leave them a core: 2 threads next to a busy
    worker on 2 cores made a step 7x slower."""

    def __post_init__(self) -> None:
        m, w = self.model, self.loss
        if m.early_feedback != (w.w_early > 0):
            raise ValueError(
                "model.early_feedback builds depth heads at strides 16-2 that only the early-"
                "feedback loss trains: set loss.w_early > 0 with it (the paper's full model: "
                "0.5), or model.early_feedback: false"
                if m.early_feedback
                else "loss.w_early > 0 needs model.early_feedback: true (no early outputs)"
            )
        if m.rgb_head != (w.w_rgb > 0):
            raise ValueError(
                "model.rgb_head builds an RGB head that only the RGB loss trains: set "
                "loss.w_rgb > 0 with it, or model.rgb_head: false"
                if m.rgb_head
                else "loss.w_rgb > 0 needs model.rgb_head: true (no RGB output)"
            )
        if self.threads < 0:
            raise ValueError(f"threads must be >= 0, got {self.threads}")


def _lr_factor(step: float, cfg: OptimConfig) -> float:
    if step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    if cfg.schedule == "constant":
        return 1.0
    if cfg.schedule == "step":
        return cfg.step_gamma ** ((step - cfg.warmup_steps) // max(1, cfg.step_every))
    start, end = cfg.warmup_steps, cfg.steps
    if cfg.schedule == "restarts":
        # the cycle holding step: [previous end, next end); the first starts after warm-up
        for e in (*cfg.restart_at, cfg.steps):
            if step < e:
                end = e
                break
            start = e
    t = (step - start) / max(1, end - start)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, t)))


def _schedule_position(step: int, seconds: float, cfg: OptimConfig) -> float:
    """Where the schedule is: ``step``, or with a time budget, after warm-up, the fraction of
    the budget spent mapped onto the steps after warm-up."""
    if cfg.time_budget_s <= 0 or step < cfg.warmup_steps:
        return step
    frac = min(1.0, seconds / cfg.time_budget_s)
    return cfg.warmup_steps + frac * max(0, cfg.steps - cfg.warmup_steps)


# ----------------------------------------------------------------------------- distributed


@dataclass(frozen=True)
class Dist:
    """This process's place in a (possibly single-process) run; ``distributed``: in a
    ``torchrun`` process group (also with one rank), the model wrapped in DDP."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    distributed: bool = False

    @property
    def main(self) -> bool:
        return self.rank == 0


def init_distributed(device: torch.device) -> tuple[Dist, torch.device]:
    """Join the ``torchrun`` process group (NCCL on CUDA, else gloo) when launched by torchrun
    (``TORCHELASTIC_RUN_ID`` set; one rank too, which runs the DDP path on one device) or with
    ``WORLD_SIZE`` > 1; the device becomes ``cuda:LOCAL_RANK`` on GPUs."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1 and "TORCHELASTIC_RUN_ID" not in os.environ:
        return Dist(), device
    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    if device.type == "cuda":
        device = torch.device("cuda", local)
        torch.cuda.set_device(device)
    if not dist.is_initialized():
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return Dist(rank, world, local, distributed=True), device


def _mean_over_ranks(values: list[torch.Tensor], d: Dist) -> list[float]:
    """Scalars averaged over the ranks: one collective and one host sync for all of them."""
    t = torch.stack([v.detach().float() for v in values])
    if d.world_size > 1:
        dist.all_reduce(t)
        t = t / d.world_size
    return t.tolist()


def _barrier(d: Dist) -> None:
    if d.world_size > 1:
        dist.barrier()


# ----------------------------------------------------------------------------- the loop


@dataclass
class TrainState:
    """What the hooks see after each step."""

    cfg: TrainConfig
    out: Path
    net: torch.nn.Module
    step: int = 0
    loss: float = float("nan")
    terms: dict[str, float] = field(default_factory=dict)
    lr: float = 0.0
    best_score: float = float("inf")
    best_step: int = 0
    bad_evals: int = 0
    stop: bool = False
    history: list[dict] = field(default_factory=list)
    train_seconds: float = 0.0
    """Training time so far (steps and loader waits; not evaluation, checkpoints, hooks)."""


Hook = Callable[[TrainState], None]


def _sources(cfg: TrainConfig, data: str | Path | list | None) -> tuple[SourceConfig, ...]:
    paths = [] if data is None else [data] if isinstance(data, str | Path) else list(data)
    if cfg.data.sources and paths:
        raise ValueError(
            "data sources are given both in the config (data.sources) and as --data: use one"
        )
    if paths:
        return tuple(SourceConfig(path=str(p), redegrade=cfg.data.redegrade) for p in paths)
    if not cfg.data.sources:
        raise ValueError("no training data: pass --data DIR or set data.sources in the config")
    return cfg.data.sources


def train(
    cfg: TrainConfig,
    data: str | Path | list | None,
    out: str | Path,
    device: str = "auto",
    max_steps: int | None = None,
    hooks: list[Hook] | None = None,
) -> dict:
    """Train on the ``train`` split of the data sources; write everything under ``out``.

    ``data``: one or more frame-format dataset roots (each a source of weight 1), or None to
    use ``cfg.data.sources``. Resumes from ``out/checkpoints/last.pt`` when it exists.
    ``max_steps`` stops early (at that global step) after checkpointing, as a kill would: used
    to test exact resume. ``hooks`` run after every step, on every rank.

    Returns a summary: final step, first and last losses, seconds per step, best score/step.
    """
    out = Path(out)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    d, dev = init_distributed(resolve_device(device))
    sources = _sources(cfg, data)
    ckpt_path = out / "checkpoints" / "last.pt"
    ckpt = load_checkpoint(ckpt_path, dev) if ckpt_path.exists() else None
    if ckpt is not None and ckpt.get("train_config") != to_dict(cfg):
        raise ValueError(
            f"{ckpt_path}: this run folder holds a run with another config "
            f"(see {out / 'config.yaml'}); resume with the same config or use a new --out"
        )
    aug = cfg.data.augment
    train_set = MixedDataset(sources, "train", cfg.model.fill, aug, cfg.data.cache)
    pixel_scale = train_set.pixel_scale()  # read by inference on other cameras
    if d.main:
        write_resolved(
            cfg,
            out / "config.yaml",
            {
                "package_version": __version__,
                "data": [s.path for s in sources],
                "device": str(dev),
                "world_size": d.world_size,
            },
        )
    torch.manual_seed(cfg.seed)
    net = DepthCompletionNet(cfg.model).to(dev)
    if d.world_size > 1 and dev.type == "cuda" and cfg.model.norm == "batch":
        net = torch.nn.SyncBatchNorm.convert_sync_batchnorm(net)
    opt = make_optimizer(cfg.optim, net)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: _lr_factor(s, cfg.optim))
    use_amp = cfg.optim.amp and dev.type == "cuda"
    scaler = torch.amp.GradScaler("cuda", enabled=use_amp)
    state = TrainState(cfg, out, net)
    if ckpt is not None:
        net.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        sched.load_state_dict(ckpt["scheduler"])
        scaler.load_state_dict(ckpt["scaler"])
        torch.set_rng_state(ckpt["rng_cpu"].cpu())
        if dev.type == "cuda" and "rng_cuda" in ckpt:
            torch.cuda.set_rng_state(ckpt["rng_cuda"].cpu(), dev)
        state.step = int(ckpt["step"])
        state.best_score = float(ckpt["best_score"])
        state.best_step = int(ckpt["best_step"])
        state.bad_evals = int(ckpt["bad_evals"])
        state.train_seconds = float(ckpt.get("train_seconds", 0.0))
        if d.main:
            print(f"resuming {ckpt_path} at step {state.step}", file=sys.stderr)
            _truncate_jsonl(out / "log.jsonl", state.step)
            _truncate_jsonl(out / "eval.jsonl", state.step)
    model = net
    if d.distributed:
        ids = [dev.index] if dev.type == "cuda" else None
        model = torch.nn.parallel.DistributedDataParallel(net, device_ids=ids)

    def checkpoint(path: Path) -> None:
        if not d.main:
            return
        obj = {
            "step": state.step,
            "model": net.state_dict(),
            "optimizer": opt.state_dict(),
            "scheduler": sched.state_dict(),
            "scaler": scaler.state_dict(),
            "rng_cpu": torch.get_rng_state(),
            "best_score": state.best_score,
            "best_step": state.best_step,
            "bad_evals": state.bad_evals,
            "train_seconds": state.train_seconds,
            "model_config": to_dict(cfg.model),
            "train_config": to_dict(cfg),
            "pixel_scale": pixel_scale,
            "package_version": __version__,
        }
        if dev.type == "cuda":
            obj["rng_cuda"] = torch.cuda.get_rng_state(dev)
        save_checkpoint(obj, path)

    stop = cfg.optim.steps if max_steps is None else min(max_steps, cfg.optim.steps)
    sampler = MixedBatchSampler(
        train_set.domains,
        train_set.domain_weights("weight"),
        cfg.optim.batch_size,
        cfg.seed,
        start_step=state.step,
        steps=max(0, stop - state.step),
        rank=d.rank,
        world_size=d.world_size,
    )
    loader = build_loader(train_set, sampler, cfg.data.workers, pin_memory=dev.type == "cuda")
    evaluator = _Evaluator(cfg, sources, dev) if d.main else None
    tb = _TensorBoard(out / "tensorboard") if (cfg.tensorboard and d.main) else None
    progress = _Progress(cfg.optim.steps, cfg.log_every, state.step) if d.main else None
    all_hooks = list(hooks or [])
    log = open(out / "log.jsonl", "a") if d.main else None
    net.train()
    timed = cfg.optim.time_budget_s > 0
    t0, done, first = time.perf_counter(), 0, None
    t_iter = t0
    try:
        for batch in loader:
            if timed:  # the schedule follows the training time spent
                pos = _schedule_position(state.step, state.train_seconds, cfg.optim)
                for g in opt.param_groups:
                    g["lr"] = cfg.optim.lr * _lr_factor(pos, cfg.optim)
            batch = {k: v.to(dev, non_blocking=True) for k, v in batch.items()}
            with torch.autocast(dev.type, dtype=torch.float16, enabled=use_amp):
                outp = model(batch["rgb"], batch["fill"], batch["mask"], all_outputs=True)
            loss, terms = completion_loss(
                cfg.loss,
                batch,
                outp.depth.float(),
                [e.float() for e in outp.early],
                None if outp.rgb is None else outp.rgb.float(),
            )
            opt.zero_grad(set_to_none=True)
            scaler.scale(loss).backward()
            if cfg.optim.grad_clip > 0:
                scaler.unscale_(opt)
                torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.optim.grad_clip)
            scaler.step(opt)
            scaler.update()
            lr_used = opt.param_groups[0]["lr"]
            sched.step()
            state.step += 1
            done += 1
            state.loss, *term_values = _mean_over_ranks([loss, *terms.values()], d)
            state.terms = dict(zip(terms, term_values, strict=True))
            state.lr = lr_used if timed else sched.get_last_lr()[0]
            state.train_seconds += time.perf_counter() - t_iter
            first = state.loss if first is None else first
            if d.main:
                record = {"step": state.step, "loss": state.loss, "lr": state.lr}
                record.update({f"loss_{k}": v for k, v in state.terms.items()})
                log.write(json.dumps(record) + "\n")
                if tb is not None:
                    tb.scalars(state.step, {"train/loss": state.loss, "train/lr": state.lr})
                    tb.scalars(state.step, {f"train/{k}": v for k, v in state.terms.items()})
                progress.update(state, (time.perf_counter() - t0) / done)
            last = state.step == stop or (timed and _budget_spent(state, d, dev))
            if (cfg.eval.every and state.step % cfg.eval.every == 0) or last:
                _evaluate_and_track(state, evaluator, tb, checkpoint, out, net, d, dev)
            if d.main and (state.step % cfg.checkpoint_every == 0 or last or state.stop):
                log.flush()
                checkpoint(ckpt_path)
            if d.main and cfg.keep_every and state.step % cfg.keep_every == 0:
                checkpoint(out / "checkpoints" / f"step_{state.step:07d}.pt")
            for hook in all_hooks:
                hook(state)
            if state.stop:
                if d.main:
                    print(f"early stop at step {state.step}", file=sys.stderr)
                break
            if last:
                break
            t_iter = time.perf_counter()
    finally:
        if log is not None:
            log.close()
        if tb is not None:
            tb.close()
    _barrier(d)
    evals = out / "eval.jsonl"
    warnings = fill_warnings(read_log(out, "eval.jsonl")) if d.main and evals.exists() else []
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    return {
        "warnings": warnings,
        "static_frames": train_set.static_frames,
        "step": state.step,
        "first_loss": first,
        "last_loss": state.loss if done else None,
        "seconds_per_step": (time.perf_counter() - t0) / max(done, 1),
        "train_seconds": state.train_seconds,
        "checkpoint": str(ckpt_path),
        "best_score": state.best_score if math.isfinite(state.best_score) else None,
        "best_step": state.best_step,
        "early_stopped": state.stop,
        "skipped_frames": len(train_set.skipped) + (len(evaluator.skipped) if evaluator else 0),
    }


def _budget_spent(state: TrainState, d: Dist, dev: torch.device) -> bool:
    """Whether the time budget is spent, as rank 0 measured it (all ranks stop together)."""
    spent = torch.tensor([float(state.train_seconds >= state.cfg.optim.time_budget_s)], device=dev)
    if d.world_size > 1:
        dist.broadcast(spent, 0)
    return bool(spent.item())


def make_optimizer(cfg: OptimConfig, net: torch.nn.Module) -> torch.optim.Optimizer:
    """The configured optimiser over ``net``'s parameters."""
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(
            net.parameters(), lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay
        )
    return torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)


def _evaluate_and_track(state, evaluator, tb, checkpoint, out, net, d, dev) -> None:
    """Rank 0 evaluates; the score, best checkpoint and early-stop decision are shared."""
    stop = torch.zeros(1, device=dev)
    if d.main:
        result = evaluator.run(net)
        score = result["score"]
        state.history.append({"step": state.step, **result})
        with open(out / "eval.jsonl", "a") as f:
            f.write(json.dumps({"step": state.step, **result}) + "\n")
        if tb is not None:
            tb.scalars(state.step, {"val/score": score})
            for dom, m in result["domains"].items():
                tb.scalars(state.step, {f"val/{dom}/{k}": v for k, v in m.items()})
            if evaluator.grid is not None:
                tb.image(state.step, "val/samples", evaluator.grid)
        if score < state.best_score:
            state.best_score, state.best_step, state.bad_evals = score, state.step, 0
            checkpoint(out / "checkpoints" / "best.pt")
        else:
            state.bad_evals += 1
        pat = state.cfg.eval.patience
        stop[0] = float(pat > 0 and state.bad_evals >= pat)
    if d.world_size > 1:
        dist.broadcast(stop, 0)
    state.stop = bool(stop.item())
    net.train()


class _Evaluator:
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
            fill_metrics = self._metrics(lambda b: b["fill"])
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
        """One pass over the val frames: ``MetricsAccumulator.result()`` of ``predict``."""
        from model.metrics import MetricsAccumulator

        acc = MetricsAccumulator()
        first = None
        for i in self.indices:
            s = self.data[i]
            b = {k: v[None].to(self.dev) for k, v in s.items()}
            pred = predict(b)[0, 0].float().cpu().numpy()
            raw, gt = s["depth_raw"][0].numpy(), s["depth_gt"][0].numpy()
            parts = s["parts"][0].numpy().astype(np.uint8)
            acc.add(pred, raw, gt, domain=self.data.domains[i], instance=parts)
            if first is None:
                first = (s, pred)
        if grid:
            self.grid = _sample_grid(*first) if first is not None else None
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


def _sample_grid(sample: dict, pred: np.ndarray) -> np.ndarray:
    """(H, 5W, 3) uint8: RGB | input | prediction | ground truth | error."""
    from model.evaluate import sample_figure

    rgb = (sample["rgb"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    return sample_figure(
        rgb, sample["depth_raw"][0].numpy(), pred, sample["depth_gt"][0].numpy(), 0.02
    )


class _TensorBoard:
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


class _Progress:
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
        line = (
            f"[{bar}] {s}/{self.total} {done} loss {state.loss * 1000:.2f} mm lr {state.lr:.2e} "
            f"{sec_per_step:.2f} s/step ETA {int(eta // 60)}m{int(eta % 60):02d}s"
        )
        end = "\n" if (not self.tty or s == self.total) else ""
        print(("\r" if self.tty else "") + line, end=end, file=sys.stderr, flush=True)


def _truncate_jsonl(path: Path, step: int) -> None:
    """Drop lines past ``step`` (written after the checkpoint a resume starts from)."""
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln and json.loads(ln)["step"] <= step]
    path.write_text("".join(ln + "\n" for ln in keep))


def read_log(run: str | Path, name: str = "log.jsonl") -> list[dict]:
    """The per-step log of a run: ``[{step, loss, lr, loss_<term>...}, ...]`` (or eval.jsonl)."""
    path = Path(run) / name
    return [json.loads(ln) for ln in path.read_text().splitlines() if ln]
