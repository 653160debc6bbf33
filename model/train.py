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
    nyuv2/nyuv2_<k>/            source k of kind nyuv2, imported into the frame format

Under ``torchrun`` (one rank or more) the model is wrapped in DistributedDataParallel (NCCL
on GPUs, gloo on CPU); each rank takes its slice of the global batch; rank 0 alone writes.

Its configs are in :mod:`model.train_config` and its logs are read by :mod:`model.run_log`;
both are re-exported here.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import torch

from model.checkpoint import (
    load_checkpoint,
    model_config,
    remove_stale_temp_files,
    resolve_device,
    save_checkpoint,
)
from model.completers import fill_channels
from model.data import (
    MixedBatchSampler,
    MixedDataset,
    SourceConfig,
    build_loader,
    import_nyuv2_sources,
)
from model.distributed import (
    Dist,
    barrier,
    broadcast_flag,
    init_distributed,
    mean_over_ranks,
)
from model.hooks import (
    Hook,
    StepFunction,
    TensorBoard,
    default_hooks,
    fill_warnings,
    mixing_hint,
)
from model.losses import completion_loss
from model.network import DepthCompletionNet
from model.run_log import read_log, truncate_jsonl
from model.train_config import (
    OPTIMIZERS,
    SCHEDULES,
    SCORE_REGIONS,
    EvalConfig,
    OptimConfig,
    TrainConfig,
    lr_factor,
    make_optimizer,
    schedule_position,
)
from realdata import __version__
from realdata.config import to_dict, write_resolved

__all__ = [
    "OPTIMIZERS",
    "SCHEDULES",
    "SCORE_REGIONS",
    "EvalConfig",
    "OptimConfig",
    "TrainConfig",
    "TrainState",
    "Trainer",
    "make_optimizer",
    "read_log",
    "train",
]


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
        norms = [m for m in net.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
        self.frozen_norms = norms if cfg.freeze_norm_stats else []
        """BatchNorm layers held in eval mode while training (``freeze_norm_stats``)."""
        self.opt = make_optimizer(cfg.optim, net)
        self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, lambda s: lr_factor(s, cfg.optim))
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
            pos = schedule_position(s.step, s.train_seconds, cfg.optim)
            for g in opt.param_groups:
                g["lr"] = cfg.optim.lr * lr_factor(pos, cfg.optim)
        for m in self.frozen_norms:  # after every net.train() (the validation hook calls it)
            m.eval()
        batch = {k: v.to(self.dev, non_blocking=True) for k, v in batch.items()}
        with torch.autocast(self.dev.type, dtype=torch.float16, enabled=self.use_amp):
            outp = self.model(batch["rgb"], batch["fill"], batch["mask"], all_outputs=True)
        loss, terms = completion_loss(
            cfg.loss,
            batch,
            outp.depth.float(),
            [e.float() for e in outp.early],
            None if outp.rgb is None else outp.rgb.float(),
            None if outp.base is None else outp.base.float(),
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


def init_weights(path: str | Path, model_cfg, dev: torch.device) -> dict:
    """The network weights of checkpoint ``path`` (``init_from``), checked to fit ``model_cfg``.

    ValueError naming the file when its network is another one than ``model_cfg`` (the keys
    that differ are listed), FileNotFoundError when it is missing. The fill may differ when it
    has as many channels (e.g. ``colorization`` for ``colorization_half`` in a choice): the
    weights are the same network, fine-tuned onto the new fill (said on stderr)."""
    ckpt = load_checkpoint(path, dev)
    theirs, state = model_config(ckpt, source=str(path))
    if theirs.fill != model_cfg.fill and fill_channels(theirs.fill) == fill_channels(
        model_cfg.fill
    ):
        print(
            f"{path}: trained with fill {theirs.fill!r}, fine-tuned with {model_cfg.fill!r}",
            file=sys.stderr,
        )
        theirs = replace(theirs, fill=model_cfg.fill)
    if theirs != model_cfg:
        a, b = to_dict(theirs), to_dict(model_cfg)
        diff = {k: (a.get(k), b.get(k)) for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)}
        raise ValueError(
            f"{path}: init_from holds another network than this run's model config "
            f"(checkpoint, run): {diff}; set model.* to the checkpoint's"
        )
    return state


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
    sources = import_nyuv2_sources(_sources(cfg, data), out / "nyuv2", d.main, lambda: barrier(d))
    ckpt_path = out / "checkpoints" / "last.pt"
    ckpt = load_checkpoint(ckpt_path, dev) if ckpt_path.exists() else None
    if ckpt is not None and ckpt.get("train_config") != to_dict(cfg):
        raise ValueError(
            f"{ckpt_path}: this run folder holds a run with another config "
            f"(see {out / 'config.yaml'}); resume with the same config or use a new --out"
        )
    # checked before anything is written: a wrong init_from fails at once
    init_state = init_weights(cfg.init_from, cfg.model, dev) if cfg.init_from and not ckpt else None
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
            truncate_jsonl(out / "log.jsonl", state.step)
            truncate_jsonl(out / "eval.jsonl", state.step)
    elif init_state is not None:
        tr.net.load_state_dict(init_state)
        if d.main:
            print(f"network weights from {cfg.init_from}", file=sys.stderr)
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
    barrier(d)
    evals = out / "eval.jsonl"
    warnings = fill_warnings(read_log(out, "eval.jsonl")) if d.main and evals.exists() else []
    if warnings:
        warnings += mixing_hint(train_set.domains, cfg.model.norm)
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
