"""``realdata``: import, calibrate, fuse, inspect and validate frame-format datasets."""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

from realdata.config import ConfigError
from realdata.frames import (
    OPTIONAL_IMAGES,
    FrameError,
    load_frame,
    read_dataset_meta,
    read_manifest,
)


def cmd_check(args: argparse.Namespace) -> int:
    """Open and validate every file of every frame; report each broken one."""
    try:
        read_dataset_meta(args.dataset)
        records = read_manifest(args.dataset)
    except FrameError as err:
        print(f"realdata check: {err}", file=sys.stderr)
        return 2
    bad = 0
    for rec in records:
        extras = [k for k in rec.paths if k in OPTIONAL_IMAGES]
        try:
            load_frame(args.dataset, rec, extras)
        except FrameError as err:
            bad += 1
            print(f"broken frame {rec.id}: {err}", file=sys.stderr)
    print(f"{len(records) - bad} of {len(records)} frames valid in {args.dataset}")
    return 1 if bad else 0


def cmd_info(args: argparse.Namespace) -> int:
    """Print the dataset's metadata and frame counts per split and domain."""
    try:
        meta = read_dataset_meta(args.dataset)
        records = read_manifest(args.dataset)
    except FrameError as err:
        print(f"realdata info: {err}", file=sys.stderr)
        return 2
    splits = Counter(r.split for r in records)
    scenes = len({r.scene for r in records})
    print(
        json.dumps(
            {
                "name": meta["name"],
                "domain": meta["domain"],
                "frames": len(records),
                "scenes": scenes,
                "splits": dict(splits),
            },
            indent=1,
        )
    )
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    """Import real captures (capture layout, RealSense dumps, ClearGrasp, .bag, a files spec)."""
    from realdata.importers import import_capture_layout

    try:
        n = import_capture_layout(
            args.layout,
            args.src,
            args.out,
            name=args.name,
            val_fraction=args.val_fraction,
            every=args.every,
        )
    except FrameError as err:
        print(f"realdata import: {err}", file=sys.stderr)
        return 2
    print(f"wrote {n} frames to {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="realdata", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    for name, func in (("check", cmd_check), ("info", cmd_info)):
        sp = sub.add_parser(name, help=func.__doc__.splitlines()[0])
        sp.add_argument(
            "dataset", type=Path, help="dataset root (with dataset.json and frames.jsonl)"
        )
        sp.set_defaults(func=func)
    from realdata.importers import LAYOUTS

    im = sub.add_parser("import", help=cmd_import.__doc__)
    im.add_argument(
        "src", type=Path, help="capture folder, dump folder, .bag file or files spec (YAML)"
    )
    im.add_argument("--layout", choices=LAYOUTS, required=True, help="how src is laid out")
    im.add_argument("--out", type=Path, required=True, help="frame-format dataset to write")
    im.add_argument("--name", default="", help="dataset name (default: src's name)")
    im.add_argument(
        "--val-fraction",
        type=float,
        default=1.0,
        help="fraction of scenes in the val split (1 = all: real data validates)",
    )
    im.add_argument("--every", type=int, default=30, help=".bag: keep every n-th frame pair")
    im.set_defaults(func=cmd_import)
    from realdata.nyuv2 import add_parser as add_nyuv2_parser

    add_nyuv2_parser(sub)
    from realdata.calibration import add_parsers as add_calibration_parsers

    add_calibration_parsers(sub)
    from realdata.fusion import add_parser as add_fusion_parser

    add_fusion_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Exit codes: 0 all good, 1 finished with broken items skipped (each named), 2 refused."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, FrameError, FileNotFoundError, ValueError) as err:
        print(f"realdata {args.command}: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
