"""Where a network with a choice of fills gains or loses on real frames: its choice, its correction.

    .venv/bin/python bench/real_base.py --sets DATA/real --checkpoint CKPT [--out DIR]

For a residual network whose ``model.fill`` is a choice ``a|b...``, on the sets of
``bench/real_set.py`` (as ``bench/real.py`` scores them, holes MAE in mm pooled per sensor,
measured pixels kept), through :class:`model.inference.NetworkCompleter`'s default path
(the frame resized to the network's scale and its output resized back bilinearly):

- ``network``: the network (``bench/real.py``'s ``network``);
- ``base``: the same forward pass with the correction zeroed, i.e. the gated or softmax mix of
  the fills the network chose, alone;
- ``scaled_<fill>``: each fill of the choice made at the network's scale and resized back
  like the network's output (no network), and ``scaled_mean`` their mean (``bench/real.py``'s
  ``network_fill``);
- ``scaled_oracle``: per pixel the scaled fill nearest the truth: a bound on what a per-pixel
  choice alone could reach, not a method.

``network`` against ``base`` says what the correction adds; ``base`` against the
``scaled_`` fills says how well the choice picks on frames unlike its training data. The
same, split by how far a scored pixel is from the nearest measured one at the network's
scale (``bench/hole_distance.py``'s bins, px), says where in a hole the choice loses. Writes
``real_base.json`` (``rows``: ``{"set", "sensor", "method", "mae_mm", "pixels"}``;
``by_distance``: the same with ``distance_px`` and, for each ``scaled_<fill>``,
``oracle_share``, the share of the bin's pixels where that fill is the nearest to the truth)
and ``real_base.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.hole_distance import DISTANCE_BINS, bin_label, distance_bin, hole_distance  # noqa: E402
from bench.machine import run_meta  # noqa: E402
from bench.real import scored_frames  # noqa: E402
from model.completers import check_fill, fill_channels, fill_stack  # noqa: E402
from model.inference import NetworkCompleter, resize_frame  # noqa: E402


class _ZeroCorrection:
    """Forward hook on the head: while ``on``, the correction channel (0) is zeroed, so the
    network returns its base."""

    def __init__(self) -> None:
        self.on = False

    def __call__(self, module, inputs, out: torch.Tensor) -> torch.Tensor | None:
        if not self.on:
            return None
        out = out.clone()
        out[:, 0] = 0
        return out


def run(sets: Path, checkpoint: Path, device: str) -> tuple[list[dict], list[dict], str]:
    """One row per (set, sensor, method): MAE pooled over the scored holes; the same per
    distance bin; and the fill."""
    net = NetworkCompleter(checkpoint, device, keep_valid=True)
    if not net.net.cfg.residual or fill_channels(net.fill) < 2:
        raise ValueError(
            f"{checkpoint}: needs a residual network with a choice of fills (model.fill a|b...), "
            f"got residual {net.net.cfg.residual}, fill {net.fill!r}"
        )
    zero = _ZeroCorrection()
    net.net.head.register_forward_hook(zero)
    names = check_fill(net.fill)
    acc: dict[tuple, list[float]] = defaultdict(lambda: [0.0, 0])
    by_bin: dict[tuple, list[float]] = defaultdict(lambda: [0.0, 0, 0])
    for set_name, f, mask, sensor in scored_frames(sets):
        gt = f.depth_gt[mask]
        measured = f.depth_raw > 0
        out = {"network": net.complete(f.rgb, f.depth_raw, f.camera)}
        zero.on = True
        try:
            out["base"] = net.complete(f.rgb, f.depth_raw, f.camera)
        finally:
            zero.on = False
        h, w = f.depth_raw.shape
        small = resize_frame(f.rgb, f.depth_raw, net.scale(w, f.camera), net.depth_resize)
        stack = fill_stack(net.fill, *small)
        back = [
            cv2.resize(s.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR) for s in stack
        ]
        for name, b in zip(names, back, strict=True):
            out[f"scaled_{name}"] = np.where(measured, f.depth_raw, b)
        # distance (px at the network's scale) to the nearest measured pixel there
        dist = cv2.resize(hole_distance(small[1]), (w, h), interpolation=cv2.INTER_LINEAR)
        bins = distance_bin(dist[mask])
        in_bin = [bins == i for i in range(len(DISTANCE_BINS))]
        out["scaled_mean"] = np.where(measured, f.depth_raw, np.mean(back, axis=0))
        errors = {k: np.abs(v[mask] - gt) for k, v in out.items()}
        closest = np.argmin([errors[f"scaled_{n}"] for n in names], axis=0)
        errors["scaled_oracle"] = np.min([errors[f"scaled_{n}"] for n in names], axis=0)
        for k, e in errors.items():
            a = acc[(set_name, sensor, k)]
            a[0] += float(e.sum())
            a[1] += int(e.size)
            fill = names.index(k[7:]) if k.startswith("scaled_") and k[7:] in names else None
            for i, sel in enumerate(in_bin):
                b = by_bin[(set_name, sensor, k, i)]
                b[0] += float(e[sel].sum())
                b[1] += int(sel.sum())
                if fill is not None:
                    b[2] += int((closest[sel] == fill).sum())
        print(f"{set_name}/{f.record.id}: done", file=sys.stderr, flush=True)
    rows = [
        {"set": s, "sensor": n, "method": m, "mae_mm": t / k * 1000, "pixels": k}
        for (s, n, m), (t, k) in acc.items()
    ]
    fills = {f"scaled_{n}" for n in names}
    by_distance = [
        {
            "set": s,
            "sensor": n,
            "distance_px": bin_label(i),
            "method": m,
            "mae_mm": t / k * 1000,
            "pixels": k,
            **({"oracle_share": o / k} if m in fills else {}),
        }
        for (s, n, m, i), (t, k, o) in by_bin.items()
        if k
    ]
    return rows, by_distance, net.fill


def markdown(rows: list[dict], meta: dict, by_distance: list[dict] | None = None) -> str:
    methods = list(dict.fromkeys(r["method"] for r in rows))
    mae = {(r["set"], r["sensor"], r["method"]): r["mae_mm"] for r in rows}
    lines = [
        "# A choice of fills on real frames: the network, its base, the fills at its scale",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores, torch {meta['torch']}. Checkpoint "
        f"`{meta['checkpoint']}` (fill `{meta['fill']}`). Holes MAE in mm, pooled per sensor "
        "(as `bench/real.py`). `base`: the network with its correction zeroed; `scaled_*`: "
        "the fills made at the network's scale and resized back; `scaled_oracle`: per pixel "
        "the nearest of them to the truth (a bound, not a method).",
        "",
        "| set | sensor | " + " | ".join(methods) + " |",
        "|---|---|" + "---:|" * len(methods),
    ]
    for s, n in sorted({(r["set"], r["sensor"]) for r in rows}):
        cells = [f"{mae[(s, n, m)]:.2f}" for m in methods]
        lines.append(f"| {s} | {n} | " + " | ".join(cells) + " |")
    if by_distance:
        lines += distance_table(by_distance, methods)
    return "\n".join(lines) + "\n"


def distance_table(by_distance: list[dict], methods: list[str]) -> list[str]:
    """Markdown lines: per (set, sensor, distance bin) the pixels, the bin's share of the
    base's error, each method's MAE and how often each fill is the closest to the truth."""
    shown = [m for m in methods if m != "scaled_oracle"]
    fills = [
        m for m in methods if m.startswith("scaled_") and m not in ("scaled_mean", "scaled_oracle")
    ]
    got = {(r["set"], r["sensor"], r["distance_px"], r["method"]): r for r in by_distance}
    labels = [bin_label(i) for i in range(len(DISTANCE_BINS))]
    lines = [
        "",
        "## By distance to the nearest measured pixel (px at the network's scale)",
        "",
        "`share of base error`: the bin's part of the sensor's summed `base` error; "
        "`closest`: the share of the bin's pixels where each fill ("
        + ", ".join(f[7:] for f in fills)
        + ") is the nearest to the truth.",
        "",
        "| set | sensor | distance | pixels | share of base error | "
        + " | ".join(shown)
        + " | closest |",
        "|---|---|---|---:|---:|" + "---:|" * len(shown) + "---|",
    ]
    for s, n in sorted({(r["set"], r["sensor"]) for r in by_distance}):
        pixels = {
            lab: got[(s, n, lab, "base")]["pixels"] for lab in labels if (s, n, lab, "base") in got
        }
        total = sum(got[(s, n, lab, "base")]["mae_mm"] * k for lab, k in pixels.items())
        for lab, k in pixels.items():
            share = got[(s, n, lab, "base")]["mae_mm"] * k / total if total else 0.0
            cells = [f"{got[(s, n, lab, m)]['mae_mm']:.2f}" for m in shown]
            closest = " / ".join(f"{got[(s, n, lab, f)]['oracle_share']:.2f}" for f in fills)
            lines.append(
                f"| {s} | {n} | {lab} | {k} | {share:.2f} | "
                + " | ".join(cells)
                + f" | {closest} |"
            )
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=Path, required=True, help="bench/real_set.py's --out")
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=None, help="folder for the JSON and markdown")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    rows, by_distance, fill = run(args.sets, args.checkpoint, args.device)
    if not rows:
        print(f"{args.sets}: nothing scored (build it with bench/real_set.py)", file=sys.stderr)
        return 2
    meta = run_meta("bench/real_base.py", argv, checkpoint=str(args.checkpoint), fill=fill)
    text = markdown(rows, meta, by_distance)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        body = {"meta": meta, "rows": rows, "by_distance": by_distance}
        (args.out / "real_base.json").write_text(json.dumps(body, indent=1))
        (args.out / "real_base.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
