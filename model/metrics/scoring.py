"""The evaluation loop shared by the trainer's validation (:class:`model.hooks.Evaluator`) and
``model evaluate`` (:func:`model.evaluate.evaluate`): every method predicts every frame, and
one :class:`~model.metrics.accumulator.MetricsAccumulator` per method scores it by domain,
material and region."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from model.metrics.accumulator import MetricsAccumulator


@dataclass(frozen=True)
class EvalItem:
    """One frame to score.

    Attributes:
        depth_raw, depth_gt: (H, W) float32 metres, 0 = invalid: the measured input and truth.
        domain: the frame's domain (its ``domain:<name>`` group).
        source: what the methods predict from (a :class:`realdata.frames.Frame`, or a sample
            dict of tensors).
        instance: (H, W) instance ids or parts mask (> 0 on parts), or None.
        material: (H, W) uint16 material ids, or None; ``material_names`` id -> name.
    """

    depth_raw: np.ndarray
    depth_gt: np.ndarray
    domain: str
    source: Any
    instance: np.ndarray | None = None
    material: np.ndarray | None = None
    material_names: Mapping[int, str] | None = None


def score_items(
    items: Iterable[EvalItem],
    methods: Mapping[str, Callable[[EvalItem], np.ndarray]],
    after: Callable[[EvalItem, dict[str, np.ndarray]], None] | None = None,
) -> dict[str, MetricsAccumulator]:
    """Score each method (name -> ``predict(item)``, an (H, W) float32 metres prediction) on
    every item; ``after(item, predictions)`` runs once per item (figures, timing). Returns
    the accumulator of each method (``.result()`` gives the tables)."""
    acc = {name: MetricsAccumulator() for name in methods}
    for item in items:
        preds = {}
        for name, predict in methods.items():
            preds[name] = predict(item)
            acc[name].add(
                preds[name],
                item.depth_raw,
                item.depth_gt,
                domain=item.domain,
                material=item.material,
                material_names=item.material_names,
                instance=item.instance,
            )
        if after is not None:
            after(item, preds)
    return acc
