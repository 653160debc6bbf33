"""Writing frames: one frame's files, a scene's description, and :class:`DatasetWriter`, the
sink every producer writes through."""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from realdata.camera import CameraInfo
from realdata.frames.encoding import (
    UINT16_MAX,
    check_depth_units,
    encode_depth,
    encode_normals,
    working_range,
)
from realdata.frames.io import FrameError, atomic_write_json, write_png
from realdata.frames.reading import check_record_paths, read_dataset_meta, read_manifest
from realdata.frames.records import DOMAINS, FORMAT_VERSION, OPTIONAL_IMAGES, SPLITS, FrameRecord


def write_frame_files(
    root: str | Path,
    *,
    scene: str,
    view: str,
    split: str,
    domain: str,
    rgb: np.ndarray,
    depth_raw: np.ndarray,
    depth_gt: np.ndarray,
    camera: CameraInfo,
    extras: dict[str, np.ndarray] | None = None,
    labels: dict | None = None,
) -> FrameRecord:
    """Write one frame's files under ``root/scenes/<scene>/<view>/`` and return its record.

    Does not touch the manifest: append the record with :meth:`DatasetWriter.add` once this
    returns (worker processes write files, the parent owns ``frames.jsonl``).

    Args:
        rgb: (H, W, 3) uint8 sRGB.
        depth_raw, depth_gt: (H, W) float metres, 0 = invalid.
        camera: its intrinsics must match the image size; its ``depth_scale`` encodes depth.
        extras: optional images named as in :data:`OPTIONAL_IMAGES`.
        labels: the scene's objects and material names for the record
            (:func:`realdata.frames.labels.scene_labels`); None = none known.
    """
    root = Path(root)
    if domain not in DOMAINS:
        raise ValueError(f"domain {domain!r} is not one of {DOMAINS}")
    if split not in SPLITS:
        raise ValueError(f"split {split!r} is not one of {SPLITS}")
    h, w = camera.intrinsics.height, camera.intrinsics.width
    rel = Path("scenes") / scene / view
    out = root / rel
    paths: dict[str, str] = {}

    def check(name: str, arr: np.ndarray, shape: tuple) -> None:
        if arr.shape != shape:
            raise ValueError(f"{out / name}: shape {arr.shape} != expected {shape}")

    rgb = np.asarray(rgb)
    check("rgb.png", rgb, (h, w, 3))
    if rgb.dtype != np.uint8:
        raise ValueError(f"{out / 'rgb.png'}: rgb must be uint8, got {rgb.dtype}")
    images: dict[str, np.ndarray] = {"rgb": rgb}
    for name, d in (("depth_raw", depth_raw), ("depth_gt", depth_gt)):
        check(f"{name}.png", np.asarray(d), (h, w))
        images[name] = encode_depth(d, camera.depth_scale, str(out / f"{name}.png"))
        check_depth_units(d, out / f"{name}.png", working_range(camera), name)
    for name, arr in (extras or {}).items():
        kind = OPTIONAL_IMAGES.get(name)
        if kind is None:
            raise ValueError(f"unknown optional image {name!r} (known: {sorted(OPTIONAL_IMAGES)})")
        arr = np.asarray(arr)
        if kind == "depth":
            check(f"{name}.png", arr, (h, w))
            images[name] = encode_depth(arr, camera.depth_scale, str(out / f"{name}.png"))
        elif kind == "normals":
            check(f"{name}.png", arr, (h, w, 3))
            images[name] = encode_normals(arr)
        elif kind == "ids":
            check(f"{name}.png", arr, (h, w))
            if arr.min(initial=0) < 0 or arr.max(initial=0) > UINT16_MAX:
                raise ValueError(f"{out / name}.png: ids must fit uint16")
            images[name] = arr.astype(np.uint16)
        else:
            if arr.ndim != 2 or arr.dtype not in (np.uint8, np.uint16):
                raise ValueError(f"{out / name}.png: IR must be (H, W) uint8/uint16")
            images[name] = arr
    for name, arr in images.items():
        write_png(out / f"{name}.png", arr)
        paths[name] = (rel / f"{name}.png").as_posix()
    atomic_write_json(out / "camera.json", camera.to_dict())
    paths["camera"] = (rel / "camera.json").as_posix()
    stats = {
        "valid_raw": float(np.mean(np.asarray(depth_raw) > 0)),
        "valid_gt": float(np.mean(np.asarray(depth_gt) > 0)),
    }
    return FrameRecord(
        id=f"{scene}/{view}",
        scene=scene,
        view=view,
        split=split,
        domain=domain,
        paths=paths,
        stats=stats,
        labels=dict(labels or {}),
    )


