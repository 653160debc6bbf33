"""Views of any layout written as a frame-format dataset (``realdata import``)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from realdata.camera import CameraInfo
from realdata.frames import (
    DatasetWriter,
    FrameError,
    atomic_write_json,
)
from realdata.importers.layouts import iter_bag, iter_capture, iter_cleargrasp, iter_realsense
from realdata.importers.readers import LAYOUTS, RawView
from realdata.splits import even_split


def import_views(
    views: Iterator[RawView],
    out: str | Path,
    name: str,
    val_fraction: float = 1.0,
    licence: str = "unspecified",
) -> int:
    """Write the views into a frame-format dataset (domain ``real``); returns frames written.

    Scenes are split by ``val_fraction`` (evenly spread over the sorted scene names; 1 = all
    ``val``, real captures being the validation domain). Frames already there are skipped.
    A view that fails to read stops the import with its error (the files written so far are
    complete frames; a rerun resumes after fixing the file).
    """
    views = list(views)  # every file read (and refused) before anything is written
    cameras = {}
    for v in views:
        try:
            cameras[v.scene, v.view] = CameraInfo(
                v.intrinsics,
                v.T_world_cam,
                v.depth_scale,
                {**(v.sensor or {}), "source": v.source, "has_truth": v.depth_gt is not None},
            )
        except ValueError as err:
            raise FrameError(v.source, f"camera of view {v.scene}/{v.view}: {err}") from err
    writer = DatasetWriter(
        out, name=name, domain="real", generator={"importer": "realdata import"}, licence=licence
    )
    scenes = sorted({v.scene for v in views})
    split_of = {s: even_split(i, val_fraction) for i, s in enumerate(scenes)}
    n = 0
    for v in views:
        if writer.has(f"{v.scene}/{v.view}"):
            continue
        # Depth at the device's scale; a float source (EXR) at 0.1 mm.
        gt = v.depth_gt if v.depth_gt is not None else np.zeros_like(v.depth_raw)
        camera = cameras[v.scene, v.view]
        writer.add_view(
            scene=v.scene,
            view=v.view,
            split=split_of[v.scene],
            domain="real",
            rgb=v.rgb,
            depth_raw=v.depth_raw,
            depth_gt=gt,
            camera=camera,
            extras=v.extras,
        )
        n += 1
    return n


def _iter_spec(src: Path) -> Iterator[RawView]:
    from realdata.import_spec import iter_spec  # it builds on this module's readers

    return iter_spec(src)


def import_capture_layout(
    layout: str,
    src: str | Path,
    out: str | Path,
    name: str = "",
    val_fraction: float = 1.0,
    every: int = 30,
) -> int:
    """Import ``src`` read as ``layout`` (one of :data:`LAYOUTS`) into ``out``."""
    src = Path(src)
    if layout not in LAYOUTS:
        raise ValueError(f"layout {layout!r} is not one of {LAYOUTS}")
    if not src.exists():
        raise FrameError(src, "does not exist")
    it = {
        "capture": lambda: iter_capture(src),
        "realsense": lambda: iter_realsense(src),
        "cleargrasp": lambda: iter_cleargrasp(src),
        "bag": lambda: iter_bag(src, every),
        "files": lambda: _iter_spec(src),
    }[layout]()
    n = import_views(it, out, name or src.stem, val_fraction)
    legend = src / "materials.json" if src.is_dir() else None
    if legend is not None and legend.is_file():  # read by synth tune with the material masks
        try:
            atomic_write_json(Path(out) / "materials.json", json.loads(legend.read_text()))
        except ValueError as err:
            raise FrameError(legend, f"not valid JSON: {err}") from err
    return n
