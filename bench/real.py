"""Real-sensor benchmark: the network against every classical completer on real frames.

    .venv/bin/python bench/real_set.py --out DATA/real          # builds the sets (once)
    .venv/bin/python bench/real.py --sets DATA/real --checkpoint CKPT [--out bench/results]

Scores on the two sets of ``bench/real_set.py``, both made by real sensors only:
``transfer`` (real hole masks of one sensor laid over the valid depth of another sensor's
frame; truth = that frame's own depth) and ``sevenscenes_fused`` (7-Scenes Kinect frames;
truth = the TSDF fusion of the six views, scored in each frame's own holes). The network
runs as ``model predict`` does (its training pixel scale, by the ratio of focal lengths;
measured pixels kept, the measured depth resized by area, its whole output resized back),
and in the other three ways :class:`model.inference.NetworkCompleter` offers (columns
:data:`NETWORK_PATHS`: ``native_fill``, its correction added to the fill made at the
frame's own resolution; ``nearest``, the depth resized by nearest neighbour); each frame's
time is measured in the same run as the classical fills.

``--tuned NAME [native_fill=FILLS] DATASET=CKPT ...`` (repeatable) adds a method ``NAME``: a
network per sensor (``DATASET`` of ``imported/``), scored on that sensor's frames only, e.g.
each camera's network tuned on its own frames with the scored pixels removed
(``docs/experiments/real_own.sh``), as a user tunes the network to their camera, through
``model predict``'s default path or with ``--native-fill FILLS``; ``real.md`` then compares
each against the best classical completer row by row.

Writes ``real.json`` (rows ``{"sensor", "frame", "region", "method", "mae_mm"}`` with the
frame's ``seconds`` and scored ``pixels``, and a tuned row's ``checkpoint``),
``real_meta.json``, ``real.md`` (MAE per sensor, pooled over the frame's pixels, and the times
of the 1280x720 D435 frame: warm, the median of :data:`TIME_REPEATS` rounds of one call per
method after the scored calls, and its first call, ``first_seconds``) and, from the D415
frame's own holes, ``docs/real_d415.png`` (RGB, measured depth, joint bilateral, network).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import cpu_model  # noqa: E402
from model.completers import get_completer  # noqa: E402
from model.evaluate import BASELINES, colorize_depth  # noqa: E402
from model.inference import NetworkCompleter  # noqa: E402
from model.plots import save_rgb  # noqa: E402
from realdata.frames import Frame, iter_frames, report_broken_frame  # noqa: E402

SETS = ("transfer", "sevenscenes_fused")
CLASSICAL = tuple(m for m in BASELINES if m != "input")
NETWORK = "network"
NETWORK_PATHS = {
    NETWORK: {},
    "network_native_fill": {"native_fill": True},
    "network_nearest": {"depth_resize": "nearest"},
    "network_nearest_native_fill": {"depth_resize": "nearest", "native_fill": True},
}
"""The network as ``model predict`` runs it by default, and with its other options."""
FILL_PATH = "network_fill"
"""The network's own input fill brought through its default path (resized to its scale by
area, resized back), no correction: what the network starts from on each frame, so the
difference to ``network`` is what its correction does there."""


TIMED_SIZE = (1280, 720)
"""(width, height) of the frames timed warm: the scored call, then :data:`TIME_REPEATS` rounds."""
TIME_REPEATS = 7
"""Rounds of timed calls on a :data:`TIMED_SIZE` frame after the scored ones, one call of every
method a round (so a drift of the machine's speed falls on every method alike, not on the
one timed when it came); a method's median is its ``seconds`` (the scored call, its
``first_seconds``, also sets up a network's kernels for the size: a per-sensor network sees
only its own camera's frames, so its first call there is its first at that size; in the run
of 2026-12-24 first calls were 0.8-1.3x the warm ones)."""


def seconds(completer, f: Frame) -> float:
    """Seconds of one ``complete`` call of ``completer`` on frame ``f``."""
    t0 = time.perf_counter()
    completer.complete(f.rgb, f.depth_raw, f.camera)
    return time.perf_counter() - t0


class FillThroughPath(NetworkCompleter):
    """A :class:`NetworkCompleter` whose correction is zero: its fill through its path."""

    name = FILL_PATH

    def _run(self, rgb: np.ndarray, depth_raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fill = self.given_fill(self.batch(rgb, depth_raw))
        return fill, fill


def scored(frame: Frame) -> np.ndarray:
    """(H, W) bool: the frame's holes that have truth."""
    return (frame.depth_raw <= 0) & (frame.depth_gt > 0)


