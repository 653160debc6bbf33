"""A run folder's JSONL logs: read back (null as NaN) and cut back to a resumed step."""

from __future__ import annotations

import json
import math
from pathlib import Path


def truncate_jsonl(path: Path, step: int) -> None:
    """Drop lines past ``step`` (written after the checkpoint a resume starts from)."""
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln and json.loads(ln)["step"] <= step]
    path.write_text("".join(ln + "\n" for ln in keep))


def read_log(run: str | Path, name: str = "log.jsonl") -> list[dict]:
    """The per-step log of a run: ``[{step, loss, lr, loss_<term>...}, ...]`` (or eval.jsonl);
    a figure stored as null (no pixels of its region, say) reads back as NaN."""
    path = Path(run) / name
    return [nan_for_null(json.loads(ln)) for ln in path.read_text().splitlines() if ln]


def nan_for_null(obj):
    if obj is None:
        return math.nan
    if isinstance(obj, dict):
        return {k: nan_for_null(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [nan_for_null(v) for v in obj]
    return obj
