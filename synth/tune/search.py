"""The fit itself: the parametric model's parameters searched so that simulated statistics match
the target's."""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np
from scipy.optimize import differential_evolution

from synth.artifact_stats import (
    distance,
)
from synth.artifacts.parametric import ParametricConfig
from synth.tune.config import METAL_ONLY, TuneConfig
from synth.tune.target import TargetFrame, simulated_summary, target_summary


def with_params(base: ParametricConfig, names: tuple[str, ...], x) -> ParametricConfig:
    return dataclasses.replace(base, **{n: float(v) for n, v in zip(names, x, strict=True)})


def tune(
    frames: list[TargetFrame], base: ParametricConfig, cfg: TuneConfig, log=sys.stderr
) -> dict:
    """Fit ``cfg.params`` of ``base`` to the target; returns the tuned config and the record
    (distances, statistics before and after, evaluations, seconds)."""
    target = target_summary(frames, cfg.stats)
    has_metal = any((f.passes.metallic > 0).any() for f in frames)
    unidentified = {
        n: {
            "value": getattr(base, n),
            "reason": "no metal pixels in the target (no material passes or material masks, "
            "assume_metallic 0): kept at the start config's value",
        }
        for n in cfg.params
        if n in METAL_ONLY and not has_metal
    }
    names = tuple(n for n in cfg.params if n not in unidentified)
    for n in unidentified:
        print(f"  {n}: not identifiable without metal pixels; kept at {getattr(base, n)}", file=log)
    if not names:
        raise ValueError(
            f"none of {list(cfg.params)} can be identified on this target (no metal pixels): "
            "add material masks to the capture or tune other parameters"
        )
    bounds = [cfg.bounds_of(n) for n in names]
    x0 = [
        float(np.clip(getattr(base, n), lo, hi)) for n, (lo, hi) in zip(names, bounds, strict=True)
    ]
    evals = {"n": 0, "best": np.inf}
    t0 = time.perf_counter()

    def objective(x) -> float:
        d = distance(
            simulated_summary(frames, with_params(base, names, x), cfg.stats, cfg.seed),
            target,
            cfg.stats,
        )["total"]
        evals["n"] += 1
        if d < evals["best"]:
            evals["best"] = d
            print(f"  eval {evals['n']}: distance {d:.4f}", file=log, flush=True)
        return d

    before_stats = simulated_summary(frames, base, cfg.stats, cfg.seed)
    before = distance(before_stats, target, cfg.stats)
    print(f"target: {len(frames)} frames; start distance {before['total']:.4f}", file=log)
    res = differential_evolution(
        objective,
        bounds,
        seed=cfg.seed,
        maxiter=cfg.maxiter,
        popsize=cfg.popsize,
        x0=x0,
        polish=False,
        tol=1e-6,
        init="latinhypercube",
    )
    tuned = with_params(base, names, res.x)
    after_stats = simulated_summary(frames, tuned, cfg.stats, cfg.seed)
    after = distance(after_stats, target, cfg.stats)
    return {
        "tuned": tuned,
        "params": {
            n: {"before": getattr(base, n), "after": getattr(tuned, n), "bounds": list(b)}
            for n, b in zip(names, bounds, strict=True)
        },
        "distance_before": before,
        "distance_after": after,
        "target": target,
        "before": before_stats,
        "after": after_stats,
        "unidentified": unidentified,
        "evaluations": evals["n"],
        "seconds": time.perf_counter() - t0,
        "frames": [f.id for f in frames],
    }
