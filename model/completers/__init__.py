"""Depth completers behind one call: ``complete(rgb, depth_raw, camera) -> depth``.

The network and every classical baseline are used alike by evaluation. Arrays: ``rgb``
(H, W, 3) uint8, ``depth_raw`` (H, W) float32 metres with 0 = invalid, result (H, W) float32
metres, never negative, never NaN, all zeros when no pixel is valid.

Classical completers (each a plain function and a class with ``name`` and ``complete``):

- ``input``: the raw depth as it is; ``nearest``: nearest valid pixel (:func:`nearest_fill`);
- ``telea``: OpenCV Telea inpainting in uint16 millimetres (:func:`telea_fill`);
- ``ip_basic``: IP-Basic ``fill_in_fast`` of Ku et al. 2018 (:func:`ip_basic_fill`);
- ``colorization``: Levin et al. colorization fill of the NYU Depth v2 toolbox
  (:func:`colorization_fill`); ``colorization_half``: the same solved at half resolution
  and resized back, a faster fill for networks (not a baseline);
- ``joint_bilateral``: RGB-guided cross bilateral average, coarse to fine
  (:func:`joint_bilateral_fill`).

Choose one by name with :func:`get_completer`; :func:`fill_depth` is the call the training
data pipeline uses to make the network's input fill. One module per method
(:mod:`~model.completers.simple`: input, nearest, Telea; ``ip_basic``, ``colorization``,
``joint_bilateral``); :mod:`~model.completers.base` holds the interface and input checks.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from model.completers.base import Completer, as_depth, as_rgb
from model.completers.colorization import (
    ColorizationFill,
    HalfScaleColorizationFill,
    colorization_fill,
)
from model.completers.ip_basic import IPBasicFill, ip_basic_fill
from model.completers.joint_bilateral import JointBilateralFill, joint_bilateral_fill
from model.completers.simple import NearestFill, RawInput, TeleaFill, nearest_fill, telea_fill
from realdata.registry import Registry

__all__ = [
    "COMPLETERS",
    "FILLS",
    "MAX_CHOICE",
    "ColorizationFill",
    "Completer",
    "HalfScaleColorizationFill",
    "IPBasicFill",
    "JointBilateralFill",
    "NearestFill",
    "RawInput",
    "TeleaFill",
    "as_depth",
    "colorization_fill",
    "check_fill",
    "fill_channels",
    "fill_depth",
    "fill_stack",
    "get_completer",
    "ip_basic_fill",
    "joint_bilateral_fill",
    "nearest_fill",
    "telea_fill",
]

COMPLETERS: Registry[type] = Registry(
    "completer",
    {
        c.name: c
        for c in (
            RawInput,
            NearestFill,
            TeleaFill,
            IPBasicFill,
            ColorizationFill,
            HalfScaleColorizationFill,
            JointBilateralFill,
        )
    },
)


def get_completer(name: str, **params) -> Completer:
    """The completer registered as ``name``, built with ``params`` (its constructor keywords)."""
    return COMPLETERS.lookup(name)(**params)


FILLS = (
    "none",
    "nearest",
    "telea",
    "ip_basic",
    "colorization",
    "colorization_half",
    "joint_bilateral",
)
"""Names :func:`fill_depth` accepts: ``none`` (holes stay 0) and the filling completers; two or
more filling completers joined by ``+`` (e.g. ``nearest+joint_bilateral``) are their mean, two to
:data:`MAX_CHOICE` joined by ``|`` a choice for a network to make per pixel (a pair ``a|b``,
three ``a|b|c``; :func:`fill_stack`)."""

MAX_CHOICE = 4
"""Most completers in an ``a|b|...`` choice of fills."""


def check_fill(name: str) -> tuple[str, ...]:
    """The completers a fill name stands for (one, the parts of an ``a+b`` mean, or those of an
    ``a|b|...`` choice); a clear ``ValueError`` for an unknown part, ``none`` in a mean or
    choice, a part given twice, ``+`` and ``|`` mixed, or a choice of more than
    :data:`MAX_CHOICE`."""
    choice = "|" in name
    parts = tuple(name.split("|" if choice else "+"))
    bad = [p for p in parts if p not in FILLS]
    if bad:
        raise ValueError(
            f"unknown fill {name!r} ({', '.join(map(repr, bad))}); known: {', '.join(FILLS)}, "
            "filling ones joined by '+' (their mean), "
            f"or 2 to {MAX_CHOICE} joined by '|' (a choice)"
        )
    if len(parts) > 1 and ("none" in parts or len(set(parts)) != len(parts)):
        raise ValueError(f"fill {name!r}: a mean or choice needs distinct filling completers")
    if choice and len(parts) > MAX_CHOICE:
        raise ValueError(
            f"fill {name!r}: a choice ('|') has 2 to {MAX_CHOICE} completers, got {len(parts)}"
        )
    return parts


def fill_channels(name: str) -> int:
    """Channels of :func:`fill_stack` for ``name``: K for a choice of K fills (``a|b``: 2,
    ``a|b|c``: 3), else 1."""
    return len(check_fill(name)) if "|" in name else 1


def fill_depth(name: str, rgb: np.ndarray, depth_raw: np.ndarray) -> np.ndarray:
    """The network's input fill: (H, W, 3) uint8, (H, W) float m -> (H, W) float32 m.

    ``name`` is one of :data:`FILLS`, each completer with its default parameters, or filling
    completers joined by ``+``: the pixelwise mean of their fills (``nearest+joint_bilateral``:
    nearest keeps depth edges, joint bilateral smooths along the colour; on real frames their
    mean beats either on some sensors); a choice ``a|b`` (``a|b|c``) gives the mean too (what
    a network that chooses between them starts from). ``"none"`` returns a copy of
    ``depth_raw`` (invalid pixels as 0). Only the holes are filled: measured pixels keep their
    measured depth even where the completer changes them (IP-Basic's dilations and blurs do),
    so the network corrects the measurement, not a blurred copy.
    """
    parts = check_fill(name)
    depth = as_depth(depth_raw, "depth_raw")
    as_rgb(rgb, depth.shape)
    if name == "none":
        return depth
    out = get_completer(parts[0]).complete(rgb, depth, None)  # type: ignore[arg-type]
    for p in parts[1:]:
        out = out + get_completer(p).complete(rgb, depth, None)  # type: ignore[arg-type]
    if len(parts) > 1:
        out = out / len(parts)
    out = out.astype(np.float32, copy=False)
    measured = depth > 0
    out[measured] = depth[measured]
    return out


def fill_stack(name: str, rgb: np.ndarray, depth_raw: np.ndarray, threads: int = 1) -> np.ndarray:
    """The fill as the network takes it: (K, H, W) float32 metres, K = :func:`fill_channels`:
    ``fill_depth(name)`` as one channel, or for a choice ``a|b|...`` the fill of each, in
    order (measured pixels kept in all).

    ``threads`` > 1 makes a choice's fills side by side in up to that many threads: the same
    arrays (each fill is made as alone). The colorization's sparse factorization releases the
    GIL, so the other fills run beside it (the joint bilateral does not: two of it in threads
    take twice one). 1 (default): one after another, for callers that are one of several
    processes (data loader workers).
    """
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    if fill_channels(name) == 1:
        return fill_depth(name, rgb, depth_raw)[None]
    parts = check_fill(name)
    if threads == 1:
        return np.stack([fill_depth(p, rgb, depth_raw) for p in parts])
    with ThreadPoolExecutor(min(threads, len(parts))) as pool:
        return np.stack(list(pool.map(lambda p: fill_depth(p, rgb, depth_raw), parts)))
