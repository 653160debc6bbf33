"""``model``: train, evaluate, run and export depth completion networks."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from realdata.config import ConfigError, load_config
from realdata.frames import FrameError

NO_FLIP_HELP = (
    "one pass of the network (default: the mean of the frame's and its mirror image's "
    "predictions, at twice the time)"
)


def cmd_train(args: argparse.Namespace) -> int:
    from model.train import TrainConfig, train

    cfg = load_config(TrainConfig, args.config, args.set)
    summary = train(cfg, args.data, args.out, device=args.device)
    print(json.dumps(summary, indent=1))
    if summary["skipped_frames"]:
        print(
            f"model train: finished, {summary['skipped_frames']} broken frame(s) skipped "
            "(named above)",
            file=sys.stderr,
        )
        return 1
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
        flip=not args.no_flip,
    )
    print((Path(args.out) / "report.md").read_text())
    return 0 if result["frames"] and not result["skipped"] else 1


def cmd_predict(args: argparse.Namespace) -> int:
    from model.inference import NetworkCompleter, predict_folder

    completer = NetworkCompleter(
        args.checkpoint,
        args.device,
        half=args.half,
        working_width=args.working_width,
        keep_valid=not args.refine_valid,
        flip=not args.no_flip,
        native_fill=args.native_fill,
        depth_resize=args.depth_resize,
    )
    summary = predict_folder(
        completer,
        args.input,
        args.output,
        split=args.split,
        depth_scale=args.depth_scale,
        fmt=args.format,
    )
    print(json.dumps(summary, indent=1))
    return 0 if summary["written"] and not summary["skipped"] else 1


def cmd_export(args: argparse.Namespace) -> int:
    from model.export import export_and_check

    result = export_and_check(args.checkpoint, args.onnx, args.height, args.width)
    print(json.dumps(result, indent=1))
    return 0


def cmd_average(args: argparse.Namespace) -> int:
    from model.checkpoint import average_checkpoints, save_checkpoint

    out = args.out.resolve()
    if any(Path(c).resolve() == out for c in args.checkpoints):
        raise ValueError(f"{args.out}: is one of the checkpoints to average; write elsewhere")
    save_checkpoint(average_checkpoints(args.checkpoints), args.out)
    print(f"{args.out}: the mean weights of {len(args.checkpoints)} checkpoints")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="model", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train on the train split of a dataset (resumes a run folder)")
    t.add_argument("--config", type=Path, help="YAML preset of TrainConfig (configs/train/*.yaml)")
    t.add_argument(
        "--data",
        type=Path,
        nargs="+",
        help="frame-format dataset root(s), each a source of weight 1; or set data.sources in "
        "the config for weights, domains, NYUv2 sources and splits",
    )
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
    e.add_argument("--no-flip", action="store_true", help=NO_FLIP_HELP)
    e.set_defaults(func=cmd_evaluate)
    pr = sub.add_parser(
        "predict",
        help="complete every frame of a folder (frame format, or RGB + uint16 depth PNG pairs)",
    )
    pr.add_argument("--checkpoint", type=Path, required=True)
    pr.add_argument(
        "--input",
        type=Path,
        required=True,
        help="frame-format dataset, or a folder of rgb/<name>.png + depth/<name>.png "
        "(or <name>_rgb.png + <name>_depth.png)",
    )
    pr.add_argument(
        "--output",
        type=Path,
        required=True,
        help="folder for <name>.<format> depth (not a folder holding the inputs)",
    )
    pr.add_argument("--split", default=None, choices=["train", "val", "test"])
    pr.add_argument(
        "--depth-scale",
        type=float,
        default=0.001,
        help="metres per unit of the PNG pairs' depth and of the written depth (default mm)",
    )
    pr.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N")
    pr.add_argument("--half", action="store_true", help="half precision (CUDA only)")
    pr.add_argument(
        "--format",
        default="png",
        choices=["png", "npy", "tiff"],
        help="png: uint16 in --depth-scale units; npy, tiff: float32 metres",
    )
    pr.add_argument(
        "--working-width",
        type=int,
        default=None,
        help="width in pixels the network runs at (0 = native); default: the training "
        "frames' pixel scale stored in the checkpoint (focal-length ratio when the frame's "
        "camera is known), native for checkpoints without one",
    )
    pr.add_argument(
        "--refine-valid",
        action="store_true",
        help="let the network change measured pixels too (default: they are kept exactly)",
    )
    pr.add_argument("--no-flip", action="store_true", help=NO_FLIP_HELP)
    pr.add_argument(
        "--native-fill",
        nargs="?",
        const=True,
        default=False,
        metavar="FILLS",
        help="on a resized frame, add the network's correction to the fill made at the "
        "frame's own resolution (a choice of fills: the full-size fills mixed by its "
        "weights; slower: the fills at full size); with FILLS (e.g. nearest, or a|b) only "
        "those of the choice at full size, the others resized back from the network's "
        "scale; default: its whole output is resized back",
    )
    pr.add_argument(
        "--depth-resize",
        default="area",
        choices=["area", "nearest"],
        help="how measured depth is resized to the network's scale: area = mean of the "
        "measured pixels each network pixel overlaps (default); nearest = one pixel each",
    )
    pr.set_defaults(func=cmd_predict)
    x = sub.add_parser("export", help="export to ONNX and check ONNX Runtime against PyTorch")
    x.add_argument("--checkpoint", type=Path, required=True)
    x.add_argument("--onnx", type=Path, required=True, help="output .onnx file")
    x.add_argument("--height", type=int, default=480, help="frame height, pixels")
    x.add_argument("--width", type=int, default=640, help="frame width, pixels")
    x.set_defaults(func=cmd_export)
    av = sub.add_parser(
        "average",
        help="one checkpoint of the mean weights of runs of one network (a model soup)",
    )
    av.add_argument(
        "--checkpoints",
        type=Path,
        nargs="+",
        required=True,
        help="checkpoints of one network config and pixel scale, e.g. fine-tunes of one start",
    )
    av.add_argument("--out", type=Path, required=True, help="output .pt file")
    av.set_defaults(func=cmd_average)
    ab = sub.add_parser(
        "ablate",
        help="train every config of an ablation set with one budget; table and curves",
    )
    ab.add_argument(
        "--set",
        dest="config_set",
        type=Path,
        nargs="+",
        required=True,
        help="folder of TrainConfig YAMLs (configs/ablation/incremental) or YAML files",
    )
    ab.add_argument("--data", type=Path, nargs="+", help="frame-format dataset root(s)")
    ab.add_argument("--out", type=Path, required=True, help="runs go to OUT/<set>/<name>/")
    ab.add_argument("--steps", type=int, help="optim.steps of every run (default: each config's)")
    ab.add_argument("--ray", action="store_true", help="run the experiments as local Ray tasks")
    ab.add_argument(
        "--set-override",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="dotted config overrides applied to every config",
    )
    ab.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N")
    ab.set_defaults(func=cmd_ablate)
    sr = sub.add_parser(
        "sim2real",
        help="same budget on real, real+NYUv2, real+NYUv2+synthetic; scored on real val",
    )
    sr.add_argument("--config", type=Path, help="YAML preset of TrainConfig (no data.sources)")
    sr.add_argument("--real", type=Path, required=True, help="real frame-format dataset root")
    sr.add_argument(
        "--nyuv2",
        type=Path,
        required=True,
        help="NYUv2 as a frame-format dataset, or the labeled .mat / an .h5 folder",
    )
    sr.add_argument("--synthetic", type=Path, required=True, help="synthetic dataset root")
    sr.add_argument("--out", type=Path, required=True, help="folder of the three runs")
    sr.add_argument("--steps", type=int, required=True, help="steps of every run")
    sr.add_argument(
        "--synthetic-share",
        type=float,
        default=1 / 3,
        help="share of training batches from the synthetic set (default 1/3: equal thirds)",
    )
    sr.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N")
    sr.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="dotted config overrides"
    )
    sr.set_defaults(func=cmd_sim2real)
    th = sub.add_parser(
        "tune-hparams",
        help="Optuna search of lr, decay, weight decay, criterion and loss weights (resumes)",
    )
    th.add_argument("--config", type=Path, help="YAML preset of TrainConfig to tune")
    th.add_argument("--data", type=Path, nargs="+", help="frame-format dataset root(s)")
    th.add_argument("--out", type=Path, required=True, help="folder of study.db and trials")
    th.add_argument("--trials", type=int, required=True, help="completed trials to reach")
    th.add_argument("--steps", type=int, required=True, help="steps per trial")
    th.add_argument("--seed", type=int, default=0, help="seed of the TPE sampler")
    th.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N")
    th.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="dotted config overrides"
    )
    th.set_defaults(func=cmd_tune_hparams)
    return p


def cmd_ablate(args: argparse.Namespace) -> int:
    from model.experiments import ablate

    result = ablate(
        args.config_set,
        args.data,
        args.out,
        device=args.device,
        steps=args.steps,
        overrides=args.set_override,
        ray=args.ray,
    )
    print(Path(result["table"]).read_text())
    return 0


def cmd_sim2real(args: argparse.Namespace) -> int:
    from model.experiments import sim2real
    from model.train import TrainConfig

    cfg = load_config(TrainConfig, args.config, args.set)
    sim2real(
        cfg,
        args.real,
        args.nyuv2,
        args.synthetic,
        args.out,
        args.steps,
        device=args.device,
        synthetic_share=args.synthetic_share,
    )
    print((Path(args.out) / "sim2real.md").read_text())
    return 0


def cmd_tune_hparams(args: argparse.Namespace) -> int:
    from model.train import TrainConfig

    try:
        from model.experiments import tune_hparams

        cfg = load_config(TrainConfig, args.config, args.set)
        tune_hparams(
            cfg, args.data, args.out, args.trials, args.steps, device=args.device, seed=args.seed
        )
    except ImportError as err:
        print(f"model tune-hparams: {err}", file=sys.stderr)
        return 2
    print((Path(args.out) / "trials.md").read_text())
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, FrameError, FileNotFoundError, ValueError) as err:
        print(f"model {args.command}: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
