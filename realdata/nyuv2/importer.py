"""NYU Depth v2 frames as samples (rescaled, holes from the sparsifier, split by scene) and
their import into the frame format; ``realdata nyuv2``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from realdata import __version__
from realdata.camera import CameraInfo, Intrinsics
from realdata.config import ConfigError, load_config, to_dict
from realdata.frames import (
    BEYOND_FORMAT_KEY,
    SYNTHETIC_DEPTH_SCALE,
    DatasetWriter,
    FrameError,
    drop_beyond_format,
    quantize_depth,
    read_dataset_meta,
    read_manifest,
    write_scene_json,
)
from realdata.nyuv2.config import (
    DOMAIN,
    LICENCE,
    MAX_DEPTH_M,
    NYU_INTRINSICS,
    NYUv2Config,
    NYUv2Sample,
)
from realdata.nyuv2.readers import (
    check_mat_layout,
    check_scene_name,
    list_h5_files,
    mat_scene_names,
    open_h5,
    read_h5_frame,
    read_mat_frame,
    split_from_path,
)
from realdata.sparsify import sparsify
from realdata.splits import hashed_split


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
        with open_h5(src) as f:
            n, _ = check_mat_layout(f, src)
            scenes = mat_scene_names(f, n, src)
            n_use = min(n, cfg.max_frames) if cfg.max_frames else n
            for k in range(n_use):
                yield _Item(
                    index=k,
                    scene=scenes[k] if scenes else f"frame_{k:05d}",
                    view=f"{k:05d}",
                    source_split=None,
                    where=src,
                    ref=f"{src.name}[{k}]",
                    load=lambda k=k: read_mat_frame(f, k, src, False)[:2],
                )
        return
    files = list_h5_files(src)
    if cfg.max_frames:
        files = files[: cfg.max_frames]
    for i, path in enumerate(files):
        yield _Item(
            index=i,
            scene=check_scene_name(path.parent.name, path),
            view=check_scene_name(path.stem, path),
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
    depth, far = drop_beyond_format(depth, SYNTHETIC_DEPTH_SCALE)
    depth_gt = quantize_depth(depth, SYNTHETIC_DEPTH_SCALE)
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
        BEYOND_FORMAT_KEY: far,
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
        writer.add_view(
            scene=s.scene,
            view=s.view,
            split=s.split,
            rgb=s.rgb,
            depth_raw=s.depth_raw,
            depth_gt=s.depth_gt,
            camera=s.camera,
        )
        written += 1
    return written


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
