"""The one on-disk frame format (DESIGN.md, "The frame format"), its writer and its reader.

Layout::

    <dataset>/dataset.json                      name, domain, format version, generator, licence
    <dataset>/frames.jsonl                      one line per complete frame
    <dataset>/scenes/<scene>/scene.json         SceneSpec or capture description
    <dataset>/scenes/<scene>/<view>/rgb.png     uint8 sRGB
    <dataset>/scenes/<scene>/<view>/depth_raw.png, depth_gt.png   uint16, depth_scale m/unit
    <dataset>/scenes/<scene>/<view>/camera.json
    optional: depth_true.png, normals.png (uint16 from [-1, 1]), instance.png, material.png,
              ir_left.png, ir_right.png

Every file is written under a temporary name and renamed; a frame enters ``frames.jsonl``
only after all its files exist, so a reader never sees half a frame and a rerun of a killed
writer repairs what it left. The reader validates every file it opens and raises
:class:`FrameError` naming the file and the problem.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from realdata.camera import CameraInfo

FORMAT_VERSION = 1
DOMAINS = ("synthetic", "real", "nyuv2")
SPLITS = ("train", "val", "test")
# Depth scale of synthetic and fused ground truth, metres per uint16 unit (max 6.5535 m).
SYNTHETIC_DEPTH_SCALE = 1e-4

# Optional per-view images: name -> (kind). Kinds decide encoding and validation.
# ``confidence``: the fusion's observation weight of depth_gt, uint16 (0 = no surface).
OPTIONAL_IMAGES = {
    "depth_true": "depth",
    "normals": "normals",
    "instance": "ids",
    "material": "ids",
    "ir_left": "ir",
    "ir_right": "ir",
    "confidence": "ids",
}


class FrameError(ValueError):
    """A file of a dataset that is missing, unreadable or inconsistent; names the file."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


# ----------------------------------------------------------------------------- encodings


