"""Inference with a trained network: a completer, ``complete()``, folder prediction.

The network is used exactly as the classical completers are, behind
``complete(rgb, depth_raw, camera) -> depth``: (H, W, 3) uint8, (H, W) float32 metres with
0 = invalid, result (H, W) float32 metres. The input fill named in the checkpoint's model
config (``ModelConfig.fill``) is made here, as in training.

``predict_folder`` reads either a frame-format dataset (with ``frames.jsonl``) or plain
pairs of RGB and uint16 depth PNGs (``rgb/<name>.png`` + ``depth/<name>.png``, or
``<name>_rgb.png`` + ``<name>_depth.png`` side by side) and writes uint16 depth PNGs,
float32 ``.npy`` or 32-bit float TIFF. Frames of any size: the network runs at the pixel
scale it was trained at (:class:`NetworkCompleter`) and answers at the frame's own.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import torch

from model.checkpoint import build_from_checkpoint, load_checkpoint, resolve_device
from model.completers import as_depth, check_fill, fill_channels, fill_stack
from model.completers.base import resize_depth_area, resize_frame  # noqa: F401 (re-exported)
from model.data import arrays_to_sample
from model.network import DepthCompletionNet
from realdata.camera import CameraInfo
from realdata.frames import (
    FrameError,
    decode_depth,
    encode_depth,
    iter_frames,
    read_manifest,
    read_png,
    report_broken_frame,
    write_png,
)


def run_network(
    net: torch.nn.Module,
    rgb: torch.Tensor,
    depth_fill: torch.Tensor,
    mask: torch.Tensor,
    flip: bool = False,
) -> torch.Tensor:
    """``net``'s depth (B, 1, H, W) metres for (B, 3, H, W) RGB in [0, 1], the (B, K, H, W)
    filled depth (metres; K fills for a choice ``a|b|...``) and the (B, 1, H, W) validity mask;
    ``flip``: the mean of that and the mirrored prediction for the left-right mirrored input
    (test-time augmentation: twice the time; the networks are trained with horizontal flips,
    and on the learning bench it lowered the part-hole MAE by about 2%)."""
    out = net(rgb, depth_fill, mask)
    if flip:
        mirrored = net(rgb.flip(-1), depth_fill.flip(-1), mask.flip(-1)).flip(-1)
        out = 0.5 * (out + mirrored)
    return out


DEPTH_RESIZE = ("area", "nearest")
"""How :class:`NetworkCompleter` resizes measured depth to the network's scale."""


