"""Reading datasets: metadata, the manifest, cameras and frames, each file validated."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np

from realdata.camera import CameraInfo
from realdata.frames.encoding import check_depth_units, decode_depth, decode_normals, working_range
from realdata.frames.io import FrameError, read_png
from realdata.frames.records import (
    DOMAINS,
    FORMAT_VERSION,
    OPTIONAL_IMAGES,
    SPLITS,
    Frame,
    FrameRecord,
)


def read_dataset_meta(root: str | Path) -> dict:
    """``dataset.json`` of a dataset, validated."""
    path = Path(root) / "dataset.json"
    if not path.is_file():
        raise FrameError(path, "dataset.json is missing: not a dataset root")
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise FrameError(path, f"not valid JSON: {err}") from err
    for key in ("name", "domain", "format_version"):
        if key not in meta:
            raise FrameError(path, f"missing key {key!r}")
    if meta["domain"] not in DOMAINS:
        raise FrameError(path, f"domain {meta['domain']!r} is not one of {DOMAINS}")
    if meta["format_version"] != FORMAT_VERSION:
        raise FrameError(path, f"format version {meta['format_version']} != {FORMAT_VERSION}")
    return meta


def check_record_paths(root: Path, rec: FrameRecord, where: Path) -> None:
    base = root.resolve()
    for key in ("rgb", "depth_raw", "depth_gt", "camera"):
        if key not in rec.paths:
            raise FrameError(where, f"frame {rec.id!r} has no {key!r} path")
    for key, rel in rec.paths.items():
        p = Path(rel)
        if p.is_absolute() or ".." in p.parts:
            raise FrameError(where, f"frame {rec.id!r}: path {rel!r} for {key!r} leaves the root")
        if not (base / p).resolve().is_relative_to(base):
            raise FrameError(where, f"frame {rec.id!r}: path {rel!r} for {key!r} leaves the root")


def read_manifest(root: str | Path) -> list[FrameRecord]:
    """All frame records of a dataset, in manifest order, with paths checked to stay inside."""
    root = Path(root)
    path = root / "frames.jsonl"
    if not path.is_file():
        raise FrameError(path, "frames.jsonl is missing")
    records: list[FrameRecord] = []
    seen: set[str] = set()
    text = path.read_text()
    lines = text.splitlines()
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        where = f"{path}:{n}"
        try:
            d = json.loads(line)
            rec = FrameRecord(
                id=str(d["id"]),
                scene=str(d["scene"]),
                view=str(d["view"]),
                split=str(d["split"]),
                domain=str(d["domain"]),
                paths={str(k): str(v) for k, v in d["paths"].items()},
                stats=dict(d.get("stats", {})),
                labels=dict(d.get("labels", {})),
            )
        except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as err:
            torn = n == len(lines) and not text.endswith("\n")
            hint = (
                "; the last line is torn (its writer was stopped mid-line): rerun the command "
                "that wrote this dataset (synth render, realdata import, ...) to repair it"
                if torn
                else ""
            )
            raise FrameError(where, f"not a valid frame record: {err!r}{hint}") from err
        if rec.split not in SPLITS:
            raise FrameError(where, f"split {rec.split!r} is not one of {SPLITS}")
        if rec.domain not in DOMAINS:
            raise FrameError(where, f"domain {rec.domain!r} is not one of {DOMAINS}")
        if rec.id in seen:
            raise FrameError(where, f"duplicate frame id {rec.id!r}")
        seen.add(rec.id)
        check_record_paths(root, rec, Path(where))
        records.append(rec)
    return records


def read_camera(path: str | Path) -> CameraInfo:
    """``camera.json`` -> CameraInfo; FrameError naming the file when missing or invalid."""
    path = Path(path)
    if not path.is_file():
        raise FrameError(path, "camera.json is missing")
    try:
        return CameraInfo.from_dict(json.loads(path.read_text()))
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
        raise FrameError(path, f"not a valid camera description: {err!r}") from err


def _load_depth(path: Path, camera: CameraInfo) -> np.ndarray:
    units = read_png(path, "depth")
    shape = (camera.intrinsics.height, camera.intrinsics.width)
    if units.dtype != np.uint16 or units.ndim != 2:
        raise FrameError(
            path, f"depth must be single-channel uint16, got {units.dtype} {units.shape}"
        )
    if units.shape != shape:
        raise FrameError(path, f"depth size {units.shape[::-1]} != camera {shape[::-1]} (WxH)")
    depth = decode_depth(units, camera.depth_scale)
    try:
        check_depth_units(depth, path, working_range(camera))
    except ValueError as err:
        if isinstance(err, FrameError):
            raise
        raise FrameError(path, str(err)) from err
    return depth


def load_frame(root: str | Path, rec: FrameRecord, extras: Iterable[str] = ()) -> Frame:
    """Load and validate one frame; ``extras`` names optional images to load too."""
    root = Path(root)
    camera = read_camera(root / rec.paths["camera"])
    h, w = camera.intrinsics.height, camera.intrinsics.width
    rgb_path = root / rec.paths["rgb"]
    rgb = read_png(rgb_path, "rgb")
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise FrameError(rgb_path, f"rgb must be 3-channel uint8, got {rgb.dtype} {rgb.shape}")
    if rgb.shape[:2] != (h, w):
        raise FrameError(rgb_path, f"rgb size {rgb.shape[1]}x{rgb.shape[0]} != camera {w}x{h}")
    depth_raw = _load_depth(root / rec.paths["depth_raw"], camera)
    depth_gt = _load_depth(root / rec.paths["depth_gt"], camera)
    loaded: dict[str, np.ndarray] = {}
    for name in extras:
        kind = OPTIONAL_IMAGES.get(name)
        if kind is None:
            raise ValueError(f"unknown optional image {name!r}")
        if name not in rec.paths:
            raise FrameError(root / "frames.jsonl", f"frame {rec.id!r} has no {name!r} image")
        p = root / rec.paths[name]
        if kind == "depth":
            loaded[name] = _load_depth(p, camera)
            continue
        img = read_png(p, name)
        want = (h, w, 3) if kind == "normals" else (h, w)
        if kind == "ir":
            # IR images are in the IR imagers' own resolution when the camera says so.
            ir = camera.sensor.get("ir_intrinsics")
            want = (int(ir["height"]), int(ir["width"])) if ir else want
        if img.shape != want:
            raise FrameError(p, f"{name} shape {img.shape} != expected {want}")
        if kind in ("normals", "ids") and img.dtype != np.uint16:
            raise FrameError(p, f"{name} must be uint16, got {img.dtype}")
        loaded[name] = decode_normals(img) if kind == "normals" else img
    return Frame(rec, rgb, depth_raw, depth_gt, camera, loaded)


def iter_frames(
    root: str | Path,
    split: str | None = None,
    extras: Iterable[str] = (),
    on_error: Callable[[FrameRecord, FrameError], None] | None = None,
) -> Iterator[Frame]:
    """Load the frames of a dataset (optionally one split), in manifest order.

    A broken frame raises its :class:`FrameError`, unless ``on_error`` is given: then it is
    passed the record and the error (to report it) and the frame is skipped.
    """
    extras = tuple(extras)
    for rec in read_manifest(root):
        if split is not None and rec.split != split:
            continue
        try:
            frame = load_frame(root, rec, extras)
        except FrameError as err:
            if on_error is None:
                raise
            on_error(rec, err)
            continue
        yield frame


def report_broken_frame(rec: FrameRecord, err: FrameError) -> None:
    """An ``on_error`` for :func:`iter_frames` that reports the skipped frame on stderr."""
    print(f"skipping broken frame {rec.id}: {err}", file=sys.stderr)
