"""Sim-to-real: real data alone, real + NYUv2 (1:1) and real + NYUv2 + synthetic, each
validated on the real val split only."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from model.data import SourceConfig
from model.experiments.runs import summarize_run, train_or_skip, write_json
from model.experiments.tables import delta, md_table, mm
from model.train import TrainConfig
from realdata import __version__

SIM2REAL_RUNS = ("real", "real+nyuv2", "real+nyuv2+synthetic")
"""The sim-to-real runs, in table order."""


def _source_kind(path: str | Path) -> str:
    """``frames`` for a frame-format dataset root (with ``frames.jsonl``), else ``nyuv2``."""
    return "frames" if (Path(path) / "frames.jsonl").is_file() else "nyuv2"


def sim2real_sources(
    real: str | Path,
    nyuv2: str | Path | None = None,
    synthetic: str | Path | None = None,
    synthetic_share: float = 1 / 3,
    redegrade_synthetic: bool = False,
) -> tuple[SourceConfig, ...]:
    """Sources of one sim-to-real run: ``real`` (weight 1), ``nyuv2`` (weight 1: the paper's
    1:1 mix) and ``synthetic`` with ``synthetic_share`` of the batches (1/3: equal thirds).

    Only ``real`` has a val weight (1): every run is scored on the real val split. A NYUv2
    path without ``frames.jsonl`` is read as a NYUv2 source (``kind: nyuv2``). With
    ``redegrade_synthetic`` the synthetic frames get a fresh parametric draw per sample
    (:attr:`SourceConfig.redegrade`); the real and NYUv2 frames always stay as they are.
    """
    if not 0 < synthetic_share < 1:
        raise ValueError(f"synthetic_share must be in (0, 1), got {synthetic_share}")
    srcs = [SourceConfig(path=str(real), domain="real", weight=1.0, val_weight=1.0)]
    if nyuv2 is not None:
        srcs.append(SourceConfig(path=str(nyuv2), kind=_source_kind(nyuv2), domain="nyuv2",
                                 weight=1.0, val_weight=0.0))  # fmt: skip
    if synthetic is not None:
        others = sum(s.weight for s in srcs)
        srcs.append(
            SourceConfig(
                path=str(synthetic),
                domain="synthetic",
                weight=synthetic_share / (1 - synthetic_share) * others,
                val_weight=0.0,
                redegrade=redegrade_synthetic,
            )
        )
    return tuple(srcs)


def sim2real(
    cfg: TrainConfig,
    real: str | Path,
    nyuv2: str | Path,
    synthetic: str | Path,
    out: str | Path,
    steps: int,
    device: str = "auto",
    synthetic_share: float = 1 / 3,
) -> dict:
    """Does synthetic data help on real data? Three runs of ``cfg`` with ``steps`` steps each.

    ``out/real``: the real dataset alone; ``out/real+nyuv2``: real and NYUv2 1:1;
    ``out/real+nyuv2+synthetic``: plus the synthetic set with ``synthetic_share`` of the
    batches (default: equal thirds). Every run is validated on the real val split only (val
    weight 0 for the others). ``cfg`` must not set ``data.sources`` (they are built here);
    its augmentation, workers and cache apply, and ``data.redegrade`` re-degrades the
    synthetic frames online. Finished runs are skipped on a rerun.

    Writes ``out/sim2real.json`` and ``out/sim2real.md`` (run | sources | steps | val MAE
    all | val MAE holes | delta vs real-only). Returns the JSON's content (metres).
    """
    if cfg.data.sources:
        raise ValueError(
            "sim2real builds the data sources itself: use a config without data.sources"
        )
    for p in (real, nyuv2, synthetic):
        if not Path(p).exists():
            raise FileNotFoundError(f"{p}: no such dataset")
    out = Path(out)
    plans = {
        "real": sim2real_sources(real),
        "real+nyuv2": sim2real_sources(real, nyuv2),
        "real+nyuv2+synthetic": sim2real_sources(
            real, nyuv2, synthetic, synthetic_share, redegrade_synthetic=cfg.data.redegrade
        ),
    }
    rows = []
    for name in SIM2REAL_RUNS:
        srcs = plans[name]
        run_cfg = dataclasses.replace(
            cfg,
            optim=dataclasses.replace(cfg.optim, steps=steps),
            data=dataclasses.replace(cfg.data, sources=srcs),
        )
        trained = train_or_skip(run_cfg, None, out / name, device)
        s = summarize_run(out / name)
        dom = s["domains"].get("real", {})
        rows.append(
            {
                "name": name,
                "run": str(out / name),
                "trained": trained,
                "steps": steps,
                "sources": [
                    {
                        "domain": x.domain,
                        "path": x.path,
                        "kind": x.kind,
                        "weight": x.weight,
                        "redegrade": x.redegrade,
                    }  # fmt: skip
                    for x in srcs
                ],
                "val_mae": dom.get("MAE", float("nan")),
                "val_holes_mae": dom.get("holes_MAE", float("nan")),
                "train_mae": s["train_mae"],
                "best_step": s["best_step"],
                "checkpoint": s["checkpoint"],
            }
        )
    result = {
        "steps": steps,
        "region": cfg.eval.region,
        "synthetic_share": synthetic_share,
        "package_version": __version__,
        "rows": rows,
    }
    write_json(out / "sim2real.json", result)
    (out / "sim2real.md").write_text(_sim2real_md(result))
    return result


def _sim2real_md(result: dict) -> str:
    rows = result["rows"]
    base = rows[0]
    holes = result["region"] != "holes"  # a second column only when the score is not holes
    header = ["run", "sources", "steps", f"val MAE {result['region']} mm",
              *(["val MAE holes mm"] if holes else []), "Δ vs real-only mm"]  # fmt: skip
    body = []
    for r in rows:
        total = sum(s["weight"] for s in r["sources"])
        srcs = ", ".join(f"{s['domain']} {s['weight'] / total:.0%}" for s in r["sources"])
        body.append([r["name"], srcs, r["steps"], mm(r["val_mae"]),
                     *([mm(r["val_holes_mae"])] if holes else []),
                     "—" if r is base else delta(r["val_mae"], base["val_mae"])])  # fmt: skip
    return (
        "# Sim-to-real\n\nThe same budget on real data alone, with NYUv2 (1:1) and with "
        "NYUv2 and synthetic data; every run validated on the real val split only (its best "
        "evaluation; percentages are shares of training batches).\n\n" + md_table(header, body)
    )
