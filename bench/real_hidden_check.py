"""How much of a dataset's scored truth its other frames show, before and after hiding.

    .venv/bin/python bench/real_hidden_check.py --frames DATA/real/imported/sevenscenes \
        --hide DATA/real/transfer DATA/real/sevenscenes_fused --tol 0.02 --out DIR

For each frame of ``--frames`` (posed frames of one scene), the share of the pixels the
scoring sets ``--hide`` score on it (:func:`bench.real_selfsup_set.scored_truth`) whose point
some measured pixel of another frame shows (projected to the nearest pixel, within ``--tol``
metres of the truth there): first with only the scored pixels removed (``--hide``), then with
the pixels that see them removed as well (``--hide-seen``, :func:`bench.real_selfsup_set.
seen_elsewhere`). Written independently of ``seen_elsewhere`` (no dilation, one depth): an
after-share above 0 means a network tuned on the set could see a scored point. Writes
``hidden_check.json`` and ``hidden_check.md``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench.machine import run_meta  # noqa: E402
from bench.real import write_results  # noqa: E402
from bench.real_selfsup_set import scored_truth, seen_elsewhere  # noqa: E402
from realdata.frames import Frame, iter_frames, report_broken_frame  # noqa: E402
from realdata.hole_transfer import frame_key  # noqa: E402


def shown_share(frames: dict[str, Frame], truth: dict[str, np.ndarray],
                hidden: dict[str, np.ndarray], tol_m: float) -> dict[str, float]:  # fmt: skip
    """Frame -> share of its scored pixels (``truth`` > 0) whose point a measured pixel of
    another frame outside ``hidden`` projects onto (nearest pixel, within ``tol_m``)."""
    out = {}
    for ki, fi in frames.items():
        t = truth.get(ki, np.zeros(fi.depth_raw.shape, np.float32))
        scored = t > 0
        shown = np.zeros_like(scored)
        K = fi.camera.intrinsics
        T = np.linalg.inv(fi.camera.T_world_cam)
        for kj, fj in frames.items():
            if kj == ki:
                continue
            Kj = fj.camera.intrinsics
            v, u = np.nonzero((fj.depth_raw > 0) & ~hidden[kj])
            z = fj.depth_raw[v, u].astype(np.float64)
            p = np.stack([(u - Kj.cx) / Kj.fx * z, (v - Kj.cy) / Kj.fy * z, z, np.ones_like(z)])
            c = (T @ fj.camera.T_world_cam @ p)[:3]
            c = c[:, c[2] > 1e-6]
            uu = np.round(c[0] / c[2] * K.fx + K.cx).astype(int)
            vv = np.round(c[1] / c[2] * K.fy + K.cy).astype(int)
            ok = (uu >= 0) & (uu < scored.shape[1]) & (vv >= 0) & (vv < scored.shape[0])
            uu, vv, zz = uu[ok], vv[ok], c[2][ok]
            hit = scored[vv, uu] & (np.abs(t[vv, uu] - zz) < tol_m)
            shown[vv[hit], uu[hit]] = True
        out[ki] = float(shown.sum() / max(int(scored.sum()), 1))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=Path, required=True, help="posed frames of one scene")
    ap.add_argument("--hide", type=Path, nargs="+", required=True, help="scoring sets")
    ap.add_argument("--tol", type=float, default=0.02, help="metres")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    frames = {frame_key(f): f for f in iter_frames(args.frames, on_error=report_broken_frame)}
    truth = {k: t for k, t in scored_truth(args.hide).items() if k in frames}
    scored = {k: truth[k] > 0 if k in truth else np.zeros(f.depth_raw.shape, bool)
              for k, f in frames.items()}  # fmt: skip
    seen = seen_elsewhere(frames, truth, args.tol)
    before = shown_share(frames, truth, scored, args.tol)
    after = shown_share(frames, truth, {k: scored[k] | seen[k] for k in frames}, args.tol)
    rows = []
    for k, f in frames.items():
        valid = f.depth_raw > 0
        rows.append({
            "frame": k,
            "scored_px": int(scored[k].sum()),
            "shown_hide": round(before[k], 4),
            "shown_hide_seen": round(after[k], 4),
            "measured_share": round(float(valid.mean()), 4),
            "kept_share": round(float((valid & ~scored[k] & ~seen[k]).mean()), 4),
        })  # fmt: skip
    meta = run_meta("bench/real_hidden_check.py", argv, frames=str(args.frames),
                    hide=[str(p) for p in args.hide], tol_m=args.tol)  # fmt: skip
    lines = [
        "# What a posed frame shows of another's scored pixels",
        "",
        f"`{meta['command']}`",
        "",
        "Share of each frame's scored pixels whose point a measured pixel of another frame "
        f"shows (nearest pixel, within {args.tol} m of the truth), with the scored pixels "
        "removed (`--hide`) and with the pixels that see them removed too (`--hide-seen`).",
        "",
        "| frame | scored px | shown, --hide | shown, --hide-seen | kept of measured |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        kept = f"{r['kept_share']:.3f} of {r['measured_share']:.3f}"
        lines.append(f"| {r['frame']} | {r['scored_px']} | {r['shown_hide']:.1%} | "
                     f"{r['shown_hide_seen']:.2%} | {kept} |")  # fmt: skip
    write_results(args.out, "hidden_check", {"meta": meta, "rows": rows}, "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
