"""Hole transfer at many placements: one real sensor's holes laid over another's frames, moved.

    .venv/bin/python bench/real_placements.py --sets DATA/real --pairs d435:d415 d415:d435 \
        --placements 8 --seed 0 --out DATA/placements

``bench/real_set.py`` lays each hole mask once, where it lies in its own frame. Where a
sensor has one frame and one mask of its aspect ratio (the D435 and the D415: each scored
only under the other's holes), its row is one placement of one mask: a few hole blobs decide
it. Here, for each ``TARGET:MASK`` pair of datasets of ``DATA/real/imported``, the first
frame of ``MASK`` gives the holes (as ``bench/real_set.py`` takes them) and they are laid over
every frame of ``TARGET`` at ``--placements`` placements: the first as ``bench/real_set.py``
lays it, the others mirrored and shifted circularly at random (the generator seeded by
``--seed``, as ``transfer_holes`` moves holes in training). The result is a sets folder
``OUT`` that ``bench/real.py`` and ``bench/real_loso.py`` score as they score ``DATA/real``
(``OUT/transfer``, views ``holes_<mask>_p<k>``; ``OUT/imported`` links to the frames).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench.real_set import MASK_BOX  # noqa: E402
from realdata.frames import iter_frames, report_broken_frame  # noqa: E402
from realdata.hole_transfer import (  # noqa: E402
    HoleMask,
    hole_mask,
    moved_holes,
    write_transfer_dataset,
)


def placements(holes: np.ndarray, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``n`` (H, W) bool placements of ``holes``: itself, then
    :func:`realdata.hole_transfer.moved_holes` of it."""
    return [holes] + [moved_holes(holes, rng) for _ in range(n - 1)]


def write_placements(
    sets: Path, pairs: list[tuple[str, str]], n: int, seed: int, out: Path
) -> list[dict]:
    """Write ``out/transfer`` for every ``(target, mask)`` pair (dataset names) at ``n``
    placements and link ``out/imported``; returns :func:`write_transfer_dataset`'s report. A
    missing dataset raises, naming it, before anything is written."""
    imported = sets / "imported"
    for name in {x for p in pairs for x in p}:
        if not (imported / name / "frames.jsonl").is_file():
            raise FileNotFoundError(f"{imported / name}: no frames.jsonl (bench/real_set.py)")
    if n < 1:
        raise ValueError(f"--placements must be at least 1, got {n}")
    rng = np.random.default_rng(seed)
    report = []
    for target, source in pairs:
        first = next(iter_frames(imported / source, on_error=report_broken_frame))
        holes = hole_mask(first.depth_raw, MASK_BOX.get(source))
        masks = [
            HoleMask(f"{source}_p{k:02d}", source, m)
            for k, m in enumerate(placements(holes, n, rng))
        ]
        targets = [
            (target, f) for f in iter_frames(imported / target, on_error=report_broken_frame)
        ]
        report += write_transfer_dataset(targets, masks, out / "transfer", aspect_tolerance=0.12)
    link = out / "imported"
    if not link.exists():
        link.symlink_to(imported.resolve(), target_is_directory=True)
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=Path, required=True, help="bench/real_set.py's --out")
    ap.add_argument("--pairs", nargs="+", required=True, metavar="TARGET:MASK")
    ap.add_argument("--placements", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    pairs = []
    for p in args.pairs:
        target, sep, source = p.partition(":")
        if not sep or not target or not source or target == source:
            ap.error(f"--pairs {p!r}: expected TARGET:MASK, two different datasets")
        pairs.append((target, source))
    report = write_placements(args.sets, pairs, args.placements, args.seed, args.out)
    (args.out / "placements.json").write_text(json.dumps(
        {"pairs": args.pairs, "placements": args.placements, "seed": args.seed,
         "transfer": report}, indent=1))  # fmt: skip
    written = sum(1 for r in report if r.get("written"))
    print(f"{args.out / 'transfer'}: {written} of {len(report)} pairs written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