def sensor_of(frame: Frame, set_name: str) -> str:
    s = frame.camera.sensor
    return str(s.get("model") or s.get("sensor") or set_name)


def scored_frames(sets: Path) -> Iterator[tuple[str, Frame, np.ndarray, str]]:
    """(set name, frame, its scored-hole mask, sensor) for each frame of :data:`SETS` that has
    scored pixels; a set not built, and a frame without scored pixels, are reported."""
    for set_name in SETS:
        root = sets / set_name
        if not (root / "frames.jsonl").is_file():
            print(f"{root}: not built (bench/real_set.py); left out", file=sys.stderr)
            continue
        for f in iter_frames(root, on_error=report_broken_frame):
            mask = scored(f)
            if not mask.any():
                print(f"{set_name}/{f.record.id}: no scored hole pixels; left out", file=sys.stderr)
                continue
            yield set_name, f, mask, sensor_of(f, set_name)


def parse_checkpoints(items: list[str], flag: str = "--checkpoints") -> dict[str, Path]:
    """``["d435=B.pt", ...]`` -> ``{"d435": Path("B.pt")}``; a malformed or repeated name raises
    (naming ``flag``)."""
    out: dict[str, Path] = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"{flag} {item!r}: expected NAME=CHECKPOINT")
        if name in out:
            raise ValueError(f"{flag}: {name!r} given twice")
        out[name] = Path(path)
    return out


def held_out_sensors(imported: Path, names: list[str]) -> dict[str, str]:
    """Sensor (``bench/real.py``'s :func:`sensor_of`) -> dataset name, for each of ``names``
    in ``imported``; a dataset not there, or two of them of one sensor, raises naming it."""
    out: dict[str, str] = {}
    for name in names:
        root = imported / name
        if not (root / "frames.jsonl").is_file():
            raise FileNotFoundError(f"{root}: no frames.jsonl (run bench/real_set.py first)")
        first = next(iter_frames(root, on_error=report_broken_frame), None)
        if first is None:
            raise ValueError(f"{root}: no readable frame to say its sensor")
        sensor = sensor_of(first, name)
        if sensor in out:
            raise ValueError(f"{root}: sensor {sensor!r} is also {out[sensor]!r}'s")
        out[sensor] = name
    return out


TUNED_OPTIONS = ("native_fill",)
"""``--tuned`` items ``OPTION=VALUE`` that set a :class:`~model.inference.NetworkCompleter`
option for that method's networks instead of naming a dataset (``native_fill=nearest``)."""


def parse_tuned(
    groups: list[list[str]],
) -> tuple[dict[str, dict[str, Path]], dict[str, dict[str, str]]]:
    """``--tuned NAME [native_fill=FILLS] DATASET=CKPT ...`` (repeatable) -> ``{NAME: {DATASET:
    CKPT}}`` and ``{NAME: {option: value}}`` (:data:`TUNED_OPTIONS`; none: the default path);
    a name that is a method already, given twice, or without checkpoints raises."""
    out: dict[str, dict[str, Path]] = {}
    options: dict[str, dict[str, str]] = {}
    for group in groups:
        name, *items = group
        if name in (*CLASSICAL, *NETWORK_PATHS, FILL_PATH) or name in out or "=" in name:
            raise ValueError(f"--tuned {name!r}: a new method name first, then DATASET=CHECKPOINT")
        opts = [i for i in items if i.partition("=")[0] in TUNED_OPTIONS]
        options[name] = dict(i.split("=", 1) for i in opts)
        items = [i for i in items if i not in opts]
        if not items:
            raise ValueError(f"--tuned {name}: no DATASET=CHECKPOINT after the name")
        out[name] = parse_checkpoints(items, f"--tuned {name}")
    return out, options


