"""Frame-format datasets as torch samples.

Parsing (which frames, where) is :mod:`realdata.frames`; this module only loads and
transforms. A sample is a dict of float32 tensors:

- ``rgb`` (3, H, W) in [0, 1]
- ``depth_raw`` (1, H, W) metres, 0 = invalid
- ``mask`` (1, H, W) 1 where ``depth_raw`` is valid
- ``fill`` (1, H, W) metres, ``depth_raw`` with holes filled by the configured classical
  completer (``ModelConfig.fill``: nearest by default; ``none`` leaves the holes 0); computed
  once per frame and cached when the input is fixed, per sample when it is re-degraded
- ``depth_gt`` (1, H, W) metres, 0 = no ground truth
- ``parts`` (1, H, W) 1 on a part (instance id > 0 in the frame's instance pass), 0 elsewhere
  and in frames without an instance pass

A ``kind: frames`` source with ``redegrade: true`` gives every training sample a fresh
``depth_raw`` drawn by the parametric artifact model from the frame's true geometry
(:mod:`synth.online`), seeded by the sample's seed, that is by (seed, step, sample): online
re-degradation, exact on resume. Physically simulated frames keep their rendered measurement.

Mixed-domain training (:class:`MixedDataset`, :class:`MixedBatchSampler`, configured by
:class:`DataConfig`) adds ``domain_id``, a 0-d int64 tensor indexing the dataset's
``domain_names``, and draws every batch and augmentation from seeds of ``(seed, step)`` only::

    ds = MixedDataset(cfg.sources, "train", fill, cfg.augment, cfg.cache)
    sampler = MixedBatchSampler(ds.domains, ds.domain_weights(), 8, seed, start_step=step)
    for batch in build_loader(ds, sampler, cfg.workers, pin_memory=dev.type == "cuda"):
        ...
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import random
from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import torch

from model.completers import fill_depth
from realdata.frames import (
    SPLITS,
    Frame,
    FrameError,
    FrameRecord,
    iter_frames,
    load_frame,
    read_manifest,
    report_broken_frame,
)
from realdata.nyuv2 import DOMAIN as NYU_DOMAIN
from realdata.nyuv2 import NYUv2Config, NYUv2Sample, iter_nyuv2_samples
from realdata.splits import split_scenes

FRAME_EXTRAS = ("instance",)
"""The optional passes a training sample uses (``parts`` from ``instance``)."""


def frame_to_sample(frame: Frame, fill: str = "nearest") -> dict[str, torch.Tensor]:
    """A loaded frame -> the tensors the network and loss use (see module docstring)."""
    return arrays_to_sample(
        frame.rgb, frame.depth_raw, frame.depth_gt, fill, frame.extras.get("instance")
    )


def arrays_to_sample(
    rgb: np.ndarray,
    depth_raw: np.ndarray,
    depth_gt: np.ndarray | None = None,
    fill: str = "nearest",
    instance: np.ndarray | None = None,
) -> dict[str, torch.Tensor]:
    """(H, W, 3) uint8, (H, W) metres, optional (H, W) metres -> a sample dict.

    ``fill`` names the classical completer that makes the network's input depth (``None``:
    no ``fill`` key, for a caller that fills later); ``instance`` the (H, W) integer instance
    ids that make ``parts`` (None: no parts known, all 0).
    """
    raw = np.asarray(depth_raw, np.float32)
    raw = np.where(np.isfinite(raw) & (raw > 0), raw, np.float32(0))  # NaN, inf: holes
    sample = {
        "rgb": torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float() / 255.0,
        "depth_raw": torch.from_numpy(raw)[None],
        "mask": torch.from_numpy((raw > 0).astype(np.float32))[None],
    }
    if fill is not None:
        sample["fill"] = torch.from_numpy(np.asarray(fill_depth(fill, rgb, raw), np.float32))[None]
    if depth_gt is not None:
        sample["depth_gt"] = torch.from_numpy(np.asarray(depth_gt, np.float32))[None]
        parts = np.zeros(raw.shape, np.float32) if instance is None else instance > 0
        sample["parts"] = torch.from_numpy(np.asarray(parts, np.float32))[None]
    return sample


def refill(sample: dict[str, torch.Tensor], fill: str) -> dict[str, torch.Tensor]:
    """``sample`` with ``fill`` (and ``mask``) made anew from its ``depth_raw`` and ``rgb``."""
    rgb = (sample["rgb"].permute(1, 2, 0).numpy() * 255.0).round().astype(np.uint8)
    raw = sample["depth_raw"][0].numpy()
    out = dict(sample)
    out["mask"] = (sample["depth_raw"] > 0).float()
    out["fill"] = torch.from_numpy(np.asarray(fill_depth(fill, rgb, raw), np.float32))[None]
    return out


class FrameDataset(torch.utils.data.Dataset):
    """The frames of one split of a frame-format dataset.

    Args:
        root: dataset root (with ``frames.jsonl``).
        split: ``train``, ``val`` or ``test``; None for all frames.
        cache: keep loaded samples in memory (small datasets, repeated epochs).
        fill: the classical completer making the input fill (``ModelConfig.fill``).
    """

    def __init__(
        self,
        root: str | Path,
        split: str | None = "train",
        cache: bool = True,
        fill: str = "nearest",
    ):
        self.root = Path(root)
        self.cache = cache
        self.fill = fill
        self._cache: dict[int, dict[str, torch.Tensor]] = {}
        self.skipped: list[tuple[str, str]] = []
        if cache:
            # Load everything once: broken frames are reported and left out up front.
            self.records = []
            for frame in iter_frames(self.root, split, on_error=self._skip):
                self._cache[len(self.records)] = frame_to_sample(frame, fill)
                self.records.append(frame.record)
        else:
            self.records = [r for r in read_manifest(self.root) if split in (None, r.split)]
        if not self.records:
            raise ValueError(f"{self.root / 'frames.jsonl'}: no usable frames in split {split!r}")
        # Manifest order is completion order (parallel workers): index by id so that a seed
        # gives the same batches whatever order the frames were written in.
        order = sorted(range(len(self.records)), key=lambda i: self.records[i].id)
        self.records = [self.records[i] for i in order]
        self._cache = {new: self._cache[old] for new, old in enumerate(order) if old in self._cache}

    def _skip(self, rec: FrameRecord, err: Exception) -> None:
        report_broken_frame(rec, err)
        self.skipped.append((rec.id, str(err)))

    def __len__(self) -> int:
        return len(self.records)

    def frame(self, i: int) -> Frame:
        return load_frame(self.root, self.records[i])

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        if i in self._cache:
            return self._cache[i]
        sample = frame_to_sample(self.frame(i), self.fill)
        if self.cache:
            self._cache[i] = sample
        return sample


def hflip(sample: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Mirror a sample left-right (every image alike)."""
    return {k: torch.flip(v, dims=[-1]) for k, v in sample.items()}


