"""``model``: train and evaluate depth completion networks."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from realdata.config import ConfigError, load_config
from realdata.frames import FrameError


def cmd_train(args: argparse.Namespace) -> int:
    from model.train import TrainConfig, train

    cfg = load_config(TrainConfig, args.config, args.set)
    summary = train(cfg, args.data, args.out, device=args.device)
    print(json.dumps(summary, indent=1))
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from model.evaluate import evaluate

    result = evaluate(
        args.checkpoint,
        args.data,
        args.out,
        split=args.split,
        device=args.device,
        figures=args.figures,
    )
    print((Path(args.out) / "report.md").read_text())
    return 0 if result["frames"] else 1


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="model", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train on the train split of a dataset (resumes a run folder)")
    t.add_argument("--config", type=Path, help="YAML preset of TrainConfig (configs/train/*.yaml)")
    t.add_argument("--data", type=Path, required=True, help="frame-format dataset root")
    t.add_argument("--out", type=Path, required=True, help="run folder")
    t.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N")
    t.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="dotted config overrides"
    )
    t.set_defaults(func=cmd_train)
    e = sub.add_parser("evaluate", help="score the network and classical fills on a split")
    e.add_argument("--checkpoint", type=Path, required=True)
    e.add_argument("--data", type=Path, required=True, help="frame-format dataset root")
    e.add_argument("--split", default="val", choices=["train", "val", "test"])
    e.add_argument(
        "--out", type=Path, required=True, help="folder for metrics.json, report.md, figures/"
    )
    e.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N")
    e.add_argument("--figures", type=int, default=4, help="number of sample figures")
    e.set_defaults(func=cmd_evaluate)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, FrameError, FileNotFoundError, ValueError) as err:
        print(f"model {args.command}: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