class NetworkCompleter:
    """A trained :class:`DepthCompletionNet` behind the completer interface, at the pixel
    scale it was trained at.

    A frame from another camera (e.g. a 1280x720 sensor for a network trained on 320x180
    renders) is resized by ``scale`` before the network: RGB by area (linear when enlarging),
    the measured depth as ``depth_resize`` says, and the network's output is resized back
    bilinearly (``native_fill`` = False) or only its correction of its fill, added to the
    fill made at the frame's own size (``native_fill``). ``scale`` is the ratio of the
    training frames' focal length to the frame's (``camera`` known), else of their widths;
    the training pixel scale comes from the checkpoint (``pixel_scale``, written by the
    trainer), or from ``working_width`` (pixels; 0 = run at native resolution).

    The defaults (area, no native fill) were chosen on the real-sensor benchmark
    (``bench/real.py``, docs/experiments.md "Resizing the measured depth"): lower hole MAE
    than nearest-neighbour depth with the native fill on 8 of its 10 rows, at the time of
    the network alone (the native fill is a joint bilateral at full size, more than the
    rest together on a 1280x720 frame).

    Args:
        checkpoint: the trained network.
        device: ``auto``, ``cpu``, ``cuda``, ``cuda:N``.
        half: float16 on CUDA.
        working_width: overrides the checkpoint's scale: the width in pixels the network
            runs at (the height follows the aspect ratio); 0 = native; None = the
            checkpoint's (native for checkpoints without one).
        keep_valid: return the measured depth unchanged where it is valid (> 0), the
            network's only in the holes; False = the network's everywhere (it also refines
            measured pixels, which is what ``model evaluate`` scores).
        flip: average the prediction with that of the mirrored frame (:func:`run_network`;
            twice the network's time).
        native_fill: for a residual network on a resized frame, resize back only its
            correction (output minus its base, at the network's scale) and add it to the
            base made at the frame's own resolution, so that a correction of zero returns
            that fill exactly: its fill, or for a pair or a choice of fills each fill made
            at full size, mixed by the network's per-pixel weights resized back bilinearly.
            True: every fill at full size (a full-size joint bilateral or colorization:
            slower than the rest together); a name or names joined by ``|`` (e.g.
            ``nearest``): only those fills of the choice at full size, made beside the
            network, the others taken at the network's scale and resized back (nearest at
            full size keeps the hole edges sharp; 0.05-0.13 s more at 1280x720 in
            ``bench/real.py``, docs/experiments.md "nearest made at full size"). False
            (default): resize back the whole output.
        depth_resize: how measured depth is resized to the network's scale. ``area``
            (default, :func:`resize_depth_area`): a network pixel takes the mean of the
            measured pixels it overlaps, weighted by overlap, and is a hole only where it
            overlaps none; ``nearest``: the depth of the pixel nearest its centre (holes
            kept as sampled, as the trainer's scale augmentation does).
        fill_threads: threads that make a choice's fills side by side (``a|b|c``: the same
            fills, the others beside the colorization's factorization; ``fill_stack``); None
            (default) = torch's intra-op threads at each call.
    """

    name = "network"

    def __init__(
        self,
        checkpoint: str | Path,
        device: str = "auto",
        half: bool = False,
        working_width: int | None = None,
        keep_valid: bool = False,
        flip: bool = True,
        native_fill: bool | str = False,
        depth_resize: str = "area",
        fill_threads: int | None = None,
    ):
        if fill_threads is not None and fill_threads < 1:
            raise ValueError(f"fill_threads must be >= 1 (None: torch's), got {fill_threads}")
        self.fill_threads = fill_threads
        if depth_resize not in DEPTH_RESIZE:
            raise ValueError(f"depth_resize must be one of {DEPTH_RESIZE}, got {depth_resize!r}")
        self.device = resolve_device(device)
        self.flip = flip
        self.depth_resize = depth_resize
        self.checkpoint = Path(checkpoint)
        if working_width is not None and working_width < 0:
            raise ValueError(f"working_width must be >= 0 pixels, got {working_width}")
        ckpt = load_checkpoint(checkpoint, self.device)
        self.net: DepthCompletionNet = build_from_checkpoint(ckpt, self.device, str(checkpoint))
        stored = ckpt.get("pixel_scale") or {}
        self.train_width: int | None = stored.get("width")
        self.train_fx: float | None = stored.get("fx")
        if working_width is not None:
            self.train_width, self.train_fx = (working_width or None), None
        self.native_parts = self._native_parts(native_fill)
        self.keep_valid = keep_valid
        self.half = half and self.device.type == "cuda"
        if self.half:
            self.net = self.net.half()
        # channels_last: 1.4x faster on CPU (oneDNN) and the layout tensor cores want
        self.net = self.net.to(memory_format=torch.channels_last)

    @property
    def fill(self) -> str:
        return self.net.cfg.fill

    def _native_parts(self, native_fill: bool | str) -> tuple[str, ...]:
        """The fills ``native_fill`` makes at full size, in the order of the network's."""
        parts = check_fill(self.fill) if fill_channels(self.fill) > 1 else (self.fill,)
        if isinstance(native_fill, bool):
            return parts if native_fill else ()
        want = native_fill.split("|")
        bad = [p for p in want if p not in parts]
        if bad:  # "" splits to [""]: refused here too
            raise ValueError(
                f"native_fill {native_fill!r}: {', '.join(map(repr, bad))} "
                f"not among the fills of {self.checkpoint} ({self.fill!r}); True = all of them"
            )
        return tuple(p for p in parts if p in want)

    def scale(self, width: int, camera: CameraInfo | None = None) -> float:
        """Resize factor for a frame ``width`` pixels wide (1 = native)."""
        if self.train_fx and camera is not None:
            return self.train_fx / camera.intrinsics.fx
        if self.train_width:
            return self.train_width / width
        return 1.0

    @torch.inference_mode()
    def complete(
        self, rgb: np.ndarray, depth_raw: np.ndarray, camera: CameraInfo | None = None
    ) -> np.ndarray:
        """(H, W, 3) uint8, (H, W) float32 metres (0 = invalid) -> (H, W) float32 metres."""
        rgb = np.asarray(rgb)
        depth_raw = as_depth(depth_raw, "depth_raw")  # integers refused; NaN, inf, <= 0 -> 0
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        if depth_raw.shape != rgb.shape[:2]:
            raise ValueError(f"depth_raw {depth_raw.shape} does not match rgb {rgb.shape[:2]}")
        if not depth_raw.any():
            return depth_raw  # no measured pixel: an empty result, not invented depth
        h, w = depth_raw.shape
        s = self.scale(w, camera)
        size = (max(1, round(w * s)), max(1, round(h * s)))
        if size == (w, h):
            out = self._run(rgb, depth_raw)[0]
        elif self.native_parts and self.net.cfg.residual:
            out = self._native(rgb, depth_raw, s)
        else:
            small_out, _ = self._run(*resize_frame(rgb, depth_raw, s, self.depth_resize))
            out = cv2.resize(small_out, (w, h), interpolation=cv2.INTER_LINEAR)
        if self.keep_valid:
            out = np.where(depth_raw > 0, depth_raw, out)
        return out

    def batch(self, rgb: np.ndarray, depth_raw: np.ndarray) -> dict[str, torch.Tensor]:
        """The network's inputs for one frame at the size given: (1, C, H, W) tensors on the
        device, in its precision and the channels-last layout."""
        s = arrays_to_sample(rgb, depth_raw, fill=self.fill, fill_threads=self._fill_threads())
        dtype = torch.float16 if self.half else torch.float32
        return {
            k: v[None].to(self.device, dtype).contiguous(memory_format=torch.channels_last)
            for k, v in s.items()
        }

    def _fill_threads(self) -> int:
        return self.fill_threads or torch.get_num_threads()

    def _run(self, rgb: np.ndarray, depth_raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The network's depth and the fill it was given (a choice's mean), (H, W) metres each."""
        b = self.batch(rgb, depth_raw)
        out = run_network(self.net, b["rgb"], b["fill"], b["mask"], self.flip)
        return out[0, 0].float().cpu().numpy(), self.given_fill(b)

    def _native(self, rgb: np.ndarray, depth_raw: np.ndarray, s: float) -> np.ndarray:
        """``native_fill``'s path on a frame resized by ``s``: (H, W) metres, the network's
        correction and weights resized back onto its fills, :attr:`native_parts` made at the
        frame's size (in a thread beside the network), the others resized back."""
        h, w = depth_raw.shape

        def up(x: np.ndarray) -> np.ndarray:
            return cv2.resize(x, (w, h), interpolation=cv2.INTER_LINEAR)

        threads = self._fill_threads()
        with ThreadPoolExecutor(1) as pool:
            full = pool.submit(fill_stack, "|".join(self.native_parts), rgb, depth_raw, threads)
            b = self.batch(*resize_frame(rgb, depth_raw, s, self.depth_resize))
            correction, weights = self._parts(b)
            full = full.result()
        if weights is None:
            fill = full[0]
        else:
            small = b["fill"][0].float().cpu().numpy()
            native = dict(zip(self.native_parts, full, strict=True))
            parts = check_fill(self.fill)
            fills = np.stack([native[p] if p in native else up(small[k])
                              for k, p in enumerate(parts)])  # fmt: skip
            ws = np.stack([up(x) for x in weights])
            fill = (ws * fills).sum(0) / np.maximum(ws.sum(0), 1e-6)
        return np.maximum(fill + up(correction), 0.0)

    def _parts(self, b: dict[str, torch.Tensor]) -> tuple[np.ndarray, np.ndarray | None]:
        """For a :meth:`batch` ``b``, a residual network's correction (its depth minus its
        base, (H, W) metres) and its fills' weights in that base ((K, H, W), None for one
        fill); with ``flip`` each the mean of the frame's and the mirrored frame's (their mix
        is then the flipped mean of :func:`run_network`, the fills being mirror images)."""
        passes = [self.net(b["rgb"], b["fill"], b["mask"], all_outputs=True)]
        if self.flip:
            m = self.net(*(b[k].flip(-1) for k in ("rgb", "fill", "mask")), all_outputs=True)
            passes.append(m)
        corrections, weights = [], []
        for k, o in enumerate(passes):
            back = (lambda t: t.flip(-1)) if k else (lambda t: t)
            corrections.append(back(o.depth - o.base))
            if o.weights is not None:
                weights.append(back(o.weights))
        correction = torch.stack(corrections).mean(0)[0, 0].float().cpu().numpy()
        if not weights:
            return correction, None
        return correction, torch.stack(weights).mean(0)[0].float().cpu().numpy()

    @staticmethod
    def given_fill(batch: dict[str, torch.Tensor]) -> np.ndarray:
        """The fill of a :meth:`batch` as the network's residual starts from it: (H, W)
        metres (a choice's mean)."""
        return batch["fill"][0].float().mean(0).cpu().numpy()


