"""``synth``: make synthetic scene batches."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from realdata.config import ConfigError, load_config
from realdata.frames import FrameError


def _load(args: argparse.Namespace):
    from synth.render import SynthConfig

    return load_config(SynthConfig, args.config, args.set)


def cmd_render(args: argparse.Namespace) -> int:
    from synth.render import parse_shard, render_batch

    cfg = _load(args)
    summary = render_batch(
        cfg,
        args.out,
        scenes=args.scenes,
        seed=args.seed,
        workers=args.workers,
        shard=parse_shard(args.shard),
        ray_address=args.ray,
        timeout_s=args.timeout,
        retries=args.retries,
    )
    print(json.dumps({k: v for k, v in summary.items()}, indent=1))
    if summary["failed"]:
        print(
            f"{len(summary['failed'])} scene(s) failed and were skipped "
            f"(see {Path(args.out) / 'failures.jsonl'}); completed scenes are kept "
            "and a rerun retries the failed ones",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_sample(args: argparse.Namespace) -> int:
    from synth.sampler import sample_scene

    cfg = _load(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for k in range(args.scenes):
        spec = sample_scene(cfg.scene, args.seed, k)
        (out / f"{spec.scene_id}.json").write_text(spec.to_json())
    print(f"wrote {args.scenes} scene specs to {out}")
    return 0


def cmd_preview(args: argparse.Namespace) -> int:
    from synth.preview import write_contact_sheet

    cfg = _load(args)
    path = write_contact_sheet(cfg, args.out, seed=args.seed, scenes=args.scenes)
    print(f"wrote {path}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    import dataclasses

    import yaml

    from realdata import __version__
    from realdata.config import to_dict
    from synth.tune import TuneConfig, load_target, report_figure, report_markdown, tune

    cfg = _load(args)
    tcfg = load_config(TuneConfig, args.tune, args.tune_set)
    frames = load_target(args.target, tcfg)
    record = tune(frames, cfg.artifacts.parametric, tcfg)
    tuned = dataclasses.replace(
        cfg,
        artifacts=dataclasses.replace(
            cfg.artifacts, model="parametric", parametric=record["tuned"]
        ),
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # A plain SynthConfig (usable as --config), the provenance in comments.
    header = (
        f"# Tuned by synth tune (metaldepth {__version__}) on {args.target}, starting from "
        f"{args.config or 'the defaults'};\n# report: {out.stem}_report.md. Distance "
        f"{record['distance_before']['total']:.4f} -> {record['distance_after']['total']:.4f}.\n"
    )
    out.write_text(header + yaml.safe_dump(to_dict(tuned), sort_keys=False))
    figure = out.with_name(out.stem + "_stats.png")
    report_figure(record, figure)
    (out.with_name(out.stem + "_report.md")).write_text(
        report_markdown(record, str(args.target), figure.name)
    )
    saved = {k: v for k, v in record.items() if k != "tuned"}
    saved["tuned"] = to_dict(record["tuned"])
    (out.with_name(out.stem + "_report.json")).write_text(json.dumps(saved, indent=1))
    b, a = record["distance_before"]["total"], record["distance_after"]["total"]
    print(f"distance {b:.4f} -> {a:.4f}; wrote {out} and {out.stem}_report.md")
    return 0


def cmd_degrade(args: argparse.Namespace) -> int:
    from synth.degrade_dataset import degrade_dataset

    cfg = _load(args)
    n = degrade_dataset(args.source, args.out, cfg.artifacts.parametric, seed=args.seed)
    print(f"wrote {n} frames to {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="synth", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--config", type=Path, help="YAML preset of SynthConfig (configs/synth/*.yaml)"
        )
        sp.add_argument("--out", type=Path, required=True, help="output folder")
        sp.add_argument(
            "--scenes", type=int, required=True, help="number of scenes (indices 0..N-1)"
        )
        sp.add_argument("--seed", type=int, default=0, help="batch seed")
        sp.add_argument(
            "--set", nargs="*", default=[], metavar="KEY=VALUE", help="dotted config overrides"
        )

    r = sub.add_parser(
        "render", help="render scenes into the frame format (resumes an existing batch)"
    )
    common(r)
    r.add_argument(
        "--workers",
        type=int,
        default=1,
        help="worker processes, one scene each at a time (0 = in process)",
    )
    r.add_argument(
        "--shard",
        default="0/1",
        metavar="i/N",
        help="render only scenes k with k %% N == i (shards may share --out)",
    )
    r.add_argument(
        "--ray",
        default=None,
        metavar="auto|ADDRESS",
        help="run one Ray task per scene: 'auto' starts a local cluster, or a cluster address",
    )
    r.add_argument("--timeout", type=float, default=1800.0, help="time limit of one scene, seconds")
    r.add_argument(
        "--retries", type=int, default=1, help="retries of a failed scene before it is skipped"
    )
    r.set_defaults(func=cmd_render)
    s = sub.add_parser("sample", help="write the SceneSpec JSON of each scene without rendering")
    common(s)
    s.set_defaults(func=cmd_sample)
    pv = sub.add_parser("preview", help="render a contact sheet (PNG) of random scenes")
    pv.add_argument("--config", type=Path, help="YAML preset of SynthConfig")
    pv.add_argument("--out", type=Path, required=True, help="PNG file to write")
    pv.add_argument("--scenes", type=int, default=16, help="number of scenes (tiles)")
    pv.add_argument("--seed", type=int, default=0, help="batch seed")
    pv.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="dotted config overrides"
    )
    pv.set_defaults(func=cmd_preview)
    t = sub.add_parser("tune", help="fit the parametric model to a target's (measured, truth)")
    t.add_argument("--target", type=Path, required=True, help="dataset of measured + truth")
    t.add_argument("--config", type=Path, help="SynthConfig preset to start from")
    t.add_argument("--out", type=Path, required=True, help="tuned SynthConfig YAML to write")
    t.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="dotted overrides of the SynthConfig",
    )
    t.add_argument("--tune", type=Path, default=None, help="TuneConfig preset (configs/tune)")
    t.add_argument(
        "--tune-set",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="dotted overrides of the TuneConfig, e.g. maxiter=5",
    )
    t.set_defaults(func=cmd_tune)
    d = sub.add_parser("degrade", help="re-make depth_raw of a dataset with the parametric model")
    d.add_argument("--source", type=Path, required=True, help="dataset with truth and passes")
    d.add_argument("--config", type=Path, help="SynthConfig whose artifacts.parametric is used")
    d.add_argument("--out", type=Path, required=True, help="new dataset folder")
    d.add_argument("--seed", type=int, default=0, help="seed of the model's generators")
    d.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="dotted config overrides"
    )
    d.set_defaults(func=cmd_degrade)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as err:
        print(f"synth: config error: {err}", file=sys.stderr)
        return 2
    except (FrameError, ValueError) as err:
        print(f"synth {args.command}: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
