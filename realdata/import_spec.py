"""``realdata import --layout files SPEC.yaml``: RGB-D files in any folder layout and depth
encoding, described by a small YAML file instead of a fixed folder structure.

Public datasets and lab dumps each store depth their own way (NYU Depth v2 and 7-Scenes in
millimetres, TUM in 1/5000 m, Kinect v2 tools in 0.1 mm with 65535 for "no return", SUN RGB-D
with its bits rotated). The spec says which, so the files are read as they are::

    scene: nyu_demo                  # scene name (default: the spec file's stem)
    root: ../shared/realdata-samples/metric3d-nyu-demo   # file paths below are relative to
                                     # it (default: the spec's folder); relative to the spec
    sensor: {model: Kinect v1}       # free-form, stored in every camera.json
    intrinsics: {fx: 518.86, fy: 519.47, cx: 325.58, cy: 253.74}
                                     # of the colour image's pixel grid (OpenCV centres), or
                                     # per frame; scaled with the image when rgb_to_depth_size
    depth_scale: 0.001               # metres per stored unit (after decoding)
    encoding: linear                 # linear | sun (SUN RGB-D: 16-bit rotate right by 3)
    invalid: [65535]                 # stored values that mean "no depth" besides 0
    rgb_to_depth_size: false         # resize the colour image to the depth's size (a sensor
                                     # with a low-resolution depth map, e.g. ARKit)
    frames:
      - {rgb: rgb/rgb_00000.jpg, depth: depth/sync_depth_00000.png}
      - {rgb: ..., depth: ..., pose: frame-000000.pose.txt, view: f0}
                                     # pose: optional 4x4 camera-to-world text file
                                     # (7-Scenes, metres), or a 4x4 list; view: its name
                                     # (default: the depth file's stem)

Depth must be registered to the colour image (same pixel grid, or the same field of view with
``rgb_to_depth_size``); every depth image goes through the importer's unit check.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import yaml

from realdata.camera import Intrinsics
from realdata.frames import FrameError
from realdata.importers.readers import RawView, check_depth_units, read_rgb

ENCODINGS = ("linear", "sun")
SPEC_KEYS = {
    "scene",
    "root",
    "sensor",
    "intrinsics",
    "depth_scale",
    "encoding",
    "invalid",
    "rgb_to_depth_size",
    "frames",
    "licence",
}
FRAME_KEYS = {"rgb", "depth", "pose", "view", "intrinsics"}


def read_spec(path: str | Path) -> dict:
    """The spec at ``path``, checked: unknown keys, missing fields and bad values are errors
    that name the file."""
    path = Path(path)
    if not path.is_file():
        raise FrameError(path, "spec file not found (realdata import --layout files SPEC.yaml)")
    try:
        spec = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise FrameError(path, f"not valid YAML: {err}") from err
    if not isinstance(spec, dict):
        raise FrameError(path, "must be a YAML mapping (scene, intrinsics, depth_scale, frames)")
    unknown = sorted(set(spec) - SPEC_KEYS)
    if unknown:
        raise FrameError(path, f"unknown keys {unknown} (known: {sorted(SPEC_KEYS)})")
    for key in ("depth_scale", "frames"):
        if key not in spec:
            raise FrameError(path, f"missing {key!r}")
    scale = spec["depth_scale"]
    if not isinstance(scale, int | float) or not np.isfinite(scale) or scale <= 0:
        raise FrameError(path, f"depth_scale must be a positive number of metres, got {scale!r}")
    if spec.get("encoding", "linear") not in ENCODINGS:
        raise FrameError(path, f"encoding {spec['encoding']!r} is not one of {ENCODINGS}")
    frames = spec["frames"]
    if not isinstance(frames, list) or not frames:
        raise FrameError(path, "frames must be a non-empty list of {rgb, depth} entries")
    for i, f in enumerate(frames):
        if not isinstance(f, dict) or not {"rgb", "depth"} <= set(f):
            raise FrameError(path, f"frames[{i}] needs rgb and depth file paths")
        bad = sorted(set(f) - FRAME_KEYS)
        if bad:
            raise FrameError(path, f"frames[{i}]: unknown keys {bad} (known: {sorted(FRAME_KEYS)})")
        if "intrinsics" not in f and "intrinsics" not in spec:
            raise FrameError(path, f"frames[{i}]: no intrinsics (set them for the spec or frame)")
    return spec


def decode_depth_units(units: np.ndarray, encoding: str, invalid: list[int]) -> np.ndarray:
    """Stored uint16 depth -> depth in stored units as float32 (0 = none), by ``encoding``."""
    u = units.astype(np.uint16)
    if encoding == "sun":
        u = (u >> 3) | (u << 13)  # SUN RGB-D's toolbox: bitor(bitshift(d, -3), bitshift(d, 13))
    bad = np.isin(units, np.asarray(invalid, np.int64)) if invalid else np.zeros(u.shape, bool)
    out = u.astype(np.float32)
    out[bad] = 0.0
    return out


def _intrinsics(d: object, where: Path, width: int, height: int) -> Intrinsics:
    if not isinstance(d, dict) or not {"fx", "fy", "cx", "cy"} <= set(d):
        raise FrameError(where, f"intrinsics need fx, fy, cx, cy in pixels, got {d!r}")
    try:
        vals = {k: float(d[k]) for k in ("fx", "fy", "cx", "cy")}
    except (TypeError, ValueError) as err:
        raise FrameError(where, f"intrinsics must be numbers, got {d!r}") from err
    if not all(np.isfinite(v) for v in vals.values()) or vals["fx"] <= 0 or vals["fy"] <= 0:
        raise FrameError(where, f"intrinsics must be finite with fx, fy > 0, got {vals}")
    w, h = int(d.get("width", width)), int(d.get("height", height))
    intr = Intrinsics(**vals, width=w, height=h)
    return intr if (w, h) == (width, height) else intr.resized(width, height)


def _pose(p: object, root: Path, where: Path) -> np.ndarray:
    if p is None:
        return np.eye(4)
    if isinstance(p, str):
        path = root / p
        try:
            T = np.loadtxt(path, dtype=np.float64)
        except (OSError, ValueError) as err:
            raise FrameError(path, f"pose not readable as a 4x4 text matrix: {err}") from err
        where = path
    else:
        T = np.asarray(p, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)) or not np.allclose(T[3], [0, 0, 0, 1]):
        raise FrameError(where, f"pose must be a finite 4x4 camera-to-world matrix, got {T}")
    return T


def iter_spec(spec_path: str | Path) -> Iterator[RawView]:
    """The views of the files a spec describes (see the module docstring)."""
    spec_path = Path(spec_path)
    spec = read_spec(spec_path)
    root = (spec_path.parent / spec.get("root", ".")).resolve()
    scene = str(spec.get("scene", spec_path.stem))
    scale = float(spec["depth_scale"])
    encoding = spec.get("encoding", "linear")
    invalid = [int(v) for v in spec.get("invalid", [])]
    sensor = dict(spec.get("sensor", {}))
    for f in spec["frames"]:
        rgb_path, depth_path = root / f["rgb"], root / f["depth"]
        rgb = read_rgb(rgb_path)
        units = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED)
        if units is None:
            raise FrameError(depth_path, "depth image missing or not readable")
        if units.ndim != 2 or units.dtype != np.uint16:
            raise FrameError(
                depth_path, f"depth must be single-channel uint16, got {units.dtype} {units.shape}"
            )
        depth = decode_depth_units(units, encoding, invalid) * np.float32(scale)
        check_depth_units(depth, depth_path)
        h, w = depth.shape
        if spec.get("rgb_to_depth_size") and rgb.shape[:2] != (h, w):
            rgb_size = (rgb.shape[1], rgb.shape[0])
            rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
        else:
            rgb_size = (w, h)
        if rgb.shape[:2] != (h, w):
            raise FrameError(
                depth_path,
                f"depth {w}x{h} and colour {rgb.shape[1]}x{rgb.shape[0]} differ: register "
                "depth to colour, or set rgb_to_depth_size for a low-resolution depth map",
            )
        intr = _intrinsics(f.get("intrinsics", spec.get("intrinsics")), spec_path, *rgb_size)
        if (intr.width, intr.height) != (w, h):
            intr = intr.resized(w, h)
        yield RawView(
            scene,
            str(f.get("view", Path(f["depth"]).stem)),
            rgb,
            depth,
            None,
            intr,
            _pose(f.get("pose"), root, spec_path),
            scale,
            str(depth_path),
            sensor,
        )
