"""NYU Depth v2 into the frame format, its depth degraded by a sparsifier (``realdata.sparsify``).

Sources, as published:

- The labeled set ``nyu_depth_v2_labeled.mat`` (MATLAB v7.3, i.e. HDF5). MATLAB stores arrays
  column-major, so h5py sees every array with its axes reversed: ``images`` (N, 3, W, H) uint8
  (MATLAB's H x W x 3 x N), ``depths`` (N, W, H) float metres, colorization-filled, no holes;
  ``rawDepths`` (N, W, H) float metres, 0 = no measurement; ``scenes`` (1, N) object references,
  each to a (n_chars, 1) uint16 char array (a cell array of strings, e.g. ``kitchen_0004``).
  Image ``k`` is ``images[k].transpose(2, 1, 0)`` -> (H, W, 3), its depth ``depths[k].T``.
- Ma & Karaman's sparse-to-dense folders: ``nyudepthv2/train/<scene>/<id>.h5`` and
  ``nyudepthv2/val/official/<id>.h5``, each with ``rgb`` (3, H, W) uint8 and ``depth`` (H, W)
  float32 metres (filled). The scene is the file's folder name (``official`` for the 654 frames
  of the official test split, whose rooms are not named); the split is the ``train`` or ``val``
  folder above it.

Both readers accept any image size and raise :class:`~realdata.frames.FrameError` naming the
file and the problem: a missing dataset key, a wrong shape or dtype, depth that is plainly
not metres (max > 20 or median > 15: "looks like millimetres"), or depth with no valid pixel.

Intrinsics: NYU's toolbox (``camera_params.m``) publishes the Kinect colour camera as
fx 518.857901, fy 519.469611, cx 325.582449, cy 253.736166 for 640x480, and its own code uses
them 1-based: ``rgb_plane2rgb_world`` back-projects ``meshgrid(1:W, 1:H) - cx``, and
``project_depth_map`` registers depth into MATLAB pixel ``round(fx x / z + cx)``. In this
project's OpenCV convention (the top-left pixel centre is (0, 0)) the principal point is
therefore one pixel less: :data:`NYU_INTRINSICS` has cx 324.582449, cy 252.736166. (Much
Python code, e.g. Metric3D's NYU demo, uses the published numbers unchanged, which is a one
pixel shift.) A source that is not 640x480 is taken to be the full frame resampled, and gets
``NYU_INTRINSICS.resized``.

Import (:func:`import_nyuv2`), per frame: optional crop, optional resize (RGB by area, depth by
nearest neighbour so no depths mix across edges; the picked source pixel may lie up to half a
source pixel from the destination centre, which the pixel-area intrinsics do not model),
rescaling so the median valid depth is ``target_median_m`` (the paper brings NYU to the working
range of ~1 m; the factor is recorded in ``camera.json``'s ``sensor``), then pixels beyond what
0.1 mm units can hold (6.5535 m) are set to 0 in both depths and counted in ``sensor``. The
dense depth becomes ``depth_gt``, the sparsified one ``depth_raw``. Frame ``k`` of the source
(the index in the .mat; the position in the sorted file list of an h5 folder) is sparsified with
the generator ``SeedSequence([seed, k])``, so reruns reproduce. Splits are by scene: the
source's (h5 folders) or, without one (the labeled .mat, or ``split: fraction``), each scene is
``val`` when a hash of (seed, scene) falls below ``val_fraction``; no scene is in both splits.
Without ``scenes`` in the .mat, every frame is its own scene (``frame_<k>``), so such a split
cannot keep a room's frames together.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import h5py
import numpy as np

from realdata import __version__
from realdata.camera import CameraInfo, Intrinsics
from realdata.config import ConfigError, load_config, to_dict
from realdata.frames import (
    SYNTHETIC_DEPTH_SCALE,
    DatasetWriter,
    FrameError,
    quantize_depth,
    read_dataset_meta,
    read_manifest,
    write_frame_files,
    write_scene_json,
)
from realdata.sparsify import SparsifyConfig, sparsify
from realdata.splits import hashed_split

# The toolbox's published colour intrinsics (1-based principal point), for reference.
NYU_PUBLISHED_COLOR = {"fx": 518.857901, "fy": 519.469611, "cx": 325.582449, "cy": 253.736166}
# The same camera in the OpenCV convention of realdata.camera (cx, cy one pixel less).
NYU_INTRINSICS = Intrinsics(
    fx=518.857901, fy=519.469611, cx=324.582449, cy=252.736166, width=640, height=480
)
# Depth that the 0.1 mm units of SYNTHETIC_DEPTH_SCALE can hold, metres.
MAX_DEPTH_M = 65535 * SYNTHETIC_DEPTH_SCALE
LICENCE = "NYU Depth v2 (see its terms)"
DOMAIN = "nyuv2"
_SCENE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]*")


@dataclass(frozen=True)
class NYUv2Config:
    """How NYU Depth v2 is imported (``realdata nyuv2 --config``)."""

    source: Literal["auto", "mat", "h5"] = "auto"
    """``mat``: the labeled .mat file; ``h5``: a folder of sparse-to-dense .h5 files;
    ``auto``: ``mat`` for a file, ``h5`` for a folder."""
    target_median_m: float = 1.0
    """Depth is scaled so that its median valid depth is this, in metres; 0 = no rescaling."""
    crop: tuple[int, ...] = ()
    """Optional crop ``(x0, y0, x1, y1)`` in source pixels (x1, y1 exclusive), applied before
    ``resize``; e.g. ``(41, 45, 601, 471)`` drops the undistortion border. Empty = none."""
    resize: tuple[int, ...] = ()
    """Optional output size ``(width, height)`` in pixels, e.g. ``(320, 240)``. Empty = none."""
    sparsify: SparsifyConfig = field(default_factory=SparsifyConfig)
    """The sparsifier that makes ``depth_raw`` from the dense depth."""
    split: Literal["source", "fraction"] = "source"
    """``source``: the source's split where it has one (h5 ``train``/``val`` folders), else
    by ``val_fraction``; ``fraction``: always by ``val_fraction`` (per scene)."""
    val_fraction: float = 0.1
    """Share (0-1) of scenes put in ``val`` when splitting by fraction (a hash per scene, so
    the realised share varies with few scenes)."""
    seed: int = 0
    """Seed of the per-frame sparsifier generators and of the scene split."""
    max_frames: int = 0
    """Import at most this many frames, the first in source order; 0 = all."""
    name: str = "nyuv2"
    """Dataset name in ``dataset.json``."""

    def __post_init__(self) -> None:
        if self.target_median_m < 0:
            raise ValueError(f"target_median_m must be >= 0, got {self.target_median_m}")
        if self.crop and (
            len(self.crop) != 4
            or min(self.crop) < 0
            or self.crop[2] <= self.crop[0]
            or self.crop[3] <= self.crop[1]
        ):
            raise ValueError(f"crop must be (x0, y0, x1, y1) with x0 < x1, y0 < y1: {self.crop}")
        if self.resize and (len(self.resize) != 2 or min(self.resize) <= 0):
            raise ValueError(f"resize must be (width, height), both > 0: {self.resize}")
        if not 0.0 <= self.val_fraction <= 1.0:
            raise ValueError(f"val_fraction must be in [0, 1], got {self.val_fraction}")
        if self.max_frames < 0:
            raise ValueError(f"max_frames must be >= 0, got {self.max_frames}")


@dataclass
class NYUv2Sample:
    """One imported frame, as written (and as :func:`realdata.frames.load_frame` reads it).

    Attributes:
        rgb: (H, W, 3) uint8 sRGB.
        depth_gt: (H, W) float32 metres, the (rescaled) dense depth on the 0.1 mm grid, 0 =
            invalid (beyond 6.5535 m after rescaling).
        depth_raw: (H, W) float32 metres, ``depth_gt`` sparsified (holes = 0).
        camera: NYU intrinsics (cropped, resized), identity pose, 0.1 mm depth scale; its
            ``sensor`` records the rescale factor and the dropped far pixels.
    """

    id: str
    scene: str
    view: str
    split: str
    rgb: np.ndarray
    depth_gt: np.ndarray
    depth_raw: np.ndarray
    camera: CameraInfo


# ----------------------------------------------------------------------------- checks


def check_metres(
    depth: np.ndarray, path: str | Path, what: str = "depth", allow_empty: bool = False
) -> np.ndarray:
    """(H, W) depth -> float32 metres, or FrameError naming ``path`` if it is plainly not metres.

    Refused: non-finite or negative values, no valid (> 0) pixel (unless ``allow_empty``), and
    max > 20 or median of the valid pixels > 15, which "looks like millimetres" (NYU's depth
    ends at 10 m).
    """
    d = np.asarray(depth, dtype=np.float32)
    if not np.all(np.isfinite(d)):
        raise FrameError(path, f"{what}: non-finite values (NaN or inf)")
    if np.any(d < 0):
        raise FrameError(path, f"{what}: negative depth {float(d.min()):.4g}")
    valid = d > 0
    if not valid.any():
        if allow_empty:
            return d
        raise FrameError(path, f"{what}: depth is all zero (no valid pixel)")
    mx, med = float(d.max()), float(np.median(d[valid]))
    if mx > 20.0 or med > 15.0:
        raise FrameError(
            path,
            f"{what} looks like millimetres (max {mx:.4g}, median {med:.4g}); expected metres "
            "(NYU depth ends at 10 m)",
        )
    return d


def _check_scene_name(name: str, path: str | Path) -> str:
    if not _SCENE_NAME.fullmatch(name):
        raise FrameError(path, f"scene name {name!r} is not a plain file name")
    return name


def _open_h5(path: Path) -> h5py.File:
    if not path.is_file():
        raise FrameError(path, "file is missing")
    try:
        return h5py.File(path, "r")
    except OSError as err:
        raise FrameError(path, f"not a readable HDF5 file: {err}") from err


def _dataset(f: h5py.File, key: str, path: Path) -> h5py.Dataset:
    if key not in f:
        raise FrameError(path, f"dataset {key!r} is missing (has: {sorted(f.keys())})")
    obj = f[key]
    if not isinstance(obj, h5py.Dataset):
        raise FrameError(path, f"{key!r} is a group, not a dataset")
    return obj


# ----------------------------------------------------------------------------- labeled .mat


def _check_mat_layout(f: h5py.File, path: Path) -> tuple[int, bool]:
    """Number of frames and whether ``rawDepths`` is there; FrameError on a wrong layout."""
    images = _dataset(f, "images", path)
    depths = _dataset(f, "depths", path)
    if images.ndim != 4 or images.shape[1] != 3 or images.dtype != np.uint8:
        raise FrameError(
            path,
            f"'images' has shape {images.shape} {images.dtype}, expected (N, 3, W, H) uint8 "
            "(MATLAB's H x W x 3 x N as h5py reads it)",
        )
    n, _, w, h = images.shape
    for key in ("depths", "rawDepths"):
        if key == "rawDepths" and key not in f:
            continue
        d = depths if key == "depths" else _dataset(f, key, path)
        if d.shape != (n, w, h) or d.dtype.kind != "f":
            raise FrameError(
                path,
                f"{key!r} has shape {d.shape} {d.dtype}, expected {(n, w, h)} float metres "
                f"to match 'images' {images.shape}",
            )
    return n, "rawDepths" in f


def _read_mat_scenes(f: h5py.File, n: int, path: Path) -> list[str] | None:
    if "scenes" not in f:
        return None
    refs = np.asarray(_dataset(f, "scenes", path)).ravel()
    if refs.size != n:
        raise FrameError(path, f"'scenes' has {refs.size} entries for {n} images")
    names = []
    for i, ref in enumerate(refs):
        try:
            chars = np.asarray(f[ref]).ravel()
        except (TypeError, ValueError, KeyError) as err:
            raise FrameError(
                path, f"scenes[{i}] is not a reference to a char array: {err}"
            ) from err
        names.append(_check_scene_name("".join(chr(int(c)) for c in chars), path))
    return names


def read_mat_scenes(path: str | Path) -> list[str] | None:
    """The scene name of every frame of a labeled .mat, or None when it has no ``scenes``."""
    path = Path(path)
    with _open_h5(path) as f:
        n, _ = _check_mat_layout(f, path)
        return _read_mat_scenes(f, n, path)


def _read_mat_frame(
    f: h5py.File, k: int, path: Path, raw: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    rgb = np.ascontiguousarray(f["images"][k].transpose(2, 1, 0))
    depth = check_metres(f["depths"][k].T, path, f"depths[{k}]")
    raw_depth = None
    if raw:
        raw_depth = check_metres(f["rawDepths"][k].T, path, f"rawDepths[{k}]", allow_empty=True)
    return rgb, np.ascontiguousarray(depth), raw_depth


def iter_labeled_mat(
    path: str | Path,
) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray | None]]:
    """Frames of ``nyu_depth_v2_labeled.mat``: ``(index, rgb, depth, raw_depth)``.

    ``rgb`` (H, W, 3) uint8; ``depth`` (H, W) float32 metres (filled); ``raw_depth`` (H, W)
    float32 metres with holes = 0, or None when the file has no ``rawDepths``. ``index`` is
    0-based (MATLAB's frame ``index + 1``).
    """
    path = Path(path)
    with _open_h5(path) as f:
        n, has_raw = _check_mat_layout(f, path)
        for k in range(n):
            yield (k, *_read_mat_frame(f, k, path, has_raw))


# ----------------------------------------------------------------------------- h5 folders


def list_h5_files(root: str | Path) -> list[Path]:
    """All ``*.h5`` files under ``root``, sorted (the source order of an h5 import)."""
    root = Path(root)
    if not root.is_dir():
        raise FrameError(root, "not a folder of .h5 files")
    files = sorted(p for p in root.rglob("*.h5") if p.is_file())
    if not files:
        raise FrameError(root, "no .h5 files under this folder")
    return files


def split_from_path(path: str | Path) -> str | None:
    """``train`` or ``val``: the nearest folder of that name above ``path``; else None."""
    for part in reversed(Path(path).absolute().parts[:-1]):
        if part in ("train", "val"):
            return part
    return None


def read_h5_frame(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """One sparse-to-dense file -> ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 metres."""
    path = Path(path)
    with _open_h5(path) as f:
        rgb = _dataset(f, "rgb", path)
        depth = _dataset(f, "depth", path)
        if rgb.ndim != 3 or rgb.shape[0] != 3 or rgb.dtype != np.uint8:
            raise FrameError(
                path, f"'rgb' has shape {rgb.shape} {rgb.dtype}, expected (3, H, W) uint8"
            )
        if depth.shape != rgb.shape[1:] or depth.dtype.kind != "f":
            raise FrameError(
                path,
                f"'depth' has shape {depth.shape} {depth.dtype}, expected {rgb.shape[1:]} float "
                "metres to match 'rgb'",
            )
        rgb_hwc = np.ascontiguousarray(np.asarray(rgb).transpose(1, 2, 0))
        d = check_metres(np.asarray(depth), path, "'depth'")
    return rgb_hwc, d


def iter_h5_folder(root: str | Path) -> Iterator[tuple[str, str | None, np.ndarray, np.ndarray]]:
    """Frames of a sparse-to-dense folder: ``(relative id, split guess, rgb, depth)``.

    ``relative id``: the path under ``root`` without ``.h5`` (``train/bedroom_0001/00042``);
    ``split guess``: :func:`split_from_path`; ``rgb`` (H, W, 3) uint8; ``depth`` (H, W)
    float32 metres.
    """
    root = Path(root)
    for path in list_h5_files(root):
        rel = path.relative_to(root).with_suffix("").as_posix()
        yield (rel, split_from_path(path), *read_h5_frame(path))


# ----------------------------------------------------------------------------- processing


def rescale_depth(depth: np.ndarray, target_median_m: float = 1.0) -> tuple[np.ndarray, float]:
    """Scale ``depth`` so its median valid depth is ``target_median_m``.

    Args:
        depth: (H, W) metres, 0 = invalid.
        target_median_m: the median wanted, metres (> 0).

    Returns:
        ``(scaled, factor)``: (H, W) float32 metres ``depth * factor`` (0 stays 0) and the
        dimensionless factor.
    """
    if not target_median_m > 0:
        raise ValueError(f"target_median_m must be > 0, got {target_median_m}")
    d = np.asarray(depth, dtype=np.float32)
    valid = d > 0
    if not valid.any():
        raise ValueError("depth has no valid pixel to take a median of")
    factor = float(target_median_m) / float(np.median(d[valid].astype(np.float64)))
    return (d.astype(np.float64) * factor).astype(np.float32), factor


def source_intrinsics(width: int, height: int) -> Intrinsics:
    """NYU colour intrinsics for a full frame of ``width x height`` (resampled if not 640x480)."""
    if (width, height) == (NYU_INTRINSICS.width, NYU_INTRINSICS.height):
        return NYU_INTRINSICS
    return NYU_INTRINSICS.resized(width, height)


@dataclass(frozen=True)
class _Item:
    """A source frame before it is read: enough to name it, skip it or load it."""

    index: int
    scene: str
    view: str
    source_split: str | None
    where: Path
    ref: str
    load: Callable[[], tuple[np.ndarray, np.ndarray]]

    @property
    def id(self) -> str:
        return f"{self.scene}/{self.view}"


def _source_kind(src: Path, cfg: NYUv2Config) -> str:
    if not src.exists():
        raise FrameError(src, "NYU source is missing")
    if cfg.source != "auto":
        return cfg.source
    return "h5" if src.is_dir() else "mat"


def _items(src: Path, kind: str, cfg: NYUv2Config) -> Iterator[_Item]:
    if kind == "mat":
        with _open_h5(src) as f:
            n, _ = _check_mat_layout(f, src)
            scenes = _read_mat_scenes(f, n, src)
            n_use = min(n, cfg.max_frames) if cfg.max_frames else n
            for k in range(n_use):
                yield _Item(
                    index=k,
                    scene=scenes[k] if scenes else f"frame_{k:05d}",
                    view=f"{k:05d}",
                    source_split=None,
                    where=src,
                    ref=f"{src.name}[{k}]",
                    load=lambda k=k: _read_mat_frame(f, k, src, False)[:2],
                )
        return
    files = list_h5_files(src)
    if cfg.max_frames:
        files = files[: cfg.max_frames]
    for i, path in enumerate(files):
        yield _Item(
            index=i,
            scene=_check_scene_name(path.parent.name, path),
            view=_check_scene_name(path.stem, path),
            source_split=split_from_path(path),
            where=path,
            ref=path.relative_to(src).as_posix(),
            load=lambda path=path: read_h5_frame(path),
        )


def _split(item: _Item, cfg: NYUv2Config) -> str:
    if cfg.split == "source" and item.source_split is not None:
        return item.source_split
    return hashed_split(item.scene, cfg.seed, cfg.val_fraction)


def _claim(item: _Item, split: str, splits: dict[str, str], refs: dict[str, str]) -> None:
    """Keep a scene in one split and a frame id to one source file, or raise FrameError."""
    if splits.setdefault(item.scene, split) != split:
        raise FrameError(
            item.where,
            f"scene {item.scene!r} would be in {split!r} but is already in {splits[item.scene]!r} "
            "(splits are by scene)",
        )
    if refs.setdefault(item.id, item.ref) != item.ref:
        raise FrameError(item.where, f"frame id {item.id!r} was already made from {refs[item.id]}")


def _make_sample(item: _Item, split: str, kind: str, cfg: NYUv2Config) -> NYUv2Sample:
    rgb, depth = item.load()
    h, w = depth.shape
    intr = source_intrinsics(w, h)
    if cfg.crop:
        x0, y0, x1, y1 = cfg.crop
        if x1 > w or y1 > h:
            raise FrameError(item.where, f"crop {cfg.crop} exceeds the {w}x{h} image {item.ref}")
        rgb, depth = rgb[y0:y1, x0:x1], depth[y0:y1, x0:x1]
        intr = Intrinsics(intr.fx, intr.fy, intr.cx - x0, intr.cy - y0, x1 - x0, y1 - y0)
    if cfg.resize:
        rw, rh = cfg.resize
        rgb = cv2.resize(rgb, (rw, rh), interpolation=cv2.INTER_AREA)
        depth = cv2.resize(depth, (rw, rh), interpolation=cv2.INTER_NEAREST_EXACT)
        intr = intr.resized(rw, rh)
    factor = 1.0
    if cfg.target_median_m > 0:
        try:
            depth, factor = rescale_depth(depth, cfg.target_median_m)
        except ValueError as err:
            raise FrameError(item.where, f"{item.ref}: {err}") from err
    far = depth > MAX_DEPTH_M
    depth_gt = quantize_depth(np.where(far, 0.0, depth), SYNTHETIC_DEPTH_SCALE)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, item.index]))
    depth_raw = sparsify(depth_gt, np.ascontiguousarray(rgb), cfg.sparsify, rng)
    sensor = {
        "model": "Microsoft Kinect v1 (NYU Depth v2)",
        "source": "nyu_depth_v2_labeled.mat" if kind == "mat" else "sparse-to-dense h5",
        "source_ref": item.ref,
        "source_index": item.index,
        "intrinsics": "NYU colour camera, published cx, cy minus 1 (1-based to OpenCV)",
        "depth_raw": f"sparsified ({cfg.sparsify.kind})",
        "sparsifier": to_dict(cfg.sparsify),
        "depth_rescale_factor": factor,
        "far_pixels_dropped": int(far.sum()),
        "far_limit_m": MAX_DEPTH_M,
    }
    camera = CameraInfo(intr, np.eye(4), SYNTHETIC_DEPTH_SCALE, sensor)
    return NYUv2Sample(
        id=item.id,
        scene=item.scene,
        view=item.view,
        split=split,
        rgb=np.ascontiguousarray(rgb),
        depth_gt=depth_gt,
        depth_raw=depth_raw,
        camera=camera,
    )


def iter_nyuv2_samples(src: str | Path, cfg: NYUv2Config) -> Iterator[NYUv2Sample]:
    """The frames :func:`import_nyuv2` would write, without writing (to stream to a trainer)."""
    src = Path(src)
    kind = _source_kind(src, cfg)
    splits: dict[str, str] = {}
    refs: dict[str, str] = {}
    for item in _items(src, kind, cfg):
        split = _split(item, cfg)
        _claim(item, split, splits, refs)
        yield _make_sample(item, split, kind, cfg)


def _check_same_config(out: Path, config: dict) -> None:
    """An existing dataset must have been imported with this config (``max_frames`` aside)."""
    if not (out / "dataset.json").exists():
        return
    old = read_dataset_meta(out).get("generator", {}).get("config")
    if old is None:
        return
    differ = sorted(
        k for k in set(old) | set(config) if k != "max_frames" and old.get(k) != config.get(k)
    )
    if differ:
        raise FrameError(
            out / "dataset.json",
            f"existing dataset was imported with another config (differs in {differ}); "
            "use the same config to resume, or a new output folder",
        )


def import_nyuv2(src: str | Path, out: str | Path, cfg: NYUv2Config) -> int:
    """Write NYU Depth v2 from ``src`` as a frame-format dataset (domain ``nyuv2``) at ``out``.

    ``src`` is the labeled .mat or a sparse-to-dense folder (``cfg.source``). Frames already in
    ``out`` are skipped, so a killed or partial (``max_frames``) run resumes. Returns the number
    of frames written by this call.
    """
    src, out = Path(src), Path(out)
    kind = _source_kind(src, cfg)
    config = to_dict(cfg)
    _check_same_config(out, config)
    writer = DatasetWriter(
        out,
        name=cfg.name,
        domain=DOMAIN,
        generator={
            "importer": "realdata.nyuv2",
            "package_version": __version__,
            "source": str(src),
            "source_kind": kind,
            "seed": cfg.seed,
            "config": config,
        },
        licence=LICENCE,
    )
    splits = {r.scene: r.split for r in read_manifest(out)}
    refs: dict[str, str] = {}
    written = 0
    for item in _items(src, kind, cfg):
        split = _split(item, cfg)
        _claim(item, split, splits, refs)
        if writer.has(item.id):
            continue
        s = _make_sample(item, split, kind, cfg)
        if not (out / "scenes" / s.scene / "scene.json").exists():
            write_scene_json(
                out, s.scene, {"source": "NYU Depth v2", "scene": s.scene, "source_kind": kind}
            )
        record = write_frame_files(
            out,
            scene=s.scene,
            view=s.view,
            split=s.split,
            domain=DOMAIN,
            rgb=s.rgb,
            depth_raw=s.depth_raw,
            depth_gt=s.depth_gt,
            camera=s.camera,
        )
        writer.add([record])
        written += 1
    return written


# ----------------------------------------------------------------------------- command line


def cmd_nyuv2(args: argparse.Namespace) -> int:
    """Import NYU Depth v2 (labeled .mat or sparse-to-dense .h5 folder) with a sparsifier."""
    try:
        cfg = load_config(NYUv2Config, args.config, args.set)
        written = import_nyuv2(args.src, args.out, cfg)
        total = len(read_manifest(args.out))
    except (FrameError, ConfigError) as err:
        print(f"realdata nyuv2: {err}", file=sys.stderr)
        return 2
    print(f"realdata nyuv2: wrote {written} new frames to {args.out} ({total} in the dataset)")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``nyuv2 SRC --out DATASET [--config YAML] [--set KEY=VALUE ...]`` to ``sub``."""
    p = sub.add_parser("nyuv2", help=cmd_nyuv2.__doc__.splitlines()[0])
    p.add_argument(
        "src", type=Path, help="nyu_depth_v2_labeled.mat, or a sparse-to-dense folder of .h5"
    )
    p.add_argument("--out", type=Path, required=True, help="dataset folder (resumed if present)")
    p.add_argument("--config", type=Path, default=None, help="YAML preset of NYUv2Config")
    p.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="dotted config overrides"
    )
    p.set_defaults(func=cmd_nyuv2)
    return p
