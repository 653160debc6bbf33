"""The mixed-domain dataset: every source's frames of one split, loaded, filled, re-degraded
online and augmented by the sample's seed."""

from __future__ import annotations

import bisect
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from model.data.augment import augment_sample
from model.data.config import AugmentConfig, SourceConfig
from model.data.samples import FRAME_EXTRAS, frame_to_sample, refill
from realdata.frames import (
    SPLITS,
    Frame,
    FrameError,
    FrameRecord,
    load_frame,
    read_manifest,
    report_broken_frame,
    scene_objects,
)
from realdata.hole_transfer import moved_holes
from realdata.splits import split_scenes


@dataclass(frozen=True)
class _Entry:
    """One frame of a :class:`MixedDataset`: where it comes from and how to load it."""

    source: int
    id: str
    scene: str
    domain: str
    root: Path
    record: FrameRecord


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
            loaded on access and a broken one raises its FrameError. A ``kind: nyuv2`` source
            must be imported into the frame format first (:func:`import_nyuv2_sources`, which
            the trainer calls): this dataset reads frame-format datasets only.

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
        self._by_source: dict[int, list[int]] | None = None  # source -> its frame indices
        for si, src in enumerate(self.sources):
            if src.kind != "frames":
                raise ValueError(
                    f"{src.path}: a {src.kind!r} source must be imported into the frame format "
                    "first (model.data.import_nyuv2_sources; model train does it)"
                )
            self._add_frames(si, src)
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

    def _splits(self, src: SourceConfig, records: list[FrameRecord], root: Path) -> list[str]:
        """The split of each record after ``src.split_by``; test stays test."""
        if src.split_by == "manifest":
            return [r.split for r in records]
        movable = [r for r in records if r.split != "test"]
        keys: Mapping[str, Collection[str]] | list[str] = sorted({r.scene for r in movable})
        if src.split_by == "object":
            keys = scene_objects(root, movable)
            if movable and not any(keys.values()):
                raise ValueError(
                    f"{root}: split_by 'object' but no frame lists its scene's objects "
                    "(frames.jsonl labels, or scenes/<scene>/scene.json)"
                )
        new = split_scenes(keys, src.split_by, src.split_seed, src.val_fraction)
        return [r.split if r.split == "test" else new[r.scene] for r in records]

    def _extras(self, rec: FrameRecord, src: SourceConfig) -> tuple[str, ...]:
        wanted = FRAME_EXTRAS + (("normals",) if src.redegrade else ())
        return tuple(k for k in wanted if k in rec.paths)

    def _add_frames(self, si: int, src: SourceConfig) -> None:
        root = Path(src.path)
        if src.redegrade:
            from synth.online import parametric_config

            self._degrade_cfg[si] = parametric_config(root, src.redegrade_config)
        records = read_manifest(root)
        splits = self._splits(src, records, root)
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
        """Frame ``i`` as :func:`frame_to_sample` makes it (shared with the cache: do not
        modify it in place)."""
        if not 0 <= i < len(self._entries):
            raise IndexError(f"index {i} out of range for {len(self._entries)} frames")
        if i in self._cache:
            return self._cache[i]
        e = self._entries[i]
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

    def _transferred_holes(self, i: int, sample: dict, rng: np.random.Generator) -> dict:
        """``sample`` with the holes of another frame of its source laid over its own (see
        :attr:`AugmentConfig.transfer_holes`), without ``fill``; a source of one frame lends
        it its own holes, moved (one real frame of a camera still trains by hole transfer);
        with :attr:`AugmentConfig.transfer_in_place`, some are only mirrored."""
        si = self._entries[i].source
        if self._by_source is None:  # entries never change after construction
            self._by_source = {}
            for k, e in enumerate(self._entries):
                self._by_source.setdefault(e.source, []).append(k)
        same = self._by_source[si]
        if len(same) < 2:
            j = i
        else:
            r = int(rng.integers(len(same) - 1))  # any frame of the source but i
            j = same[r if r < bisect.bisect_left(same, i) else r + 1]
        holes = (self.base_sample(j)["depth_raw"][0] <= 0).numpy()
        h, w = sample["depth_raw"].shape[1:]
        if holes.shape != (h, w):
            holes = cv2.resize(holes.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
        in_place = self.augment.transfer_in_place if self.augment is not None else 0.0
        holes = moved_holes(holes, rng, shift=not (in_place > 0 and rng.random() < in_place))
        keep = torch.from_numpy(np.ascontiguousarray(~holes.astype(bool)))[None]
        out = {k: v for k, v in sample.items() if k != "fill"}
        out["depth_raw"] = sample["depth_raw"] * keep
        out["mask"] = (out["depth_raw"] > 0).float()
        return out

    def _transfer_share(self, i: int) -> float:
        """Frame ``i``'s probability of transferred holes: its source's ``transfer_holes``, else
        the augmentation's (0 without augmentation)."""
        own = self.sources[self._entries[i].source].transfer_holes
        if own is not None:
            return own
        return self.augment.transfer_holes if self.augment is not None else 0.0

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, torch.Tensor]:
        if isinstance(key, tuple):
            i, seed = int(key[0]), int(key[1])
            sample = self.base_sample(i)
            fresh = self.redegradable(i)
            if fresh:
                sample = self._redegraded(i, sample, seed)
            share = self._transfer_share(i)
            if share > 0:
                rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
                if rng.random() < share:
                    sample = self._transferred_holes(i, sample, rng)
                    fresh = True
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
