"""The training configs (:class:`TrainConfig` and its optimiser and evaluation parts), the
learning-rate schedule and the optimiser they build."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from model.completers import fill_channels
from model.data import (
    DataConfig,
)
from model.losses import LossConfig
from model.network import ModelConfig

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
    init_from: str = ""
    """A checkpoint (``best.pt`` or ``last.pt`` of another run) whose network weights start
    this run: fine-tuning, e.g. the shipped network on a camera's own captures. Optimiser,
    schedule and step start afresh; its model config must equal ``model``. Empty = random
    initialisation. A run folder that holds ``last.pt`` resumes from it instead."""
    freeze_norm_stats: bool = False
    """Keep the BatchNorm layers' running statistics as ``init_from``'s network has them
    (those layers in eval mode while training; their scale and shift still learn): for
    fine-tuning on frames of another domain without moving the statistics the network's
    own domain is normalised with. Needs ``init_from`` and ``model.norm: batch``."""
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
        if w.w_base > 0 and not (m.residual and fill_channels(m.fill) > 1):
            raise ValueError(
                "loss.w_base > 0 trains the choice between fills on its own: it needs "
                f"model.residual: true and a choice of fills (model.fill a|b...), got "
                f"residual {m.residual}, fill {m.fill!r}"
            )
        if self.threads < 0:
            raise ValueError(f"threads must be >= 0, got {self.threads}")
        if self.freeze_norm_stats and not (self.init_from and m.norm == "batch"):
            raise ValueError(
                "freeze_norm_stats keeps the BatchNorm statistics of init_from's network: "
                "it needs init_from set and model.norm: batch"
            )


def lr_factor(step: float, cfg: OptimConfig) -> float:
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


def schedule_position(step: int, seconds: float, cfg: OptimConfig) -> float:
    """Where the schedule is: ``step``, or with a time budget, after warm-up, the fraction of
    the budget spent mapped onto the steps after warm-up."""
    if cfg.time_budget_s <= 0 or step < cfg.warmup_steps:
        return step
    frac = min(1.0, seconds / cfg.time_budget_s)
    return cfg.warmup_steps + frac * max(0, cfg.steps - cfg.warmup_steps)


def make_optimizer(cfg: OptimConfig, net: torch.nn.Module) -> torch.optim.Optimizer:
    """The configured optimiser over ``net``'s parameters."""
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(
            net.parameters(), lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay
        )
    return torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
