"""Trial: what weight averaging and mirrored-frame averaging buy, from one training run.

    .venv/bin/python bench/averaging_trial.py --train DATA/pile --heldout DATA/pile_heldout \\
        --steps 880 --out RUN [--ema 0.98 0.995] [--set loss.part_weight=4.0]

Trains ``configs/train/learning.yaml`` (seed 0, cosine over ``--steps``) on ``--train`` while
keeping exponential moving averages of the weights (``--ema`` decays), then scores the last
weights and each average, one pass and averaged with the mirrored frame's prediction, on the
learning bench's two splits (``bench/learning.py``'s ``score``). Prints one line per variant
and writes ``RUN/trial.json``. The figures of docs/experiments.md's "Third round".
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.learning import load_split, network_predictor, score  # noqa: E402
from model.checkpoint import load_network  # noqa: E402
from model.train import TrainConfig, train  # noqa: E402
from realdata.config import load_config  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--train", type=Path, required=True)
    ap.add_argument("--heldout", type=Path, required=True)
    ap.add_argument("--steps", type=int, default=880)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--ema", nargs="*", type=float, default=[])
    ap.add_argument("--config", default="configs/train/learning.yaml")
    ap.add_argument("--set", nargs="*", default=[])
    args = ap.parse_args(argv)
    base = load_config(TrainConfig, args.config, args.set)
    torch.set_num_threads(base.threads)
    optim = dataclasses.replace(base.optim, steps=args.steps, schedule="cosine", restart_at=())
    cfg = dataclasses.replace(base, seed=0, tensorboard=False, optim=optim)
    splits = {"scenes": load_split(args.train), "objects": load_split(args.heldout)}
    emas: dict[float, torch.nn.Module] = {}

    def hook(state) -> None:
        with torch.no_grad():
            for decay in args.ema:
                if decay not in emas:
                    emas[decay] = copy.deepcopy(state.net)
                avg = emas[decay].state_dict().values()
                for pe, p in zip(avg, state.net.state_dict().values(), strict=True):
                    if pe.dtype.is_floating_point:
                        pe.mul_(decay).add_(p, alpha=1 - decay)
                    else:
                        pe.copy_(p)

    t0 = time.perf_counter()
    summary = train(cfg, [str(args.train)], args.out, "cpu", hooks=[hook])
    print(f"trained {summary['step']} steps in {(time.perf_counter() - t0) / 60:.1f} min")
    nets = {"last": load_network(args.out / "checkpoints" / "last.pt")}
    nets.update({f"ema{d}": n for d, n in emas.items()})
    results = {}
    for name, net in nets.items():
        net.eval()
        for flip in (False, True):
            for split, frames in splits.items():
                r = score(frames, network_predictor(net, cfg.model.fill, torch.device("cpu"), flip))
                results[f"{name} flip={flip} {split}"] = r
                print(name, "flip" if flip else "one pass", split,
                      {k: round(v, 2) for k, v in r.items()}, flush=True)  # fmt: skip
    (args.out / "trial.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
