"""Reading NYU Depth v2's layouts: the labeled ``.mat`` (HDF5) and sparse-to-dense ``.h5``
folders, each file checked (depth in metres, scene names)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np

from realdata.frames import FrameError, check_depth_units
from realdata.nyuv2.config import SCENE_NAME


def check_metres(
    depth: np.ndarray, path: str | Path, what: str = "depth", allow_empty: bool = False
) -> np.ndarray:
    """(H, W) depth -> float32 metres, or FrameError naming ``path`` if it is plainly not metres.

    Refused: non-finite or negative values, no valid (> 0) pixel (unless ``allow_empty``), and
    a valid median outside the frame format's working range
    (:func:`realdata.frames.check_depth_units`, which names the likely unit mistake, e.g.
    millimetres; NYU's depth ends at 10 m).
    """
    d = np.asarray(depth, dtype=np.float32)
    if not np.all(np.isfinite(d)):
        raise FrameError(path, f"{what}: non-finite values (NaN or inf)")
    if np.any(d < 0):
        raise FrameError(path, f"{what}: negative depth {float(d.min()):.4g}")
    if not (d > 0).any():
        if allow_empty:
            return d
        raise FrameError(path, f"{what}: depth is all zero (no valid pixel)")
    check_depth_units(d, path, what=what)
    return d


def check_scene_name(name: str, path: str | Path) -> str:
    if not SCENE_NAME.fullmatch(name):
        raise FrameError(path, f"scene name {name!r} is not a plain file name")
    return name


def open_h5(path: Path) -> h5py.File:
    if not path.is_file():
        raise FrameError(path, "file is missing")
    try:
        return h5py.File(path, "r")
    except OSError as err:
        raise FrameError(path, f"not a readable HDF5 file: {err}") from err


def h5_dataset(f: h5py.File, key: str, path: Path) -> h5py.Dataset:
    if key not in f:
        raise FrameError(path, f"dataset {key!r} is missing (has: {sorted(f.keys())})")
    obj = f[key]
    if not isinstance(obj, h5py.Dataset):
        raise FrameError(path, f"{key!r} is a group, not a dataset")
    return obj


def check_mat_layout(f: h5py.File, path: Path) -> tuple[int, bool]:
    """Number of frames and whether ``rawDepths`` is there; FrameError on a wrong layout."""
    images = h5_dataset(f, "images", path)
    depths = h5_dataset(f, "depths", path)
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
        d = depths if key == "depths" else h5_dataset(f, key, path)
        if d.shape != (n, w, h) or d.dtype.kind != "f":
            raise FrameError(
                path,
                f"{key!r} has shape {d.shape} {d.dtype}, expected {(n, w, h)} float metres "
                f"to match 'images' {images.shape}",
            )
    return n, "rawDepths" in f


def mat_scene_names(f: h5py.File, n: int, path: Path) -> list[str] | None:
    if "scenes" not in f:
        return None
    refs = np.asarray(h5_dataset(f, "scenes", path)).ravel()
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
        names.append(check_scene_name("".join(chr(int(c)) for c in chars), path))
    return names


def read_mat_scenes(path: str | Path) -> list[str] | None:
    """The scene name of every frame of a labeled .mat, or None when it has no ``scenes``."""
    path = Path(path)
    with open_h5(path) as f:
        n, _ = check_mat_layout(f, path)
        return mat_scene_names(f, n, path)


def read_mat_frame(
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
    with open_h5(path) as f:
        n, has_raw = check_mat_layout(f, path)
        for k in range(n):
            yield (k, *read_mat_frame(f, k, path, has_raw))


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
    with open_h5(path) as f:
        rgb = h5_dataset(f, "rgb", path)
        depth = h5_dataset(f, "depth", path)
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