@lru_cache(maxsize=4)
def _cached_completer(checkpoint: str, device: str) -> NetworkCompleter:
    return NetworkCompleter(checkpoint, device)


def complete(
    rgb: np.ndarray,
    depth_raw: np.ndarray,
    camera: CameraInfo | None = None,
    *,
    checkpoint: str | Path,
    device: str = "auto",
) -> np.ndarray:
    """Complete one frame with the network of ``checkpoint`` (loaded once and cached).

    ``rgb`` (H, W, 3) uint8, ``depth_raw`` (H, W) float32 metres with 0 = invalid; returns
    (H, W) float32 metres. ``camera`` is accepted for the common completer interface.
    """
    return _cached_completer(str(Path(checkpoint).resolve()), device).complete(
        rgb, depth_raw, camera
    )


@dataclass(frozen=True)
class PairInput:
    """One plain RGB + uint16 depth PNG pair."""

    name: str
    rgb: Path
    depth: Path


def find_pairs(folder: Path) -> list[PairInput]:
    """RGB/depth PNG pairs of a plain folder (layouts in the module docstring), by name.

    A depth PNG without its RGB (or the reverse) is an error naming the file.
    """
    pairs = []
    if (folder / "rgb").is_dir() and (folder / "depth").is_dir():
        rgbs = {p.stem: p for p in (folder / "rgb").glob("*.png")}
        depths = {p.stem: p for p in (folder / "depth").glob("*.png")}
    else:
        rgbs = {p.name[: -len("_rgb.png")]: p for p in folder.glob("*_rgb.png")}
        depths = {p.name[: -len("_depth.png")]: p for p in folder.glob("*_depth.png")}
    for name in sorted(set(rgbs) | set(depths)):
        if name not in rgbs:
            raise FileNotFoundError(f"{depths[name]}: depth PNG without an RGB PNG beside it")
        if name not in depths:
            raise FileNotFoundError(f"{rgbs[name]}: RGB PNG without a depth PNG beside it")
        pairs.append(PairInput(name, rgbs[name], depths[name]))
    if not pairs:
        raise FileNotFoundError(
            f"{folder}: no frames.jsonl and no RGB/depth PNG pairs (rgb/<name>.png + "
            "depth/<name>.png, or <name>_rgb.png + <name>_depth.png)"
        )
    return pairs