def random_crop(
    sample: dict[str, torch.Tensor], crop_hw: tuple[int, int], generator: torch.Generator
) -> dict[str, torch.Tensor]:
    """The same random (height, width) window of every image; (0, 0) or a larger crop = whole."""
    ch, cw = crop_hw
    h, w = sample["rgb"].shape[-2:]
    if ch <= 0 or cw <= 0 or (ch >= h and cw >= w):
        return sample
    ch, cw = min(ch, h), min(cw, w)
    y = int(torch.randint(h - ch + 1, (1,), generator=generator))
    x = int(torch.randint(w - cw + 1, (1,), generator=generator))
    return {k: v[..., y : y + ch, x : x + cw] for k, v in sample.items()}


def collate(samples: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Stack samples of equal size into (B, C, H, W) tensors."""
    return {k: torch.stack([s[k] for s in samples]) for k in samples[0]}


# ============================================================================ mixed domains
#
# A mixed-domain run draws each global step's batch from a generator seeded by
# ``(seed, step)`` only (:class:`MixedBatchSampler`); each drawn sample carries its own seed,
# from which :class:`MixedDataset` augments it. Batches therefore do not depend on how many
# DataLoader workers there are, which worker computes which sample, or where a run resumed.

FRAME_KINDS = ("frames", "nyuv2")
SPLIT_BY = ("manifest", "scene", "object")


@dataclass(frozen=True)
class SourceConfig:
    """One dataset of a mixed-domain run."""

    path: str
    """A frame-format dataset root (``kind: frames``), or a NYU Depth v2 source as
    :func:`realdata.nyuv2.iter_nyuv2_samples` accepts it: the labeled .mat or a sparse-to-dense
    folder of .h5 files (``kind: nyuv2``)."""
    kind: str = "frames"
    """``frames`` (a dataset on disk) or ``nyuv2`` (NYU Depth v2 imported on the fly, held in
    memory; a broken source frame is an error, since the streaming reader cannot skip it)."""
    domain: str = ""
    """Label of this source's frames for sampling weights and per-domain metrics; ``""`` = the
    domain of each frame's record (``nyuv2`` for kind ``nyuv2``). Lets a fused synthetic set
    count as ``real``."""
    weight: float = 1.0
    """Share of training batches drawn from this source, relative to the others (>= 0). Sources
    with the same domain pool their weights and are drawn from uniformly per frame."""
    val_weight: float = 1.0
    """Weight of this source's domain in the validation score (>= 0)."""
    split_by: str = "manifest"
    """``manifest``: each frame's stored split; ``scene``: train/val re-split per scene by a
    hash of (``split_seed``, scene) against ``val_fraction``; ``object``: scenes holding any of
    a seeded set of held-out objects (part family or CAD file name, from
    ``scenes/<scene>/scene.json``) go to val, so no held-out object is seen in training.
    Re-splits leave ``test`` frames in ``test``."""
    val_fraction: float = 0.2
    """Share (0-1) of scenes in val for ``split_by`` ``scene`` (approximately: a hash per scene)
    or ``object`` (held-out objects are added until at least this share is reached)."""
    split_seed: int = 0
    """Seed of the ``scene`` and ``object`` re-splits (>= 0)."""
    nyuv2: NYUv2Config = field(default_factory=NYUv2Config)
    """How a ``kind: nyuv2`` source is imported (scaling to ~1 m, sparsifier, its own split);
    must stay at its default for ``kind: frames``."""
    redegrade: bool = False
    """Online re-degradation (``kind: frames``): every training sample of a rendered frame gets
    a fresh ``depth_raw`` from the parametric artifact model, drawn from the frame's
    ``depth_gt``, normals and instance passes and its ``scene.json`` with the sample's seed
    (from (seed, step, sample): resume stays exact), and its fill is made anew. Frames that
    cannot be re-degraded (physically simulated by the active-stereo path, real captures,
    missing passes) keep their stored measurement; their count is in ``static_frames``.
    Validation frames are always used as stored."""
    redegrade_config: str = ""
    """A YAML file of ``synth.artifacts.parametric.ParametricConfig`` (e.g. from ``synth
    tune``) for ``redegrade``; "" = the parameters the dataset was made with (dataset.json)."""

    def __post_init__(self) -> None:
        if not self.path:
            raise ValueError("SourceConfig.path is empty")
        if self.kind not in FRAME_KINDS:
            raise ValueError(
                f"{self.path}: unknown source kind {self.kind!r}; known: {FRAME_KINDS}"
            )
        if self.split_by not in SPLIT_BY:
            raise ValueError(f"{self.path}: unknown split_by {self.split_by!r}; known: {SPLIT_BY}")
        if self.kind == "nyuv2" and self.split_by == "object":
            raise ValueError(
                f"{self.path}: split_by 'object' needs scene descriptions with objects; "
                "NYU Depth v2 has none (use 'scene' or 'manifest')"
            )
        if self.kind != "nyuv2" and self.nyuv2 != NYUv2Config():
            raise ValueError(f"{self.path}: nyuv2 options are set but kind is {self.kind!r}")
        if self.kind != "frames" and (self.redegrade or self.redegrade_config):
            raise ValueError(
                f"{self.path}: redegrade needs rendered frames (kind 'frames'), not {self.kind!r}"
            )
        if self.redegrade_config and not self.redegrade:
            raise ValueError(f"{self.path}: redegrade_config is set but redegrade is false")
        if not (self.weight >= 0 and self.val_weight >= 0):
            raise ValueError(
                f"{self.path}: weight and val_weight must be >= 0, got {self.weight}, "
                f"{self.val_weight}"
            )
        if not 0.0 <= self.val_fraction <= 1.0:
            raise ValueError(
                f"{self.path}: val_fraction must be in [0, 1], got {self.val_fraction}"
            )
        if self.split_seed < 0:
            raise ValueError(f"{self.path}: split_seed must be >= 0, got {self.split_seed}")


@dataclass(frozen=True)
class AugmentConfig:
    """Random training transforms, applied in this order: scale, crop, flip, colour jitter."""

    crop_hw: tuple[int, int] = (0, 0)
    """Output (height, width) in pixels: a random window after scaling; where the frame is
    smaller, the window reaches past it and the outside is zero (black RGB, no depth, no
    ground truth, mask 0). (0, 0) = whole frames (then all sources must share one size)."""
    hflip: bool = True
    """Mirror left-right with probability 0.5."""
    scale_range: tuple[float, float] = (1.0, 1.0)
    """Random scale s, uniform in [lo, hi]: RGB resized by s (area when shrinking, linear when
    enlarging), depth maps (raw, fill, ground truth) by nearest neighbour so no invalid pixel
    is blended in, and depth divided by s (Eigen et al.; Ma & Karaman), which keeps geometry
    consistent with unchanged intrinsics; the mask is recomputed from the scaled raw depth."""
    color_jitter: float = 0.0
    """Amplitude a in [0, 1) of random brightness, contrast and saturation factors, each
    uniform in [1 - a, 1 + a]; RGB only."""
    focus_part_holes: float = 0.0
    """Probability in [0, 1] that the crop window is centred (within the frame) on a random
    pixel of the parts' holes (``parts`` > 0 and no raw depth) instead of placed uniformly; a
    sample without part holes or without a ``parts`` label always gets a uniform window. Part
    holes are a few percent of a frame's pixels: focused windows put more of them, and more
    distinct ones, in each batch."""

    def __post_init__(self) -> None:
        ch, cw = self.crop_hw
        if min(ch, cw) < 0 or (ch == 0) != (cw == 0):
            raise ValueError(f"crop_hw must be (0, 0) or two positive sizes, got {self.crop_hw}")
        lo, hi = self.scale_range
        if not 0 < lo <= hi:
            raise ValueError(
                f"scale_range must be (lo, hi) with 0 < lo <= hi, got {self.scale_range}"
            )
        if not 0.0 <= self.color_jitter < 1.0:
            raise ValueError(f"color_jitter must be in [0, 1), got {self.color_jitter}")
        if not 0.0 <= self.focus_part_holes <= 1.0:
            raise ValueError(f"focus_part_holes must be in [0, 1], got {self.focus_part_holes}")


@dataclass(frozen=True)
class DataConfig:
    """The data of a mixed-domain run."""

    sources: tuple[SourceConfig, ...] = ()
    """The datasets, each with its domain label and weights."""
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    """Training transforms (validation frames are not augmented)."""
    redegrade: bool = False
    """Online re-degradation (:attr:`SourceConfig.redegrade`) for the datasets given as
    ``--data`` (sources listed in ``sources`` say it themselves)."""
    workers: int = 0
    """DataLoader worker processes; 0 = load in the training process."""
    cache: bool = True
    """Keep loaded samples in memory (frames are then read, and broken ones reported and
    skipped, when the dataset is built)."""

    def __post_init__(self) -> None:
        if self.workers < 0:
            raise ValueError(f"workers must be >= 0, got {self.workers}")


# ----------------------------------------------------------------------------- splits


def read_scene_objects(root: str | Path, scenes: Iterable[str]) -> dict[str, tuple[str, ...]]:
    """The objects of each scene from ``root/scenes/<scene>/scene.json`` (a
    ``SceneSpec.to_dict()``): the part family of each object, or the CAD file's name without
    suffix for ``kind: cad``. A scene without a description or objects (a real capture) has
    none. Raises FrameError naming a description that is not valid JSON."""
    out: dict[str, tuple[str, ...]] = {}
    for scene in scenes:
        path = Path(root) / "scenes" / scene / "scene.json"
        names: list[str] = []
        if path.is_file():
            try:
                desc = json.loads(path.read_text())
                for obj in desc.get("objects", ()):
                    mesh = obj["mesh"]
                    kind = str(mesh["kind"])
                    names.append(Path(str(mesh.get("path", ""))).stem if kind == "cad" else kind)
            except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as err:
                raise FrameError(path, f"not a scene description with objects: {err!r}") from err
        out[scene] = tuple(sorted(set(names)))
    return out


# ----------------------------------------------------------------------------- augmentation


def augment_sample(
    sample: dict[str, torch.Tensor], cfg: AugmentConfig, rng: np.random.Generator
) -> dict[str, torch.Tensor]:
    """A randomly transformed copy of a sample (see :class:`AugmentConfig`); the input is not
    modified, ``domain_id`` and other extra keys are dropped; ``parts`` is moved like the depth
    maps but not divided by the scale. The scale, flip and jitter factors
    are drawn first whatever ``cfg`` enables, then the crop offset (then, with
    ``focus_part_holes``, the choice to focus and the pixel), so the result depends only
    on the sample, ``cfg`` and the generator's state.

    >>> out = augment_sample(sample, AugmentConfig(crop_hw=(64, 96)), np.random.default_rng(0))
    >>> out["depth_gt"].shape  # (1, 64, 96), metres
    """
    s = float(rng.uniform(*cfg.scale_range))
    flip = bool(rng.random() < 0.5)
    jitter = rng.uniform(1.0 - cfg.color_jitter, 1.0 + cfg.color_jitter, size=3)
    rgb = sample["rgb"].numpy().transpose(1, 2, 0)  # (H, W, 3) view, never written to
    depths = {k: sample[k].numpy()[0] for k in ("depth_raw", "fill", "depth_gt") if k in sample}
    labels = {k: sample[k].numpy()[0] for k in ("parts",) if k in sample}
    h, w = rgb.shape[:2]
    if s != 1.0:
        size = (max(1, round(w * s)), max(1, round(h * s)))
        rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
        inv = np.float32(s)
        depths = {
            k: cv2.resize(d, size, interpolation=cv2.INTER_NEAREST_EXACT) / inv
            for k, d in depths.items()
        }
        labels = {
            k: cv2.resize(d, size, interpolation=cv2.INTER_NEAREST_EXACT) for k, d in labels.items()
        }
        h, w = size[1], size[0]
    ch, cw = cfg.crop_hw
    if ch > 0:
        # A window of the crop size at a random offset; negative offsets (frame smaller than
        # the crop) place the frame inside a zero border.
        y = int(rng.integers(min(0, h - ch), max(0, h - ch) + 1))
        x = int(rng.integers(min(0, w - cw), max(0, w - cw) + 1))
        if cfg.focus_part_holes > 0 and rng.random() < cfg.focus_part_holes and labels:
            ys, xs = np.nonzero((labels["parts"] > 0) & (depths["depth_raw"] <= 0))
            if len(ys):
                k = int(rng.integers(len(ys)))
                y = int(np.clip(ys[k] - ch // 2, min(0, h - ch), max(0, h - ch)))
                x = int(np.clip(xs[k] - cw // 2, min(0, w - cw), max(0, w - cw)))
        rgb = _window(rgb, y, x, ch, cw)
        depths = {k: _window(d, y, x, ch, cw) for k, d in depths.items()}
        labels = {k: _window(d, y, x, ch, cw) for k, d in labels.items()}
    if cfg.hflip and flip:
        rgb = rgb[:, ::-1]
        depths = {k: d[:, ::-1] for k, d in depths.items()}
        labels = {k: d[:, ::-1] for k, d in labels.items()}
    depths.update(labels)
    if cfg.color_jitter > 0:
        rgb = _jitter(np.asarray(rgb, np.float32), *jitter)
    # np.array copies, so nothing returned shares memory with the (cached) input.
    out = {"rgb": torch.from_numpy(np.array(rgb.transpose(2, 0, 1), np.float32, order="C"))}
    for k, d in depths.items():
        out[k] = torch.from_numpy(np.array(d, np.float32, order="C"))[None]
    out["mask"] = (out["depth_raw"] > 0).float()
    return {k: out[k] for k in sample if k in out}


def _window(img: np.ndarray, y: int, x: int, ch: int, cw: int) -> np.ndarray:
    """The (ch, cw) window of ``img`` at (y, x), zero outside ``img``."""
    h, w = img.shape[:2]
    if 0 <= y and 0 <= x and y + ch <= h and x + cw <= w:
        return img[y : y + ch, x : x + cw]
    out = np.zeros((ch, cw, *img.shape[2:]), img.dtype)
    y0, x0, y1, x1 = max(y, 0), max(x, 0), min(y + ch, h), min(x + cw, w)
    out[y0 - y : y1 - y, x0 - x : x1 - x] = img[y0:y1, x0:x1]
    return out


def _jitter(rgb: np.ndarray, brightness: float, contrast: float, saturation: float) -> np.ndarray:
    """(H, W, 3) float in [0, 1] -> the same with brightness, contrast, saturation scaled."""
    luma = np.array([0.299, 0.587, 0.114], np.float32)
    rgb = rgb * np.float32(brightness)
    mean = np.float32((rgb @ luma).mean())
    rgb = (rgb - mean) * np.float32(contrast) + mean
    gray = (rgb @ luma)[..., None]
    rgb = (rgb - gray) * np.float32(saturation) + gray
    return np.clip(rgb, 0.0, 1.0)


# ----------------------------------------------------------------------------- dataset


@dataclass(frozen=True)
class _Entry:
    """One frame of a :class:`MixedDataset`: where it comes from and how to load it."""

    source: int
    id: str
    scene: str
    domain: str
    root: Path
    record: FrameRecord | None = None
    arrays: NYUv2Sample | None = None


class NoFramesError(ValueError):
    """A split with no usable frame; ``skipped``: ``(frame id, why)`` of the frames refused."""

    def __init__(self, message: str, skipped: list[tuple[str, str]]):
        super().__init__(message)
        self.skipped = list(skipped)


class MixedDataset(torch.utils.data.Dataset):
    """The frames of one split of several sources, each labelled with its domain.

    Frames are ordered by source (in the given order), then by frame id. Keys: an ``int``
    gives the un-augmented frame; ``(index, sample_seed)`` (what :class:`MixedBatchSampler`
    yields) gives it augmented from ``np.random.default_rng(sample_seed)`` alone, so the result
    does not depend on which process computes it. A sample is the dict of
    :func:`arrays_to_sample` plus ``domain_id``, a 0-d int64 tensor indexing ``domain_names``.

    Args:
        sources: the datasets (:class:`SourceConfig`).
        split: ``train``, ``val`` or ``test`` (after each source's ``split_by``); None = all.
        fill: the classical completer making the input fill (``ModelConfig.fill``).
        augment: transforms for ``(index, seed)`` keys; None = none (the seed is unused).
        cache: keep samples in memory; frames of ``kind: frames`` sources are then loaded here,
            and broken ones reported and skipped (listed in ``skipped``). Without it they are
            loaded on access and a broken one raises its FrameError. ``kind: nyuv2`` frames
            are always held in memory, as arrays (imported once, here).

    Attributes:
        domains: the domain of each index.
        domain_names: the sorted distinct domains; ``domain_id`` indexes this list.
        ids, source_index: frame id and source position of each index.
    """

    def __init__(
        self,
        sources: Sequence[SourceConfig],
        split: str | None = "train",
        fill: str = "nearest",
        augment: AugmentConfig | None = None,
        cache: bool = True,
    ):
        if not sources:
            raise ValueError("MixedDataset needs at least one source")
        if split is not None and split not in SPLITS:
            raise ValueError(f"split {split!r} is not one of {SPLITS} (or None)")
        self.sources = tuple(sources)
        self.split = split
        self.fill = fill
        self.augment = augment
        self.cache = cache
        self.skipped: list[tuple[str, str]] = []
        self._entries: list[_Entry] = []
        self._cache: dict[int, dict[str, torch.Tensor]] = {}
        # Online re-degradation: per source its parametric config, per frame its geometry
        # (None: kept as stored), computed on first use.
        self._degrade_cfg: dict[int, object] = {}
        self._geometry: dict[int, object] = {}
        self._scales: list[tuple[int, float | None]] = []  # (width px, fx px) per loaded frame
        self._specs: dict[tuple[int, str], object] = {}
        for si, src in enumerate(self.sources):
            if src.kind == "frames":
                self._add_frames(si, src)
            else:
                self._add_nyuv2(si, src)
        if not self._entries:
            names = ", ".join(s.path for s in self.sources)
            why = f" ({len(self.skipped)} skipped: {self.skipped[0][1]})" if self.skipped else ""
            raise NoFramesError(
                f"no usable frames in split {split!r} of the sources {names}{why}", self.skipped
            )
        self.domains = [e.domain for e in self._entries]
        self.domain_names = sorted(set(self.domains))
        self.ids = [e.id for e in self._entries]
        self.source_index = [e.source for e in self._entries]
        self._domain_id = {d: i for i, d in enumerate(self.domain_names)}

    def _splits(self, src: SourceConfig, items: list[tuple[str, str]], root: Path) -> list[str]:
        """The split of each ``(scene, stored split)`` after ``src.split_by``; test stays test."""
        if src.split_by == "manifest":
            return [sp for _, sp in items]
        movable = sorted({sc for sc, sp in items if sp != "test"})
        keys: Mapping[str, Collection[str]] | list[str] = movable
        if src.split_by == "object":
            keys = read_scene_objects(root, movable)
            if movable and not any(keys.values()):
                raise ValueError(
                    f"{root}: split_by 'object' but no scenes/<scene>/scene.json lists objects"
                )
        new = split_scenes(keys, src.split_by, src.split_seed, src.val_fraction)
        return [sp if sp == "test" else new[sc] for sc, sp in items]

    def _extras(self, rec: FrameRecord, src: SourceConfig) -> tuple[str, ...]:
        wanted = FRAME_EXTRAS + (("normals",) if src.redegrade else ())
        return tuple(k for k in wanted if k in rec.paths)

    def _add_frames(self, si: int, src: SourceConfig) -> None:
        root = Path(src.path)
        if src.redegrade:
            from synth.online import parametric_config

            self._degrade_cfg[si] = parametric_config(root, src.redegrade_config)
        records = read_manifest(root)
        splits = self._splits(src, [(r.scene, r.split) for r in records], root)
        chosen = sorted(
            (r for r, sp in zip(records, splits, strict=True) if self._keep(sp)),
            key=lambda r: r.id,
        )
        for rec in chosen:
            entry = _Entry(si, rec.id, rec.scene, src.domain or rec.domain, root, record=rec)
            if self.cache:
                try:
                    frame = load_frame(root, rec, self._extras(rec, src))
                    if not (frame.depth_gt > 0).any():
                        raise FrameError(
                            root / rec.paths["depth_gt"], "no valid ground truth pixel"
                        )
                except FrameError as err:
                    report_broken_frame(rec, err)
                    self.skipped.append((rec.id, str(err)))
                    continue
                self._cache[len(self._entries)] = frame_to_sample(frame, self.fill)
                fx = frame.camera.intrinsics.fx if frame.camera is not None else None
                self._scales.append((int(frame.rgb.shape[1]), fx))
                if src.redegrade:
                    self._geometry[len(self._entries)] = self._frame_geometry(si, frame)
            self._entries.append(entry)

    def _add_nyuv2(self, si: int, src: SourceConfig) -> None:
        samples = list(iter_nyuv2_samples(src.path, src.nyuv2))
        splits = self._splits(src, [(s.scene, s.split) for s in samples], Path(src.path))
        kept = [s for s, sp in zip(samples, splits, strict=True) if self._keep(sp)]
        for s in sorted(kept, key=lambda s: s.id):
            entry = _Entry(si, s.id, s.scene, src.domain or NYU_DOMAIN, Path(src.path), arrays=s)
            if self.cache:
                self._cache[len(self._entries)] = arrays_to_sample(
                    s.rgb, s.depth_raw, s.depth_gt, self.fill
                )
                entry = dataclasses.replace(entry, arrays=None)
            self._entries.append(entry)

    def pixel_scale(self) -> dict:
        """The pixel scale of the loaded frames: ``{"width": median width px, "fx": median
        focal length px}`` (None where unknown: nothing loaded, or uncached, or no cameras).
        Inference resizes other cameras' frames to it (:class:`model.inference.NetworkCompleter`).
        """
        widths = [w for w, _ in self._scales]
        fxs = [f for _, f in self._scales if f]
        return {
            "width": int(np.median(widths)) if widths else None,
            "fx": float(np.median(fxs)) if fxs else None,
        }

    def _keep(self, split: str) -> bool:
        return self.split is None or split == self.split

    def __len__(self) -> int:
        return len(self._entries)

    def base_sample(self, i: int) -> dict[str, torch.Tensor]:
        """Frame ``i`` as :func:`arrays_to_sample` makes it (shared with the cache: do not
        modify it in place)."""
        if not 0 <= i < len(self._entries):
            raise IndexError(f"index {i} out of range for {len(self._entries)} frames")
        if i in self._cache:
            return self._cache[i]
        e = self._entries[i]
        if e.arrays is not None:
            sample = arrays_to_sample(
                e.arrays.rgb, e.arrays.depth_raw, e.arrays.depth_gt, self.fill
            )
        else:
            assert e.record is not None
            src = self.sources[e.source]
            frame = load_frame(e.root, e.record, self._extras(e.record, src))
            sample = frame_to_sample(frame, self.fill)
            if src.redegrade and i not in self._geometry:
                self._geometry[i] = self._frame_geometry(e.source, frame)
        if self.cache:
            self._cache[i] = sample
        return sample

    def _frame_geometry(self, si: int, frame: Frame):
        from synth.online import frame_geometry, read_scene_spec

        key = (si, frame.record.scene)
        if key not in self._specs:
            self._specs[key] = read_scene_spec(self.sources[si].path, frame.record.scene)
        return frame_geometry(frame, self._specs[key])

    def redegradable(self, i: int) -> bool:
        """Whether training samples of frame ``i`` get a fresh ``depth_raw`` (see
        :attr:`SourceConfig.redegrade`); loads the frame if it is not loaded yet."""
        if not self.sources[self._entries[i].source].redegrade:
            return False
        if i not in self._geometry:
            self.base_sample(i)
            if i not in self._geometry:  # cached by an earlier base_sample without geometry
                e = self._entries[i]
                assert e.record is not None
                frame = load_frame(e.root, e.record, self._extras(e.record, self.sources[e.source]))
                self._geometry[i] = self._frame_geometry(e.source, frame)
        return self._geometry[i] is not None

    @property
    def static_frames(self) -> int:
        """Frames of ``redegrade`` sources that keep their stored measurement (loaded ones)."""
        return sum(1 for g in self._geometry.values() if g is None)

    def _redegraded(self, i: int, sample: dict, seed: int) -> dict[str, torch.Tensor]:
        """``sample`` with a fresh ``depth_raw`` and ``mask`` (no ``fill``) drawn from frame
        ``i``'s geometry by the generator ``SeedSequence([seed, 1])``."""
        from synth.online import redegrade

        e = self._entries[i]
        rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
        raw = redegrade(self._geometry[i], self._degrade_cfg[e.source], rng)
        out = {k: v for k, v in sample.items() if k != "fill"}
        out["depth_raw"] = torch.from_numpy(raw)[None]
        out["mask"] = (out["depth_raw"] > 0).float()
        return out

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, torch.Tensor]:
        if isinstance(key, tuple):
            i, seed = int(key[0]), int(key[1])
            sample = self.base_sample(i)
            fresh = self.redegradable(i)
            if fresh:
                sample = self._redegraded(i, sample, seed)
            if self.augment is not None:
                sample = augment_sample(sample, self.augment, np.random.default_rng(seed))
            if fresh:
                sample = refill(sample, self.fill)
        else:
            i = int(key)
            sample = self.base_sample(i)
        out = dict(sample)
        out["domain_id"] = torch.tensor(self._domain_id[self.domains[i]], dtype=torch.int64)
        return out

    def domain_weights(self, which: str = "weight") -> dict[str, float]:
        """Domain -> the summed ``weight`` (or ``val_weight``) of the sources with frames in
        it, for :class:`MixedBatchSampler`; a source spanning several domains (``domain: ""``
        over mixed records) shares its weight among them by frame count."""
        if which not in ("weight", "val_weight"):
            raise ValueError(f"which must be 'weight' or 'val_weight', got {which!r}")
        counts: dict[int, dict[str, int]] = {}
        for e in self._entries:
            per = counts.setdefault(e.source, {})
            per[e.domain] = per.get(e.domain, 0) + 1
        out: dict[str, float] = {}
        for si, per in counts.items():
            w = getattr(self.sources[si], which)
            total = sum(per.values())
            for d, n in per.items():
                out[d] = out.get(d, 0.0) + w * (n / total)
        return dict(sorted(out.items()))


# ----------------------------------------------------------------------------- batches


class MixedBatchSampler(torch.utils.data.Sampler[list[tuple[int, int]]]):
    """Batches of ``(index, sample_seed)`` drawn per global step (a DataLoader ``batch_sampler``).

    The global batch of step ``s`` comes from ``np.random.default_rng([seed, s])`` only: for
    each of ``batch_size`` samples a domain with probability proportional to ``weights``, then
    a uniform index among that domain's frames, then a seed for its augmentation. Rank ``r``
    of ``world_size`` yields the contiguous slice ``[r * b, (r + 1) * b)`` of it, ``b =
    batch_size // world_size``. So a run resumed at ``start_step`` sees exactly the batches
    of an uninterrupted one, on any number of ranks whose slices make up the same batch.

    Args:
        domains: the domain of each dataset index (``MixedDataset.domains``).
        weights: domain -> sampling weight (>= 0, not all 0); domains missing here are never
            drawn. A weighted domain with no frames is a ValueError naming it.
        batch_size: samples per global step, over all ranks.
        seed: run seed (>= 0).
        start_step: first global step yielded.
        steps: number of steps yielded (``start_step`` to ``start_step + steps - 1``), which
            is ``len()``; None = endless.
        rank, world_size: this process's place among the data-parallel ranks.
    """

    def __init__(
        self,
        domains: Sequence[str],
        weights: Mapping[str, float],
        batch_size: int,
        seed: int,
        start_step: int = 0,
        steps: int | None = None,
        rank: int = 0,
        world_size: int = 1,
    ):
        if batch_size <= 0:
            raise ValueError(f"batch_size must be > 0, got {batch_size}")
        if world_size <= 0 or not 0 <= rank < world_size:
            raise ValueError(f"rank {rank} is not in [0, world_size={world_size})")
        if batch_size % world_size:
            raise ValueError(f"batch_size {batch_size} is not divisible by world_size {world_size}")
        if seed < 0 or start_step < 0 or (steps is not None and steps < 0):
            raise ValueError(
                f"seed, start_step and steps must be >= 0, got {seed}, {start_step}, {steps}"
            )
        by_domain: dict[str, list[int]] = {}
        for i, d in enumerate(domains):
            by_domain.setdefault(d, []).append(i)
        missing = sorted(d for d in weights if d not in by_domain)
        if missing:
            raise ValueError(
                f"weights name domain {missing[0]!r}, which has no frames "
                f"(domains with frames: {sorted(by_domain)})"
            )
        bad = {d: w for d, w in weights.items() if not (np.isfinite(w) and w >= 0)}
        if bad:
            raise ValueError(f"weights must be finite and >= 0, got {bad}")
        names = sorted(d for d, w in weights.items() if w > 0)
        if not names:
            raise ValueError(f"no domain has a positive weight: {dict(weights)}")
        total = sum(weights[d] for d in names)
        self.domain_names = names
        self.probs = np.array([weights[d] / total for d in names])
        self._indices = [np.array(by_domain[d], np.int64) for d in names]
        self._counts = np.array([len(ix) for ix in self._indices], np.int64)
        self.batch_size = batch_size
        self.seed = seed
        self.start_step = start_step
        self.steps = steps
        self.rank = rank
        self.world_size = world_size

    def global_batch(self, step: int) -> list[tuple[int, int]]:
        """All ``batch_size`` ``(index, sample_seed)`` of global step ``step``, every rank's."""
        rng = np.random.default_rng([self.seed, step])
        which = rng.choice(len(self.domain_names), size=self.batch_size, p=self.probs)
        pos = rng.integers(0, self._counts[which])
        seeds = rng.integers(0, 2**63 - 1, size=self.batch_size, dtype=np.int64)
        return [
            (int(self._indices[d][p]), int(sd)) for d, p, sd in zip(which, pos, seeds, strict=True)
        ]

    def batch(self, step: int) -> list[tuple[int, int]]:
        """This rank's share of global step ``step``."""
        b = self.batch_size // self.world_size
        return self.global_batch(step)[self.rank * b : (self.rank + 1) * b]

    def __iter__(self) -> Iterator[list[tuple[int, int]]]:
        stop = None if self.steps is None else self.start_step + self.steps
        steps = itertools.count(self.start_step) if stop is None else range(self.start_step, stop)
        for step in steps:
            yield self.batch(step)

    def __len__(self) -> int:
        if self.steps is None:
            raise TypeError("an endless MixedBatchSampler (steps=None) has no length")
        return self.steps


def seed_worker(worker_id: int) -> None:
    """DataLoader ``worker_init_fn``: seed numpy's and Python's global generators from the
    worker's torch seed, for third-party code that uses them (this module does not)."""
    seed = torch.initial_seed() % 2**32
    np.random.seed(seed)  # noqa: NPY002 - the legacy global is what third-party code reads
    random.seed(seed)


def build_loader(
    dataset: torch.utils.data.Dataset,
    sampler: Iterable[list],
    workers: int = 0,
    pin_memory: bool = False,
    seed: int = 0,
) -> torch.utils.data.DataLoader:
    """A DataLoader of ``collate``d batches from a batch sampler (:class:`MixedBatchSampler`).

    ``workers`` > 0 keeps the worker processes alive between epochs. ``pin_memory`` only helps
    copies to a GPU: pass ``device.type == "cuda"``. ``seed`` seeds the loader's own generator
    (its worker seeds), so iterating the loader leaves torch's global generator untouched.
    """
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    return torch.utils.data.DataLoader(
        dataset,
        batch_sampler=sampler,
        num_workers=workers,
        collate_fn=collate,
        worker_init_fn=seed_worker if workers > 0 else None,
        persistent_workers=workers > 0,
        pin_memory=pin_memory,
        generator=torch.Generator().manual_seed(seed),
    )
