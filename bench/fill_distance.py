"""Which classical fill is nearest the truth, by how far a hole is from the nearest measurement.

    .venv/bin/python bench/fill_distance.py --data DATA [--split val] [--frames 40] \
        [--methods nearest joint_bilateral colorization] [--enlarge K] [--seed 0] [--out DIR]

For the frames of ``--split`` of a frame-format dataset (the pile's val split, or a set of
``bench/real_set.py`` such as ``transfer``), every hole pixel with truth is binned by its
distance (px, at the frame's own resolution) to the nearest measured pixel
(``bench/hole_distance.py``'s bins); per bin, the MAE of each fill and the share of the
bin's pixels where it is the nearest to the truth. A network that chooses between
fills learns that choice from its training frames: where those have no far holes, or favour
another fill in them than the frames it is used on, its choice there is extrapolated.
``--enlarge K``: each frame's holes are first joined with its own hole mask enlarged K times (a
window of 1/K of the frame, at a place drawn from ``--seed``, resized onto the whole frame by
nearest neighbour): far holes on that frame's geometry. ``--moved N``: instead of its own
holes, each frame is scored under N draws of another of its dataset's frames' holes (its own
for a dataset of one frame), mirrored and shifted, as the trainer's ``transfer_holes: 1.0``
gives them (``model.data.MixedDataset``; a set of ``bench/real_selfsup_set.py``, whose truth is
the measurement itself, is scored as the tuning on it sees it). Writes ``fill_distance.json`` (rows
``{"distance_px", "method", "mae_mm", "pixels", "closest_share"}``) and ``fill_distance.md``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.hole_distance import DISTANCE_BINS, bin_label, distance_bin, hole_distance  # noqa: E402
from bench.machine import run_meta  # noqa: E402
from bench.real import write_results  # noqa: E402
from model.completers import get_completer  # noqa: E402
from realdata.frames import iter_frames, report_broken_frame  # noqa: E402

METHODS = ("nearest", "joint_bilateral", "colorization")


def enlarged_holes(depth_raw: np.ndarray, k: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W) float32 metres: ``depth_raw`` with its holes joined by its hole mask enlarged
    ``k`` times (a random window of 1/k of the frame resized onto it by nearest neighbour)."""
    h, w = depth_raw.shape
    ch, cw = max(1, round(h / k)), max(1, round(w / k))
    y0, x0 = int(rng.integers(0, h - ch + 1)), int(rng.integers(0, w - cw + 1))
    holes = (depth_raw <= 0).astype(np.uint8)[y0 : y0 + ch, x0 : x0 + cw]
    big = cv2.resize(holes, (w, h), interpolation=cv2.INTER_NEAREST) > 0
    return np.where(big, 0.0, depth_raw).astype(np.float32)


def _cases(data: Path, split: str, enlarge: float, moved: int, seed: int):
    """(id, rgb, depth_raw, depth_gt) to score: each frame of ``split`` with its own holes
    (enlarged with ``enlarge`` > 1), or ``moved`` draws of moved holes each."""
    if moved:
        import torch

        from model.data import SourceConfig
        from model.data.mixed import MixedDataset

        ds = MixedDataset([SourceConfig(str(data), transfer_holes=1.0)], split)
        for i in range(len(ds)):
            for k in range(moved):
                s = ds[(i, seed * 100003 + i * moved + k)]
                rgb = (s["rgb"].permute(1, 2, 0) * 255).round().to(torch.uint8).numpy()
                yield f"{i}/{k}", rgb, s["depth_raw"][0].numpy(), s["depth_gt"][0].numpy()
        return
    rng = np.random.default_rng(seed)
    for f in iter_frames(data, on_error=report_broken_frame):
        if f.record.split == split:
            raw = enlarged_holes(f.depth_raw, enlarge, rng) if enlarge > 1 else f.depth_raw
            yield f.record.id, f.rgb, raw, f.depth_gt