def run(
    sets: Path,
    checkpoint: Path,
    device: str,
    threads: int,
    tuned: dict[str, dict[str, Path]] | None = None,
    tuned_options: dict[str, dict[str, str]] | None = None,
) -> tuple[list[dict], dict]:
    """The rows of ``real.json`` and the run's meta. ``tuned``: method name -> {dataset of
    ``sets/imported`` -> checkpoint}, a network per sensor (e.g. tuned to that camera: the
    leave-one-sensor-out run that never saw it, tuned on its own frames with the scored
    pixels removed, ``docs/experiments/real_own.sh``), scored on that sensor's frames only,
    through the default path or the one ``tuned_options[name]`` sets (:data:`TUNED_OPTIONS`),
    and timed like the others."""
    tuned_options = tuned_options or {}
    torch.set_num_threads(threads)
    completers = {m: get_completer(m) for m in CLASSICAL}
    nets = {
        name: NetworkCompleter(checkpoint, device, keep_valid=True, **kw)
        for name, kw in NETWORK_PATHS.items()
    }
    net = nets[NETWORK]
    nets[FILL_PATH] = FillThroughPath(checkpoint, device, keep_valid=True)
    per_sensor: dict[str, dict[str, NetworkCompleter]] = {}
    for name, ckpts in (tuned or {}).items():
        by_sensor = held_out_sensors(sets / "imported", list(ckpts))
        per_sensor[name] = {
            s: NetworkCompleter(ckpts[d], device, keep_valid=True, **tuned_options.get(name, {}))
            for s, d in by_sensor.items()
        }
    rows: list[dict] = []
    figure: dict = {}
    for set_name, f, mask, sensor in scored_frames(sets):
        preds = {}
        mine = [(n, by[sensor]) for n, by in per_sensor.items() if sensor in by]
        timed = tuple(f.rgb.shape[1::-1]) == TIMED_SIZE
        methods = [*completers.items(), *nets.items(), *mine]
        warm: dict[str, list[float]] = {name: [] for name, _ in methods}
        for name, c in methods:
            t0 = time.perf_counter()
            preds[name] = c.complete(f.rgb, f.depth_raw, f.camera)
            warm[name].append(time.perf_counter() - t0)
        for _ in range(TIME_REPEATS if timed else 0):  # warm: a camera's stream, in rounds
            for name, c in methods:
                warm[name].append(seconds(c, f))
        for name, c in methods:
            first = warm[name][0]
            dt = float(np.median(warm[name][1:])) if timed else first
            err = np.abs(preds[name][mask] - f.depth_gt[mask])
            rows.append(
                {
                    "set": set_name,
                    "sensor": sensor,
                    "frame": f.record.id,
                    "region": "holes",
                    "method": name,
                    "mae_mm": float(err.mean() * 1000),
                    "pixels": int(mask.sum()),
                    "seconds": round(dt, 4),
                    **({"first_seconds": round(first, 4)} if timed else {}),
                    "size": [f.rgb.shape[1], f.rgb.shape[0]],
                    **({"checkpoint": str(c.checkpoint)} if name in per_sensor else {}),
                }
            )
        print(f"{set_name}/{f.record.id} ({sensor}): done", file=sys.stderr, flush=True)
    d415 = sets / "imported" / "d415"
    if (d415 / "frames.jsonl").is_file():
        f = next(iter_frames(d415))
        figure = {
            "frame": f,
            "joint_bilateral": completers["joint_bilateral"].complete(f.rgb, f.depth_raw, f.camera),
            NETWORK: net.complete(f.rgb, f.depth_raw, f.camera),
        }
    meta = {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "checkpoint": str(checkpoint),
        "tuned": {n: {d: str(c) for d, c in ck.items()} for n, ck in (tuned or {}).items()},
        "tuned_options": {n: o for n, o in tuned_options.items() if o},
        "network_scale": net.train_fx
        and {"train_fx": net.train_fx, "train_width": net.train_width},
        "figure": figure,
    }
    return rows, meta


def write_results(out: Path, stem: str, body: dict, text: str) -> None:
    """``out/<stem>.json`` (``body``) and ``out/<stem>.md`` (``text``), and the text printed."""
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.json").write_text(json.dumps(body, indent=1))
    (out / f"{stem}.md").write_text(text)
    print(text)