def write_scene_json(root: str | Path, scene: str, description: dict) -> Path:
    """Write ``scenes/<scene>/scene.json`` atomically and return its path."""
    path = Path(root) / "scenes" / scene / "scene.json"
    atomic_write_json(path, description)
    return path


class DatasetWriter:
    """Owns ``dataset.json`` and ``frames.jsonl`` of one dataset; resumes an existing one.

    Opening an existing dataset checks that its ``dataset.json`` agrees on name and domain,
    and drops a torn last manifest line left by a killed writer, so a rerun repairs it.
    """

    def __init__(
        self,
        root: str | Path,
        *,
        name: str,
        domain: str,
        generator: dict | None = None,
        licence: str = "unspecified",
    ) -> None:
        if domain not in DOMAINS:
            raise ValueError(f"domain {domain!r} is not one of {DOMAINS}")
        self.domain = domain
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.manifest = self.root / "frames.jsonl"
        meta_path = self.root / "dataset.json"
        meta = {
            "name": name,
            "domain": domain,
            "format_version": FORMAT_VERSION,
            "generator": generator or {},
            "licence": licence,
        }
        if meta_path.exists():
            old = read_dataset_meta(self.root)
            for key in ("name", "domain", "format_version"):
                if old.get(key) != meta[key]:
                    raise FrameError(
                        meta_path, f"existing dataset has {key}={old.get(key)!r}, not {meta[key]!r}"
                    )
        else:
            atomic_write_json(meta_path, meta)
        self._repair_manifest()
        self._ids = {r.id for r in read_manifest(self.root)}

    def _repair_manifest(self) -> None:
        self.manifest.touch()
        with open(self.manifest, "rb+") as f:
            fcntl.flock(f, fcntl.LOCK_EX)  # shards may share a dataset
            data = f.read()
            if data and not data.endswith(b"\n"):
                f.truncate(data.rfind(b"\n") + 1)

    def has(self, frame_id: str) -> bool:
        """Whether a complete frame with this id is already in the manifest."""
        return frame_id in self._ids

    def add_view(
        self,
        *,
        scene: str,
        view: str,
        split: str,
        rgb: np.ndarray,
        depth_raw: np.ndarray,
        depth_gt: np.ndarray,
        camera: CameraInfo,
        extras: dict[str, np.ndarray] | None = None,
        domain: str | None = None,
        labels: dict | None = None,
    ) -> FrameRecord:
        """Write one frame's files (:func:`write_frame_files`: units check, atomic writes) and
        append it to the manifest; ``domain`` defaults to the dataset's. Returns its record.

        The one call a producer running in this process needs; producers that write files in
        worker processes call :func:`write_frame_files` there and :meth:`add` here."""
        rec = write_frame_files(
            self.root,
            scene=scene,
            view=view,
            split=split,
            domain=domain or self.domain,
            rgb=rgb,
            depth_raw=depth_raw,
            depth_gt=depth_gt,
            camera=camera,
            extras=extras,
            labels=labels,
        )
        self.add([rec])
        return rec

    def add(self, records: Iterable[FrameRecord]) -> None:
        """Append complete frames to ``frames.jsonl`` (one write, flushed and synced)."""
        new = [r for r in records if r.id not in self._ids]
        if not new:
            return
        for r in new:
            check_record_paths(self.root, r, self.manifest)
        with open(self.manifest, "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            f.write("".join(r.to_json() + "\n" for r in new))
            f.flush()
            os.fsync(f.fileno())
        self._ids.update(r.id for r in new)
