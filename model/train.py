"""The shared trainer: mixed-domain batches, checkpoints, exact resume, evaluation, DDP.

A short loop; everything around the step is a hook (:mod:`model.hooks`). Every step's
batch is drawn by :class:`model.data.MixedBatchSampler` from a generator seeded by
``(seed, step)`` (domains by their configured weights, then frames, then a per-sample
augmentation seed), so a run killed and resumed from its last checkpoint sees exactly the
batches of an uninterrupted one, whatever the number of loader workers.
The resolved config is written to the run folder before training starts.

Run folder::

    config.yaml                 resolved TrainConfig + package version, data, device
    log.jsonl                   one line per step: loss terms, lr
    eval.jsonl                  one line per evaluation: score and metrics per domain
    checkpoints/last.pt         every ``checkpoint_every`` steps and at the end
    checkpoints/best.pt         the best validation score so far
    checkpoints/step_N.pt       every ``keep_every`` steps (0 = none)
    tensorboard/                scalars and image grids (RGB | input | prediction | truth | error)

Under ``torchrun`` (one rank or more) the model is wrapped in DistributedDataParallel (NCCL
on GPUs, gloo on CPU); each rank takes its slice of the global batch; rank 0 alone writes.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import torch

from model.checkpoint import (
    load_checkpoint,
    remove_stale_temp_files,
    resolve_device,
    save_checkpoint,
)
from model.data import (
    DataConfig,
    MixedBatchSampler,
    MixedDataset,
    SourceConfig,
    build_loader,
)
from model.distributed import (
    Dist,
    barrier,
    broadcast_flag,
    init_distributed,
    mean_over_ranks,
)
from model.hooks import Hook, StepFunction, TensorBoard, default_hooks, fill_warnings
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


class Trainer:
    """One run's network, optimiser, schedule, gradient scaler and :class:`TrainState`, and its
    step; the hooks (:mod:`model.hooks`) do everything around the step."""

    def __init__(self, cfg: TrainConfig, sources, out: Path, d: Dist, dev: torch.device):
        self.cfg, self.sources, self.out, self.d, self.dev = cfg, sources, out, d, dev
        self.ckpt_path = out / "checkpoints" / "last.pt"
        torch.manual_seed(cfg.seed)
        net = DepthCompletionNet(cfg.model).to(dev)
        if d.world_size > 1 and dev.type == "cuda" and cfg.model.norm == "batch":
            net = torch.nn.SyncBatchNorm.convert_sync_batchnorm(net)
        self.net = net
        self.opt = make_optimizer(cfg.optim, net)
        self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, lambda s: _lr_factor(s, cfg.optim))
        self.use_amp = cfg.optim.amp and dev.type == "cuda"
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.use_amp)
        self.state = TrainState(cfg, out, net)
        self.timed = cfg.optim.time_budget_s > 0
        self.pixel_scale: dict = {}
        self.model = net  # what the step calls: the DDP wrapper when distributed (see start)
        self.tb: TensorBoard | None = None
        self.evaluator = None  # set by the Validation hook on rank 0
        self.last = False  # whether the step just made is the run's last
        self.seconds_per_step = 0.0

    def resume(self, ckpt: dict) -> None:
        """Network, optimiser, schedule, scaler, RNG and counters of a ``last.pt``."""
        s = self.state
        self.net.load_state_dict(ckpt["model"])
        self.opt.load_state_dict(ckpt["optimizer"])
        self.sched.load_state_dict(ckpt["scheduler"])
        self.scaler.load_state_dict(ckpt["scaler"])
        torch.set_rng_state(ckpt["rng_cpu"].cpu())
        if self.dev.type == "cuda" and "rng_cuda" in ckpt:
            torch.cuda.set_rng_state(ckpt["rng_cuda"].cpu(), self.dev)
        s.step = int(ckpt["step"])
        s.best_score = float(ckpt["best_score"])
        s.best_step = int(ckpt["best_step"])
        s.bad_evals = int(ckpt["bad_evals"])
        s.train_seconds = float(ckpt.get("train_seconds", 0.0))

    def start(self) -> None:
        """Wrap the network in DDP when distributed (after a resume loaded its weights)."""
        if self.d.distributed:
            ids = [self.dev.index] if self.dev.type == "cuda" else None
            self.model = torch.nn.parallel.DistributedDataParallel(self.net, device_ids=ids)

    def save(self, path: Path) -> None:
        """Everything an exact resume needs, at ``path`` (rank 0 only)."""
        if not self.d.main:
            return
        s = self.state
        obj = {
            "step": s.step,
            "model": self.net.state_dict(),
            "optimizer": self.opt.state_dict(),
            "scheduler": self.sched.state_dict(),
            "scaler": self.scaler.state_dict(),
            "rng_cpu": torch.get_rng_state(),
            "best_score": s.best_score,
            "best_step": s.best_step,
            "bad_evals": s.bad_evals,
            "train_seconds": s.train_seconds,
            "model_config": to_dict(self.cfg.model),
            "train_config": to_dict(self.cfg),
            "pixel_scale": self.pixel_scale,
            "package_version": __version__,
        }
        if self.dev.type == "cuda":
            obj["rng_cuda"] = torch.cuda.get_rng_state(self.dev)
        save_checkpoint(obj, path)

    def step(self, batch: dict[str, torch.Tensor]) -> None:
        """One optimiser step on ``batch``; updates the state (loss averaged over ranks)."""
        cfg, s, opt = self.cfg, self.state, self.opt
        if self.timed:  # the schedule follows the training time spent
            pos = _schedule_position(s.step, s.train_seconds, cfg.optim)
            for g in opt.param_groups:
                g["lr"] = cfg.optim.lr * _lr_factor(pos, cfg.optim)
        batch = {k: v.to(self.dev, non_blocking=True) for k, v in batch.items()}
        with torch.autocast(self.dev.type, dtype=torch.float16, enabled=self.use_amp):
            outp = self.model(batch["rgb"], batch["fill"], batch["mask"], all_outputs=True)
        loss, terms = completion_loss(
            cfg.loss,
            batch,
            outp.depth.float(),
            [e.float() for e in outp.early],
            None if outp.rgb is None else outp.rgb.float(),
        )
        opt.zero_grad(set_to_none=True)
        self.scaler.scale(loss).backward()
        if cfg.optim.grad_clip > 0:
            self.scaler.unscale_(opt)
            torch.nn.utils.clip_grad_norm_(self.net.parameters(), cfg.optim.grad_clip)
        self.scaler.step(opt)
        self.scaler.update()
        lr_used = opt.param_groups[0]["lr"]
        self.sched.step()
        s.step += 1
        s.loss, *term_values = mean_over_ranks([loss, *terms.values()], self.d)
        s.terms = dict(zip(terms, term_values, strict=True))
        s.lr = lr_used if self.timed else self.sched.get_last_lr()[0]

    def budget_spent(self) -> bool:
        """Whether the time budget is spent, as rank 0 measured it (all ranks stop together)."""
        spent = self.state.train_seconds >= self.cfg.optim.time_budget_s
        return broadcast_flag(spent, self.d, self.dev)


def train(
    cfg: TrainConfig,
    data: str | Path | list | None,
    out: str | Path,
    device: str = "auto",
    max_steps: int | None = None,
    hooks: list[Hook | Callable[[TrainState], None]] | None = None,
) -> dict:
    """Train on the ``train`` split of the data sources; write everything under ``out``.

    ``data``: one or more frame-format dataset roots (each a source of weight 1), or None to
    use ``cfg.data.sources``. Resumes from ``out/checkpoints/last.pt`` when it exists.
    ``max_steps`` stops early (at that global step) after checkpointing, as a kill would: used
    to test exact resume. ``hooks``: :class:`model.hooks.Hook` objects, or plain ``f(state)``
    called after every step; they run after the trainer's own (:func:`model.hooks.default_hooks`),
    on every rank.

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
    train_set = MixedDataset(sources, "train", cfg.model.fill, cfg.data.augment, cfg.data.cache)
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
        # what a save killed mid-write left (a run folder has one writer: rank 0)
        for p in remove_stale_temp_files(ckpt_path.parent):
            print(f"removed {p}: left by a save that was stopped", file=sys.stderr)
    tr = Trainer(cfg, sources, out, d, dev)
    tr.pixel_scale = train_set.pixel_scale()  # read by inference on other cameras
    state = tr.state
    if ckpt is not None:
        tr.resume(ckpt)
        if d.main:
            print(f"resuming {ckpt_path} at step {state.step}", file=sys.stderr)
            _truncate_jsonl(out / "log.jsonl", state.step)
            _truncate_jsonl(out / "eval.jsonl", state.step)
    tr.start()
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
    tr.tb = TensorBoard(out / "tensorboard") if (cfg.tensorboard and d.main) else None
    all_hooks = default_hooks() + [
        h if isinstance(h, Hook) else StepFunction(h) for h in (hooks or [])
    ]
    for h in all_hooks:
        h.before_train(tr)
    tr.net.train()
    t0, done, first = time.perf_counter(), 0, None
    t_iter = t0
    try:
        for batch in loader:
            tr.step(batch)
            done += 1
            state.train_seconds += time.perf_counter() - t_iter
            first = state.loss if first is None else first
            tr.seconds_per_step = (time.perf_counter() - t0) / done
            tr.last = state.step == stop or (tr.timed and tr.budget_spent())
            for h in all_hooks:
                h.after_step(tr)
            if state.stop:
                if d.main:
                    print(f"early stop at step {state.step}", file=sys.stderr)
                break
            if tr.last:
                break
            t_iter = time.perf_counter()
    finally:
        for h in all_hooks:
            h.after_train(tr)
        if tr.tb is not None:
            tr.tb.close()
    barrier(d)
    evals = out / "eval.jsonl"
    warnings = fill_warnings(read_log(out, "eval.jsonl")) if d.main and evals.exists() else []
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    ev = tr.evaluator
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
        "skipped_frames": len(train_set.skipped) + (len(ev.skipped) if ev else 0),
    }


def make_optimizer(cfg: OptimConfig, net: torch.nn.Module) -> torch.optim.Optimizer:
    """The configured optimiser over ``net``'s parameters."""
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(
            net.parameters(), lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay
        )
    return torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)


def _truncate_jsonl(path: Path, step: int) -> None:
    """Drop lines past ``step`` (written after the checkpoint a resume starts from)."""
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln and json.loads(ln)["step"] <= step]
    path.write_text("".join(ln + "\n" for ln in keep))


def read_log(run: str | Path, name: str = "log.jsonl") -> list[dict]:
    """The per-step log of a run: ``[{step, loss, lr, loss_<term>...}, ...]`` (or eval.jsonl);
    a figure stored as null (no pixels of its region, say) reads back as NaN."""
    path = Path(run) / name
    return [_nan_for_null(json.loads(ln)) for ln in path.read_text().splitlines() if ln]


def _nan_for_null(obj):
    if obj is None:
        return math.nan
    if isinstance(obj, dict):
        return {k: _nan_for_null(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_nan_for_null(v) for v in obj]
    return obj