def pooled(rows: list[dict]) -> dict[tuple[str, str], float]:
    """(sensor, method) -> MAE in mm pooled over the scored pixels of its frames."""
    acc: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0.0, 0])
    for r in rows:
        a = acc[(r["sensor"], r["method"])]
        a[0] += r["mae_mm"] * r["pixels"]
        a[1] += r["pixels"]
    return {k: s / n for k, (s, n) in acc.items()}


def markdown(rows: list[dict], meta: dict) -> str:
    methods = [*CLASSICAL, *NETWORK_PATHS, FILL_PATH]
    lines = [
        "# Real sensors: completion of real holes",
        "",
        f"`{meta['command']}`",
        "",
        f"{meta['cpu']}, {meta['cores']} cores, torch {meta['torch']}, threads "
        f"{meta['threads']}; load average before {meta['loadavg_before']}, after "
        f"{meta['loadavg_after']}. Network: `{meta['checkpoint']}` (as `model predict` runs "
        "it: at its training pixel scale, measured pixels kept, the measured depth resized by "
        "area, its whole output resized back; `_native_fill`: its correction added to the "
        "fill made at the frame's resolution instead; `_nearest`: the depth resized by "
        "nearest neighbour; `network_fill`: its own fill through its default path, no "
        "correction, so `network / its fill` < 1 where the correction helps). MAE in mm over "
        "the scored hole pixels, pooled over each sensor's frames; **bold** = best (of the "
        "classical completers and the network's paths).",
        "",
    ]
    for set_name, title in (
        ("transfer", "Hole transfer (truth: the sensor's own depth under another sensor's holes)"),
        ("sevenscenes_fused", "7-Scenes, truth from TSDF fusion of 6 views, the frames' own holes"),
    ):
        mine = [r for r in rows if r["set"] == set_name]
        if not mine:
            continue
        sensors = sorted({r["sensor"] for r in mine})
        lines += [
            f"## {title}",
            "",
            "| sensor | frames | "
            + " | ".join(methods)
            + " | network / best classical | network / its fill |",
        ]
        lines.append("|---|---:|" + "---:|" * (len(methods) + 2))
        q = pooled(mine)
        for s in sensors:
            vals = {m: q[(s, m)] for m in methods if (s, m) in q}
            best = min(v for m, v in vals.items() if m != FILL_PATH)
            best_classical = min(v for m, v in vals.items() if m in CLASSICAL)
            frames = len({r["frame"] for r in mine if r["sensor"] == s})
            cells = [f"**{vals[m]:.2f}**" if vals[m] == best else f"{vals[m]:.2f}" for m in methods]
            ratio = vals[NETWORK] / best_classical
            own = vals[NETWORK] / vals[FILL_PATH]
            row = f"| {s} | {frames} | " + " | ".join(cells) + f" | {ratio:.2f} | {own:.2f} |"
            lines.append(row)
        lines.append("")
    lines += tuned_lines(rows, list(meta.get("tuned") or {}))
    big = [r for r in rows if r["size"] == list(TIMED_SIZE)]
    if big:
        t, t1 = defaultdict(list), defaultdict(list)
        for r in big:
            t[r["method"]].append(r["seconds"])
            t1[r["method"]].append(r.get("first_seconds", r["seconds"]))
        jb = float(np.median(t["joint_bilateral"]))
        lines += [
            "## Time for a 1280x720 frame (RealSense D435), in the same run",
            "",
            f"Seconds: the median of {TIME_REPEATS} rounds of one call per method after the "
            "scored calls (a camera's stream; in rounds, so the machine's drift falls on every "
            "method alike); first call: the scored one, which also sets up a network's kernels "
            "for the size.",
            "",
            "| method | seconds (median) | / joint bilateral | first call (s) |",
            "|---|---:|---:|---:|",
        ]
        lines += [
            f"| {m} | {np.median(v):.3f} | {np.median(v) / jb:.2f} | {np.median(t1[m]):.3f} |"
            for m, v in sorted(t.items())
        ]
        lines.append("")
    return "\n".join(lines)