def _load_pair(pair: PairInput, depth_scale: float) -> tuple[np.ndarray, np.ndarray]:
    rgb = read_png(pair.rgb, "rgb")
    if rgb.ndim == 2:
        rgb = np.repeat(rgb[..., None], 3, axis=2)
    rgb = rgb[..., :3]
    if rgb.dtype != np.uint8:
        raise FrameError(pair.rgb, f"RGB must be 8-bit, got {rgb.dtype}")
    units = read_png(pair.depth, "depth")
    if units.ndim != 2 or units.dtype != np.uint16:
        raise FrameError(pair.depth, f"depth must be a 1-channel uint16 PNG, got {units.dtype}")
    if units.shape != rgb.shape[:2]:
        raise FrameError(pair.depth, f"depth {units.shape} and RGB {rgb.shape[:2]} differ")
    return rgb, decode_depth(units, depth_scale)


OUTPUT_FORMATS = ("png", "npy", "tiff")
"""``png``: uint16 in units of ``depth_scale`` metres (sub-unit changes are rounded away);
``npy``: float32 metres (``numpy.load``); ``tiff``: 32-bit float metres (``cv2.imread(path,
cv2.IMREAD_UNCHANGED)``)."""


def _input_folders(input_dir: Path, frame_format: bool) -> set[Path]:
    """Every folder that holds an input file of ``input_dir`` (resolved)."""
    if frame_format:
        files = [input_dir / "frames.jsonl"]
        for rec in read_manifest(input_dir):
            files += [input_dir / p for p in rec.paths.values()]
    else:
        files = [f for pair in find_pairs(input_dir) for f in (pair.rgb, pair.depth)]
    return {f.resolve().parent for f in files} | {input_dir.resolve()}


