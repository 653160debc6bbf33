"""Why a mixed-domain run stays at its fill: what each source feeds the network, and what a
checkpoint does on each source's holes.

    .venv/bin/python bench/mixing_probe.py --source real=/work/runs/as16_fused \\
        --source nyuv2=/work/runs/nyu_standin [--checkpoint RUN/checkpoints/best.pt ...]

For every source: the per-sample centred depth input the network sees (|fill - mean| in cm,
over 40 training crops of 128x160 with the default seed) and the residual its holes ask for
(|truth - fill| in cm); for every checkpoint and source split: the mean |prediction - fill| on
the holes (how far the network moves off its fill) and the holes MAE of network and fill, in
mm, and the gradient norm one batch of the source gives (``--config``'s loss). Prints markdown
tables; docs/experiments.md ("Sim-to-real with the shipped network").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model.checkpoint import load_network  # noqa: E402
from model.data import AugmentConfig, MixedDataset, SourceConfig  # noqa: E402
from model.losses import LossConfig, completion_loss  # noqa: E402
from model.train_config import TrainConfig  # noqa: E402
from realdata.config import load_config  # noqa: E402


def input_stats(path: str, domain: str, fill: str, crops: int = 40) -> dict:
    """Percentiles (cm) of the centred depth input and of the residual wanted on holes."""
    aug = AugmentConfig(crop_hw=(128, 160), hflip=True)
    ds = MixedDataset((SourceConfig(path, domain=domain),), "train", fill, aug, True)
    depth, wanted = [], []
    for k in range(crops):
        s = ds[(k % len(ds), k)]
        f, gt = s["fill"][0], s["depth_gt"][0]
        known = f > 0
        if known.any():
            depth.append(((f - f[known].mean()) / 0.01)[known].abs().numpy())
        holes = (gt > 0) & (s["mask"][0] == 0)
        wanted.append(((gt - f) / 0.01)[holes].abs().numpy())
    d, w = np.concatenate(depth), np.concatenate(wanted)
    return {"depth_p50": np.percentile(d, 50), "depth_p95": np.percentile(d, 95),
            "wanted_p50": np.percentile(w, 50), "wanted_p95": np.percentile(w, 95)}  # fmt: skip


@torch.inference_mode()
def moves(net, path: str, domain: str, split: str) -> dict:
    """Mean |prediction - fill|, network and fill MAE on the holes of ``split``, mm."""
    ds = MixedDataset((SourceConfig(path, domain=domain),), split, net.cfg.fill, None, True)
    off, e_net, e_fill = [], [], []
    for i in range(len(ds)):
        s = ds[i]
        b = {k: v[None] for k, v in s.items()}
        p = net(b["rgb"], b["fill"], b["mask"])[0, 0].numpy()
        f, gt, raw = s["fill"][0].numpy(), s["depth_gt"][0].numpy(), s["depth_raw"][0].numpy()
        h = (gt > 0) & (raw <= 0)
        off.append(np.abs(p - f)[h])
        e_net.append(np.abs(p - gt)[h])
        e_fill.append(np.abs(f - gt)[h])
    return {k: float(np.concatenate(v).mean() * 1000) for k, v in
            (("off_fill", off), ("net", e_net), ("fill", e_fill))}  # fmt: skip


def grad_norms(net, path: str, domain: str, loss: LossConfig, batches: int = 3) -> float:
    """Mean gradient norm (all parameters, train mode) of the training loss on ``batches``
    one-domain batches of 8 crops of 128x160 from ``path``: how hard each source pulls."""
    aug = AugmentConfig(crop_hw=(128, 160), hflip=True)
    ds = MixedDataset((SourceConfig(path, domain=domain),), "train", net.cfg.fill, aug, True)
    net.train()
    norms = []
    for r in range(batches):
        samples = [ds[((r * 8 + k) % len(ds), 1000 + r * 8 + k)] for k in range(8)]
        b = {k: torch.stack([s[k] for s in samples]) for k in samples[0]}
        net.zero_grad()
        total, _ = completion_loss(loss, b, net(b["rgb"], b["fill"], b["mask"]))
        total.backward()
        norms.append(torch.cat([p.grad.flatten() for p in net.parameters() if p.grad is not None])
                     .norm().item())  # fmt: skip
    net.eval()
    return float(np.mean(norms))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", action="append", required=True, metavar="DOMAIN=PATH")
    ap.add_argument("--checkpoint", action="append", default=[])
    ap.add_argument("--fill", default="joint_bilateral")
    ap.add_argument("--config", default="configs/train/learning.yaml", help="its loss is used")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    sources = [tuple(s.split("=", 1)) for s in args.source]
    print("| source | centred depth in, cm (p50 / p95) | residual wanted on holes, cm "
          "(p50 / p95) |")  # fmt: skip
    print("|---|---:|---:|")
    for dom, path in sources:
        st = input_stats(path, dom, args.fill)
        print(f"| {dom} | {st['depth_p50']:.1f} / {st['depth_p95']:.1f} | "
              f"{st['wanted_p50']:.2f} / {st['wanted_p95']:.1f} |")  # fmt: skip
    for ck in args.checkpoint:
        net = load_network(ck).eval()
        print(f"\n`{ck}`\n")
        print("| source | split | mean \\|pred - fill\\| on holes | network MAE | fill MAE | "
              "gradient norm of a batch |")  # fmt: skip
        print("|---|---|---:|---:|---:|---:|")
        loss = load_config(TrainConfig, args.config).loss
        # every evaluation first: the gradient pass runs in train mode, which moves
        # BatchNorm's running statistics
        scored = {(d, sp): moves(net, p, d, sp) for d, p in sources for sp in ("train", "val")}
        for dom, path in sources:
            g = grad_norms(net, path, dom, loss)
            for split in ("train", "val"):
                m = scored[(dom, split)]
                row = f"{m['off_fill']:.2f} | {m['net']:.2f} | {m['fill']:.2f}"
                print(f"| {dom} | {split} | {row} | {f'{g:.4f}' if split == 'train' else ''} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