def encode_depth(depth_m: np.ndarray, depth_scale: float, name: str = "depth") -> np.ndarray:
    """(H, W) float metres (0 = invalid) -> (H, W) uint16 units of ``depth_scale`` metres.

    Raises ValueError for negative or non-finite values and for depth beyond what the scale
    can hold (65535 units), rather than wrapping or clipping.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"{name}: expected (H, W) depth, got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise ValueError(f"{name}: non-finite depth (store invalid depth as 0, never NaN)")
    if np.any(d < 0):
        raise ValueError(f"{name}: negative depth {d.min():.4f} m")
    units = np.rint(d / depth_scale)
    if units.max(initial=0) > 65535:
        raise ValueError(
            f"{name}: depth {d.max():.4f} m exceeds {65535 * depth_scale:.4f} m, the most "
            f"that depth_scale {depth_scale} m/unit can hold"
        )
    return units.astype(np.uint16)


WORKING_RANGE_M = (0.1, 20.0)
"""Where the median of a view's valid depth must lie, metres: any RGB-D camera on a robot cell
or in a room (a D415 measures from ~0.3 m, a Kinect to ~10 m). A view whose median is outside
is refused as a unit mistake; a camera.json whose ``sensor`` has ``working_range_m: [lo, hi]``
sets another range for unusual scenes."""


def working_range(camera: CameraInfo | None) -> tuple[float, float]:
    """The working range of a view: its ``sensor.working_range_m``, else the default."""
    rng = (camera.sensor.get("working_range_m") if camera is not None else None) or None
    if rng is None:
        return WORKING_RANGE_M
    lo, hi = (float(x) for x in rng)
    if not 0 < lo < hi:
        raise ValueError(f"sensor.working_range_m must be [lo, hi] with 0 < lo < hi, got {rng}")
    return lo, hi


def _likely_mistake(med: float, lo: float, hi: float) -> str:
    for factor, what in (
        (1e-3, "millimetres read as metres (a depth_scale of 1 where 0.001 was meant)"),
        (1e-1, "a depth_scale 10x too large (0.001 m/unit for a 0.0001 m/unit PNG?)"),
        (1e3, "metres stored as uint16 integers (values 0-20), or a depth_scale 1000x too small"),
        (10.0, "a depth_scale 10x too small (0.0001 m/unit for a millimetre PNG?)"),
    ):
        if lo <= med * factor <= hi:
            return what
    return "wrong units or the wrong file"


def check_depth_units(
    depth_m: np.ndarray,
    path: str | Path,
    working_range_m: tuple[float, float] = WORKING_RANGE_M,
    what: str = "depth",
) -> None:
    """Refuse depth whose valid median lies outside ``working_range_m`` (metres), with a
    :class:`FrameError` naming ``path`` and the likely unit mistake. Depth with no valid pixel
    passes (an empty truth is the caller's to judge)."""
    d = np.asarray(depth_m)
    valid = d[np.isfinite(d) & (d > 0)]
    if valid.size == 0:
        return
    med = float(np.median(valid))
    lo, hi = working_range_m
    if lo <= med <= hi:
        return
    raise FrameError(
        path,
        f"{what}: median depth {med:.4g} m is outside the working range {lo:g}-{hi:g} m: looks "
        f"like {_likely_mistake(med, lo, hi)}; if the scene really is there, set "
        f"sensor.working_range_m in camera.json",
    )


def decode_depth(units: np.ndarray, depth_scale: float) -> np.ndarray:
    """(H, W) uint16 -> (H, W) float32 metres; 0 stays 0 (invalid)."""
    return (units.astype(np.float64) * depth_scale).astype(np.float32)


def quantize_depth(depth_m: np.ndarray, depth_scale: float) -> np.ndarray:
    """Depth as it will read back after a write: float32 metres on the ``depth_scale`` grid."""
    return decode_depth(encode_depth(depth_m, depth_scale), depth_scale)


def encode_normals(n: np.ndarray) -> np.ndarray:
    """(H, W, 3) unit normals in [-1, 1] (0 vector = no surface) -> (H, W, 3) uint16."""
    n = np.clip(np.asarray(n, np.float64), -1.0, 1.0)
    return np.rint((n + 1.0) * 0.5 * 65535.0).astype(np.uint16)


def decode_normals(u: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint16 -> (H, W, 3) float32 in [-1, 1]."""
    return (u.astype(np.float64) / 65535.0 * 2.0 - 1.0).astype(np.float32)


# ----------------------------------------------------------------------------- atomic io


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


# ----------------------------------------------------------------------------- records


@dataclass(frozen=True)
class FrameRecord:
    """One line of ``frames.jsonl``: where a frame's files are, relative to the dataset root."""

    id: str
    scene: str
    view: str
    split: str
    domain: str
    paths: dict[str, str]
    stats: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(
            {
                "id": self.id,
                "scene": self.scene,
                "view": self.view,
                "split": self.split,
                "domain": self.domain,
                "paths": self.paths,
                "stats": self.stats,
            },
            sort_keys=True,
        )


@dataclass
class Frame:
    """A loaded frame. Depth in float32 metres, 0 = invalid.

    Attributes:
        rgb: (H, W, 3) uint8 sRGB.
        depth_raw: (H, W) float32 metres, measured (sensor or artifact model).
        depth_gt: (H, W) float32 metres, truth (render or TSDF fusion).
        camera: intrinsics, pose, depth scale, sensor.
        extras: optional images by name: ``depth_true`` (H, W) float32 m, ``normals``
            (H, W, 3) float32 camera frame, ``instance``/``material`` (H, W) uint16,
            ``ir_left``/``ir_right`` (h, w) uint8 or uint16, in the IR imagers' resolution
            (``camera.sensor["ir_intrinsics"]``; without it, the frame's).
    """

    record: FrameRecord
    rgb: np.ndarray
    depth_raw: np.ndarray
    depth_gt: np.ndarray
    camera: CameraInfo
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def mask_raw(self) -> np.ndarray:
        return self.depth_raw > 0

    @property
    def mask_gt(self) -> np.ndarray:
        return self.depth_gt > 0


# ----------------------------------------------------------------------------- writing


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
) -> FrameRecord:
    """Write one frame's files under ``root/scenes/<scene>/<view>/`` and return its record.

    Does not touch the manifest: append the record with :meth:`DatasetWriter.add` once this
    returns (worker processes write files, the parent owns ``frames.jsonl``).

    Args:
        rgb: (H, W, 3) uint8 sRGB.
        depth_raw, depth_gt: (H, W) float metres, 0 = invalid.
        camera: its intrinsics must match the image size; its ``depth_scale`` encodes depth.
        extras: optional images named as in :data:`OPTIONAL_IMAGES`.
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
            if arr.min(initial=0) < 0 or arr.max(initial=0) > 65535:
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

    def add(self, records: Iterable[FrameRecord]) -> None:
        """Append complete frames to ``frames.jsonl`` (one write, flushed and synced)."""
        new = [r for r in records if r.id not in self._ids]
        if not new:
            return
        for r in new:
            _check_record_paths(self.root, r, self.manifest)
        with open(self.manifest, "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            f.write("".join(r.to_json() + "\n" for r in new))
            f.flush()
            os.fsync(f.fileno())
        self._ids.update(r.id for r in new)


# ----------------------------------------------------------------------------- reading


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


def _check_record_paths(root: Path, rec: FrameRecord, where: Path) -> None:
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
        _check_record_paths(root, rec, Path(where))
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
