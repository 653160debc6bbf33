"""Depth completers behind one call: ``complete(rgb, depth_raw, camera) -> depth``.

The network and every classical baseline are used alike by evaluation. Arrays: ``rgb``
(H, W, 3) uint8, ``depth_raw`` (H, W) float32 metres with 0 = invalid, result (H, W) float32
metres, never negative, never NaN, all zeros when no pixel is valid.

Classical completers (each a plain function and a class with ``name`` and ``complete``):

- ``input``: the raw depth as it is; ``nearest``: nearest valid pixel (:func:`nearest_fill`);
- ``telea``: OpenCV Telea inpainting in uint16 millimetres (:func:`telea_fill`);
- ``ip_basic``: IP-Basic ``fill_in_fast`` of Ku et al. 2018 (:func:`ip_basic_fill`);
- ``colorization``: Levin et al. colorization fill of the NYU Depth v2 toolbox
  (:func:`colorization_fill`);
- ``joint_bilateral``: RGB-guided cross bilateral average, coarse to fine
  (:func:`joint_bilateral_fill`).

Choose one by name with :func:`get_completer`; :func:`fill_depth` is the call the training
data pipeline uses to make the network's input fill. One module per method
(:mod:`~model.completers.simple`: input, nearest, Telea; ``ip_basic``, ``colorization``,
``joint_bilateral``); :mod:`~model.completers.base` holds the interface and input checks.
"""

from __future__ import annotations

import numpy as np

from model.completers.base import Completer, as_depth, as_rgb
from model.completers.colorization import ColorizationFill, colorization_fill
from model.completers.ip_basic import IPBasicFill, ip_basic_fill
from model.completers.joint_bilateral import JointBilateralFill, joint_bilateral_fill
from model.completers.simple import NearestFill, RawInput, TeleaFill, nearest_fill, telea_fill
from realdata.registry import Registry

__all__ = [
    "COMPLETERS",
    "FILLS",
    "ColorizationFill",
    "Completer",
    "IPBasicFill",
    "JointBilateralFill",
    "NearestFill",
    "RawInput",
    "TeleaFill",
    "as_depth",
    "colorization_fill",
    "fill_depth",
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
            JointBilateralFill,
        )
    },
)


def get_completer(name: str, **params) -> Completer:
    """The completer registered as ``name``, built with ``params`` (its constructor keywords)."""
    return COMPLETERS.lookup(name)(**params)


FILLS = ("none", "nearest", "telea", "ip_basic", "colorization", "joint_bilateral")
"""Names :func:`fill_depth` accepts: ``none`` (holes stay 0) and the filling completers."""


def fill_depth(name: str, rgb: np.ndarray, depth_raw: np.ndarray) -> np.ndarray:
    """The network's input fill: (H, W, 3) uint8, (H, W) float m -> (H, W) float32 m.

    ``name`` is one of :data:`FILLS`, each completer with its default parameters; ``"none"``
    returns a copy of ``depth_raw`` (invalid pixels as 0). Only the holes are filled: measured
    pixels keep their measured depth even where the completer changes them (IP-Basic's
    dilations and blurs do), so the network corrects the measurement, not a blurred copy.
    """
    if name not in FILLS:
        raise ValueError(f"unknown fill {name!r}; known: {', '.join(FILLS)}")
    depth = as_depth(depth_raw, "depth_raw")
    as_rgb(rgb, depth.shape)
    if name == "none":
        return depth
    out = get_completer(name).complete(rgb, depth, None)  # type: ignore[arg-type]
    measured = depth > 0
    out[measured] = depth[measured]
    return out
