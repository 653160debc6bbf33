"""Frames as torch samples (the dict of :mod:`model.data`), the frame-format dataset of one
folder, and the flip, crop and collate of samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from model.completers import fill_stack
from realdata.frames import (
    Frame,
    FrameRecord,
    iter_frames,
    load_frame,
    read_manifest,
    report_broken_frame,
)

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
    fill_threads: int = 1,
) -> dict[str, torch.Tensor]:
    """(H, W, 3) uint8, (H, W) metres, optional (H, W) metres -> a sample dict.

    ``fill`` names the classical completer that makes the network's input depth (``None``:
    no ``fill`` key, for a caller that fills later); ``instance`` the (H, W) integer instance
    ids that make ``parts`` (None: no parts known, all 0); ``fill_threads``: threads making
    a choice's fills (:func:`~model.completers.fill_stack`; the same fills).
    """
    raw = np.asarray(depth_raw, np.float32)
    raw = np.where(np.isfinite(raw) & (raw > 0), raw, np.float32(0))  # NaN, inf: holes
    sample = {
        "rgb": torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float() / 255.0,
        "depth_raw": torch.from_numpy(raw)[None],
        "mask": torch.from_numpy((raw > 0).astype(np.float32))[None],
    }
    if fill is not None:
        sample["fill"] = torch.from_numpy(fill_stack(fill, rgb, raw, fill_threads))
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
    out["fill"] = torch.from_numpy(fill_stack(fill, rgb, raw))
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
