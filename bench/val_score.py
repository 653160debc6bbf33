"""Score checkpoints on a training run's validation frames, as its trainer scored its own.

    .venv/bin/python bench/val_score.py --run runs/own_o05/d435 \
        --checkpoints runs/soup/d435/soup.pt [...] [--out FILE.json]

The run's config is its ``checkpoints/last.pt``'s ``train_config``: the val split of its data
sources (``data.sources``, or the ``--data`` roots its ``config.yaml`` names),
``eval.region``, ``eval.max_frames`` and the domains' ``val_weight``, one pass of the network
(:class:`model.hooks.Evaluator`, what writes ``eval.jsonl``). For a network made outside the
run, e.g. by ``model average``, scored as the run's own checkpoints were (the run's
``last.pt`` scored here gives its last ``eval.jsonl`` score). Prints one JSON line per
checkpoint (``score``, ``holes_MAE``, ``parts_holes_MAE`` in mm) and writes them to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model.checkpoint import load_checkpoint, load_network  # noqa: E402
from model.hooks import Evaluator  # noqa: E402
from model.train import TrainConfig, _sources  # noqa: E402
from realdata.config import from_dict  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", type=Path, required=True, help="a `model train` run folder")
    ap.add_argument("--checkpoints", type=Path, nargs="+", required=True)
    ap.add_argument("--out", type=Path, help="JSON file of the rows")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    last = args.run / "checkpoints" / "last.pt"
    ckpt = load_checkpoint(last)
    if "train_config" not in ckpt:
        raise SystemExit(f"{last}: holds no train_config (not a run's last.pt)")
    cfg = from_dict(TrainConfig, ckpt["train_config"], source=f"{last} train_config")
    roots = None if cfg.data.sources else yaml.safe_load((args.run / "config.yaml").read_text())
    sources = _sources(cfg, roots and roots["data"])
    evaluator = Evaluator(cfg, sources, torch.device("cpu"))
    rows = []
    for path in args.checkpoints:
        r = evaluator.run(load_network(path))
        row = {
            "run": str(args.run),
            "checkpoint": str(path),
            "region": r["region"],
            "frames": r["frames"],
            **{k: round(r[k] * 1000, 4) for k in ("score", "holes_MAE", "parts_holes_MAE")},
        }
        print(json.dumps(row), flush=True)
        rows.append(row)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