def tuned_lines(rows: list[dict], names: list[str]) -> list[str]:
    """The per-sensor networks (``--tuned``) against the best classical completer and the
    network, on each (set, sensor) row that has one; **bold** = at or below the best
    classical; then, per name, on how many of its rows."""
    if not names:
        return []
    head = " | ".join(names)
    lines = [
        "## Networks tuned to each sensor (`--tuned`)",
        "",
        "Each scored on its sensor's frames only (checkpoints in `real_meta.json`), through "
        "the default path unless its options say otherwise (`tuned_options` there: "
        "`native_fill=FILLS`, those fills of its choice made at the frame's own size); MAE "
        "in mm as above.",
        "",
        f"| set | sensor | best classical | network | {head} |",
        "|---|---|---|---:|" + "---:|" * len(names),
    ]
    reached: dict[str, list[int]] = {n: [0, 0] for n in names}
    for set_name in SETS:
        q = pooled([r for r in rows if r["set"] == set_name])
        for s in sorted({k[0] for k in q if k[1] in names}):
            best_m = min((m for m in CLASSICAL if (s, m) in q), key=lambda m: q[(s, m)])
            best = q[(s, best_m)]
            cells = []
            for n in names:
                if (s, n) not in q:
                    cells.append("")
                    continue
                ok = q[(s, n)] <= best
                reached[n][0] += ok
                reached[n][1] += 1
                cells.append(f"**{q[(s, n)]:.2f}**" if ok else f"{q[(s, n)]:.2f}")
            net = f"{q[(s, NETWORK)]:.2f}" if (s, NETWORK) in q else ""
            lines.append(
                f"| {set_name} | {s} | {best:.2f} ({best_m}) | {net} | " + " | ".join(cells) + " |"
            )
    lines.append("")
    lines += [
        f"- `{n}`: at or below the best classical on {k} of {m} rows"
        for n, (k, m) in reached.items()
    ]
    lines.append("")
    return lines


def d415_figure(fig: dict, path: Path) -> None:
    f = fig["frame"]
    valid = f.depth_raw[f.depth_raw > 0]
    lo, hi = np.percentile(valid, 1), np.percentile(valid, 99)
    panels = [f.rgb, colorize_depth(f.depth_raw, lo, hi)]
    panels += [colorize_depth(fig[k], lo, hi) for k in ("joint_bilateral", NETWORK)]
    labels = ["RGB (D415)", "measured depth", "joint bilateral", "network"]
    out = []
    for img, text in zip(panels, labels, strict=True):
        img = np.ascontiguousarray(img)
        cv2.putText(img, text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2)
        out.append(img)
    grid = np.concatenate([np.concatenate(out[:2], 1), np.concatenate(out[2:], 1)], 0)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_rgb(path, grid)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=Path, required=True, help="bench/real_set.py's --out")
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument(
        "--tuned", nargs="+", action="append", default=[], metavar="NAME DATASET=CHECKPOINT",
        help="a method NAME scored with a network per sensor (repeatable), e.g. tuned to it; "
        "an item native_fill=FILLS runs its networks with that option of model predict",
    )  # fmt: skip
    ap.add_argument("--out", type=Path, default=Path("bench/results"))
    ap.add_argument("--figure", type=Path, default=Path("docs/real_d415.png"))
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    before = [round(x, 2) for x in os.getloadavg()]
    tuned, tuned_options = parse_tuned(args.tuned)
    rows, meta = run(args.sets, args.checkpoint, args.device, args.threads, tuned, tuned_options)
    if not rows:
        print(f"{args.sets}: nothing scored (build it with bench/real_set.py)", file=sys.stderr)
        return 2
    fig = meta.pop("figure")
    meta.update(
        command="python bench/real.py " + " ".join(argv or sys.argv[1:]),
        loadavg_before=before,
        loadavg_after=[round(x, 2) for x in os.getloadavg()],
    )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "real.json").write_text(json.dumps(rows, indent=1))
    (args.out / "real_meta.json").write_text(json.dumps(meta, indent=1, default=str))
    (args.out / "real.md").write_text(markdown(rows, meta))
    if fig:
        d415_figure(fig, args.figure)
    print((args.out / "real.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
