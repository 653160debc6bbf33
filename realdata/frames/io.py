"""Files of the frame format written whole or not at all: atomic writes, standard JSON (NaN
stored as null), PNG read and write with errors that name the file."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import cv2
import numpy as np


class FrameError(ValueError):
    """A file of a dataset that is missing, unreadable or inconsistent; names the file."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def json_safe(obj: object) -> object:
    """``obj`` with every non-finite float (NaN, inf) as None, nested in dicts and lists:
    standard JSON has neither, and other readers than Python's refuse them."""
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    return obj


def json_line(obj: object) -> str:
    """One line of a ``.jsonl`` log, standard JSON (see :func:`json_safe`), with its newline."""
    return json.dumps(json_safe(obj), allow_nan=False) + "\n"


def atomic_write_json(path: str | Path, obj: object) -> None:
    atomic_write_bytes(
        path, (json.dumps(json_safe(obj), indent=1, allow_nan=False) + "\n").encode()
    )


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write uint8/uint16 image (RGB channel order for 3 channels) as PNG, atomically."""
    img = np.asarray(image)
    if img.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{path}: PNG needs uint8 or uint16, got {img.dtype}")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise FrameError(path, "PNG encoding failed")
    atomic_write_bytes(path, buf.tobytes())


def read_png(path: str | Path, what: str = "image") -> np.ndarray:
    """Read a PNG unchanged (RGB order for colour); FrameError if missing or unreadable."""
    path = Path(path)
    if not path.is_file():
        raise FrameError(path, f"{what} file is missing")
    data = np.fromfile(path, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise FrameError(path, f"{what} is not a readable PNG (corrupt or truncated)")
    if img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return img