def run(
    data: Path,
    split: str,
    frames: int,
    methods: list[str],
    enlarge: float,
    seed: int,
    moved: int = 0,
) -> tuple[list[dict], int]:
    """Rows per (distance bin, method) pooled over the first ``frames`` frames of ``split``
    (0: all; with ``moved``, draws); and how many were scored."""
    if enlarge < 1:
        raise ValueError(f"--enlarge must be at least 1, got {enlarge}")
    if moved < 0 or (moved and enlarge > 1):
        raise ValueError(f"--moved must be >= 0 and not with --enlarge, got {moved}")
    completers = {m: get_completer(m) for m in methods}
    nb = len(DISTANCE_BINS)
    err = np.zeros((nb, len(methods)))
    closest = np.zeros((nb, len(methods)))
    pixels = np.zeros(nb, dtype=np.int64)
    n = 0
    for fid, rgb, raw, truth in _cases(data, split, enlarge, moved, seed):
        mask = (raw <= 0) & (truth > 0)
        if not mask.any():
            continue
        gt = truth[mask]
        filled = [c.complete(rgb, raw, None) for c in completers.values()]
        e = np.stack([np.abs(d[mask] - gt) for d in filled])
        b = distance_bin(hole_distance(raw)[mask])
        best = e.argmin(0)
        for i in range(nb):
            sel = b == i
            pixels[i] += int(sel.sum())
            err[i] += e[:, sel].sum(1)
            closest[i] += [(best[sel] == j).sum() for j in range(len(methods))]
        n += 1
        print(f"{fid}: done", file=sys.stderr, flush=True)
        if frames and n >= frames:
            break
    rows = [
        {
            "distance_px": bin_label(i),
            "method": m,
            "mae_mm": float(err[i, j] / pixels[i] * 1000),
            "pixels": int(pixels[i]),
            "closest_share": float(closest[i, j] / pixels[i]),
        }
        for i in range(nb)
        if pixels[i]
        for j, m in enumerate(methods)
    ]
    return rows, n


def markdown(rows: list[dict], meta: dict) -> str:
    methods = list(dict.fromkeys(r["method"] for r in rows))
    got = {(r["distance_px"], r["method"]): r for r in rows}
    total = sum(r["pixels"] for r in rows if r["method"] == methods[0])
    lines = [
        "# Classical fills by distance to the nearest measured pixel",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['frames']} frames of `{meta['data']}` ({meta['split']} split), "
        + (
            f"each under another frame's holes, moved ({meta['moved']} draws a frame)"
            if meta.get("moved")
            else f"holes enlarged x{meta['enlarge']:g}"
        )
        + ". MAE in mm over the hole pixels with truth; `closest`: the share "
        "of the bin's pixels where each fill is the nearest to the truth.",
        "",
        "| distance (px) | pixels | share of pixels | "
        + " | ".join(methods)
        + " | closest ("
        + " / ".join(methods)
        + ") |",
        "|---|---:|---:|" + "---:|" * len(methods) + "---|",
    ]
    for lab in dict.fromkeys(r["distance_px"] for r in rows):
        k = got[(lab, methods[0])]["pixels"]
        cells = [f"{got[(lab, m)]['mae_mm']:.2f}" for m in methods]
        share = " / ".join(f"{got[(lab, m)]['closest_share']:.2f}" for m in methods)
        lines.append(f"| {lab} | {k} | {k / total:.3f} | " + " | ".join(cells) + f" | {share} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True, help="a frame-format dataset")
    ap.add_argument("--split", default="val")
    ap.add_argument("--frames", type=int, default=40, help="at most this many (0: all)")
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--enlarge", type=float, default=1.0)
    ap.add_argument("--moved", type=int, default=0, help="draws of moved holes a frame")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="folder for the JSON and markdown")
    args = ap.parse_args(argv)
    rows, n = run(
        args.data, args.split, args.frames, args.methods, args.enlarge, args.seed, args.moved
    )
    if not rows:
        print(f"{args.data}: no {args.split} frame with scored holes", file=sys.stderr)
        return 2
    meta = run_meta(
        "bench/fill_distance.py", argv, data=str(args.data), split=args.split, frames=n,
        enlarge=args.enlarge, moved=args.moved,
    )  # fmt: skip
    text = markdown(rows, meta)
    if args.out is None:
        print(text)
    else:
        write_results(args.out, "fill_distance", {"meta": meta, "rows": rows}, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