def write_depth(base: Path, depth: np.ndarray, fmt: str, depth_scale: float = 0.001) -> Path:
    """Write (H, W) float32 metres as ``<base>.<fmt>`` (:data:`OUTPUT_FORMATS`); the path."""
    path = base.parent / f"{base.name}.{fmt}"
    if fmt == "png":
        write_png(path, encode_depth(depth, depth_scale, name=str(path)))
    elif fmt == "npy":
        np.save(path, np.asarray(depth, np.float32))
    elif fmt == "tiff":
        if not cv2.imwrite(str(path), np.asarray(depth, np.float32)):
            raise OSError(f"{path}: OpenCV could not write the TIFF")
    else:
        raise ValueError(f"unknown output format {fmt!r} (known: {OUTPUT_FORMATS})")
    return path


def predict_folder(
    completer,
    input_dir: str | Path,
    output_dir: str | Path,
    split: str | None = None,
    depth_scale: float = 0.001,
    fmt: str = "png",
) -> dict:
    """Complete every frame of ``input_dir``; write ``<output>/<name>.<fmt>`` (see
    :data:`OUTPUT_FORMATS`; png in units of ``depth_scale`` metres) and ``predictions.jsonl``
    (input and output paths per frame).

    Frame-format input: names are frame ids with ``/`` as ``__``, and its own depth scale is
    used for reading; ``split`` limits to one split. A broken frame or pair is reported and
    skipped, and listed in the returned summary. Existing outputs are overwritten, but an
    output folder that holds any of the inputs (the input folder itself, its ``depth/``, a
    frame's folder) is refused before anything is written.
    """
    input_dir, output_dir = Path(input_dir), Path(output_dir)
    if fmt not in OUTPUT_FORMATS:
        raise ValueError(f"unknown output format {fmt!r} (known: {OUTPUT_FORMATS})")
    frame_format = (input_dir / "frames.jsonl").is_file()
    if output_dir.resolve() in _input_folders(input_dir, frame_format):
        raise ValueError(
            f"{output_dir}: this folder holds input files of {input_dir}; predictions would "
            "overwrite or mix with them: choose another --output"
        )
    output_dir.mkdir(parents=True, exist_ok=True)
    rows, skipped = [], []

    def write(name: str, depth: np.ndarray, source: dict) -> None:
        path = write_depth(output_dir / name, depth, fmt, depth_scale)
        rows.append({"name": name, "output": path.name, **source})

    if frame_format:

        def skip(rec, err):
            report_broken_frame(rec, err)
            skipped.append({"frame": rec.id, "error": str(err)})

        for frame in iter_frames(input_dir, split=split, on_error=skip):
            depth = completer.complete(frame.rgb, frame.depth_raw, frame.camera)
            write(frame.record.id.replace("/", "__"), depth, {"frame": frame.record.id})
    else:
        for pair in find_pairs(input_dir):
            try:
                rgb, raw = _load_pair(pair, depth_scale)
            except FrameError as err:
                print(f"skipping broken pair {pair.name}: {err}", file=sys.stderr)
                skipped.append({"frame": pair.name, "error": str(err)})
                continue
            depth = completer.complete(rgb, raw, None)
            write(pair.name, depth, {"rgb": str(pair.rgb), "depth": str(pair.depth)})
    (output_dir / "predictions.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return {"written": len(rows), "skipped": skipped, "output": str(output_dir)}
