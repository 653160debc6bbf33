"""Augmentation of one sample in numpy: flip, crop, colour jitter (all drawn from one rng)."""

from __future__ import annotations

import cv2
import numpy as np
import torch

from model.data.config import AugmentConfig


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
    # (H, W) each; a fill of K > 1 channels (a pair of fills) as (H, W, K)
    depths = {k: _hw(sample[k].numpy()) for k in ("depth_raw", "fill", "depth_gt") if k in sample}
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
        d = d[None] if d.ndim == 2 else d.transpose(2, 0, 1)
        out[k] = torch.from_numpy(np.array(d, np.float32, order="C"))
    out["mask"] = (out["depth_raw"] > 0).float()
    return {k: out[k] for k in sample if k in out}


def _hw(a: np.ndarray) -> np.ndarray:
    """(1, H, W) -> (H, W) (a view); (K, H, W) -> (H, W, K) (a copy, as OpenCV takes it)."""
    return a[0] if a.shape[0] == 1 else np.ascontiguousarray(a.transpose(1, 2, 0))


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
