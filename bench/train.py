"""Training benchmark: training samples/s against loader samples/s, in one run.

    .venv/bin/python bench/train.py [--data runs/demo/data] [--config C] [--steps 20]
        [--batch 8] [--crop 128 160] [--workers 2] [--redegrade] [--formats fp32 ...]
        [--device cpu] [--amp] [--out bench/results] [--name train]

1. Loader: ``model.data.MixedDataset`` over the train split of ``--data`` (frames decoded
   and filled up front: ``cache=True``, as training uses it), the mixed-domain batch sampler
   and a DataLoader with ``--workers`` workers doing the per-sample augmentation (crop, flip,
   scale, colour jitter); samples/s = batch x batches / seconds over ``--steps`` batches
   after 2 warm-up batches (workers started). With ``--redegrade`` every sample gets a fresh
   parametric artifact draw and its fill (``--config``'s ``model.fill``) in the workers, as
   ``data.redegrade`` trains.
2. Step: ``--config``'s model and loss (default the paper's full model, ``ours.yaml``; its
   ``threads``, if set, are torch's) on batches of the same size held in memory: forward,
   loss, backward, optimiser step; s/step as the median of 5 rounds of ``--steps`` / 5
   steps after 2 warm-ups. With ``--device cuda --amp``: float16 autocast. ``--formats``
   measures memory and precision formats in the same process, round by round in turn, so
   drift of the machine hits them alike: ``fp32`` (contiguous), ``channels_last``, ``bf16``
   (bfloat16 autocast on the device), ``bf16_channels_last``, ``fp16`` (float16 autocast with a
   gradient scaler, as ``optim.amp`` trains; CUDA only).

Goal: the loader at least 2x faster than the step, so training never waits for data. Without
``--data`` a toy dataset is made in a temporary folder. Writes ``<--name>.json`` / ``.md``
(``_cuda`` added on a GPU).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import cpu_model  # noqa: E402
from model.checkpoint import resolve_device  # noqa: E402
from model.data import (  # noqa: E402
    AugmentConfig,
    MixedBatchSampler,
    MixedDataset,
    SourceConfig,
    build_loader,
)
from model.losses import completion_loss  # noqa: E402
from model.network import DepthCompletionNet  # noqa: E402
from model.train import TrainConfig, make_optimizer  # noqa: E402
from realdata.config import load_config  # noqa: E402


def bench_loader(root: Path, args, fill: str) -> dict:
    aug = AugmentConfig(
        crop_hw=tuple(args.crop), hflip=True, scale_range=(0.9, 1.1), color_jitter=0.1
    )
    t = time.perf_counter()
    source = SourceConfig(path=str(root), redegrade=args.redegrade)
    ds = MixedDataset([source], "train", fill, aug, True)
    prepare = time.perf_counter() - t
    sampler = MixedBatchSampler(
        ds.domains, {d: 1.0 for d in set(ds.domains)}, args.batch, seed=0, steps=args.steps + 2
    )
    loader = build_loader(ds, sampler, args.workers, pin_memory=args.device.startswith("cuda"))
    it = iter(loader)
    for _ in range(2):
        next(it)
    t = time.perf_counter()
    n = 0
    for batch in it:
        n += batch["rgb"].shape[0]
    dt = time.perf_counter() - t
    return {"frames": len(ds), "prepare_s": prepare, "samples_per_s": n / dt, "batch": batch}


FORMATS = ("fp32", "channels_last", "bf16", "bf16_channels_last", "fp16")


def bench_step(cfg: TrainConfig, batch: dict, args) -> dict:
    """s/step (median over rounds) and samples/s per format of ``args.formats``."""
    dev = resolve_device(args.device)
    use_amp = args.amp and dev.type == "cuda"
    if "fp16" in args.formats and dev.type != "cuda":
        raise ValueError("format fp16 (float16 autocast, gradient scaler) needs --device cuda")
    steps = {}
    for fmt in args.formats:
        torch.manual_seed(0)
        net = DepthCompletionNet(cfg.model).to(dev).train()
        layout = torch.channels_last if "channels_last" in fmt else torch.contiguous_format
        net = net.to(memory_format=layout)
        opt = make_optimizer(cfg.optim, net)
        half = use_amp or fmt == "fp16"
        scaler = torch.amp.GradScaler("cuda", enabled=half)
        b = {
            k: v.to(dev).contiguous(memory_format=layout) if v.dim() == 4 else v.to(dev)
            for k, v in batch.items()
        }
        dtype = torch.bfloat16 if fmt.startswith("bf16") else torch.float16
        autocast = fmt.startswith("bf16") or half

        def step(net=net, opt=opt, scaler=scaler, b=b, dtype=dtype, autocast=autocast):
            with torch.autocast(dev.type, dtype=dtype, enabled=autocast):
                out = net(b["rgb"], b["fill"], b["mask"], all_outputs=True)
            loss, _ = completion_loss(
                cfg.loss, b, out.depth.float(), [e.float() for e in out.early]
            )
            opt.zero_grad(set_to_none=True)
            scaler.scale(loss).backward()
            scaler.step(opt)
            scaler.update()

        for _ in range(2):
            step()
        steps[fmt] = step
    rounds, per_round = 5, max(1, args.steps // 5)
    times: dict[str, list[float]] = {f: [] for f in steps}
    for _ in range(rounds):
        for fmt, step in steps.items():
            if dev.type == "cuda":
                torch.cuda.synchronize()
            t = time.perf_counter()
            for _ in range(per_round):
                step()
            if dev.type == "cuda":
                torch.cuda.synchronize()
            times[fmt].append((time.perf_counter() - t) / per_round)
    n = batch["rgb"].shape[0]
    out = {}
    for fmt, ts in times.items():
        med = sorted(ts)[len(ts) // 2]
        out[fmt] = {"s_per_step": med, "samples_per_s": n / med, "rounds_s_per_step": ts}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path)
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "train" / "ours.yaml")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--crop", type=int, nargs=2, default=[128, 160])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--amp", action="store_true")
    ap.add_argument("--redegrade", action="store_true", help="online re-degradation in the loader")
    ap.add_argument("--formats", nargs="+", default=["fp32"], choices=FORMATS)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--name", default="train", help="output file stem")
    args = ap.parse_args()
    cfg = load_config(TrainConfig, args.config)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    with tempfile.TemporaryDirectory() as tmp:
        root = args.data
        if root is None:
            from realdata.toy import make_toy_dataset

            root = make_toy_dataset(Path(tmp) / "toy", scenes=8, views=4, w=320, h=240)
        loader = bench_loader(root, args, cfg.model.fill)
    step = bench_step(cfg, loader.pop("batch"), args)
    first = step[args.formats[0]]
    result = {
        "device": args.device,
        "cpu": cpu_model(),
        "amp": args.amp,
        "threads": torch.get_num_threads(),
        "cpus": os.cpu_count(),
        "config": str(args.config),
        "data": str(args.data or "toy 320x240"),
        "batch": args.batch,
        "crop_hw": args.crop,
        "workers": args.workers,
        "redegrade": args.redegrade,
        "loader": loader,
        "step": first,
        "formats": step,
        "loader_over_step": loader["samples_per_s"] / first["samples_per_s"],
        "loadavg": os.getloadavg(),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.name + ("" if args.device == "cpu" else "_cuda")
    (args.out / f"{stem}.json").write_text(json.dumps(result, indent=1))
    md = (
        f"{result['cpu']}, {result['cpus']} cores; device {args.device}"
        f"{' AMP' if args.amp else ''}, {result['threads']} torch threads, `{args.config}`, data "
        f"{result['data']} ({loader['frames']} train frames), batch {args.batch}, crop "
        f"{args.crop[0]}x{args.crop[1]}, {args.workers} loader workers"
        f"{', online re-degradation' if args.redegrade else ''}; load average "
        f"{result['loadavg'][0]:.2f}.\n\n| what | samples/s | s/batch |\n|---|---:|---:|\n"
        f"| loader (augmentation, collation) | {loader['samples_per_s']:.1f} | "
        f"{args.batch / loader['samples_per_s']:.3f} |\n"
    )
    for fmt, m in step.items():
        md += f"| training step, {fmt} | {m['samples_per_s']:.1f} | {m['s_per_step']:.3f} |\n"
    md += f"| loader / step ({args.formats[0]}; goal >= 2) | {result['loader_over_step']:.1f} | |\n"
    (args.out / f"{stem}.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
