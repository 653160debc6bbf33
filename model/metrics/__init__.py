"""Depth metrics, defined once: their written definitions, regions, groups and averages.

Over the N pixels ``i`` of a region where the ground truth is valid (``d_i > 0``), with
prediction ``p_i`` (both metres):

- RMSE = sqrt(1/N sum (d_i - p_i)^2), metres
- MAE  = 1/N sum |d_i - p_i|, metres
- Rel  = 1/N sum |d_i - p_i| / d_i, unitless
- delta<t = 1/N #{i : p_i > 0 and max(p_i / d_i, d_i / p_i) < t} for t = 1.05, 1.10, 1.25.
  The comparison is strict: a ratio of exactly ``t`` fails. A prediction <= 0 (no depth)
  fails every threshold. Ratios are computed in float64 from the given values, so a float32
  1.05 (1.04999995) passes ``delta<1.05`` against a ground truth of 1; a float64 1.05 fails.

A prediction of 0 counts with its full error, so the raw input is scored on holes by how much
depth it is missing. Non-finite predictions on valid ground truth are an error, not a NaN.

Regions (:data:`REGIONS`, in report order): ``parts`` (valid ground truth on a part: instance id
> 0 in the frame's instance pass), ``parts_holes`` (those of them where the measured input is
missing), ``all`` (every valid ground-truth pixel), ``holes`` (valid ground truth where the
measured input is invalid, ``depth_raw <= 0``) and ``valid_input`` (valid ground truth where
``depth_raw > 0``); ``holes`` and ``valid_input`` partition ``all``. The parts regions come first
because the parts are what the network is for; frames without an instance pass (real captures,
NYUv2) have no pixels there.

Averages (:data:`AVERAGES`), both reported by :class:`MetricsAccumulator`:

- ``pooled``: the sums run over the pixels of all frames together (every pixel weighs the same).
- ``frame_mean``: each metric is computed per frame, then averaged over the frames with at least
  one pixel in that group and region (every frame weighs the same). ``frame_mean`` RMSE is the
  mean of per-frame RMSEs, not the root of a mean squared error.

Groups: ``all`` (every frame), ``domain:<domain>`` (the frame's ``record.domain``, e.g.
``domain:real``) and ``material:<name>`` for frames with a per-pixel material id image
(``Frame.extras["material"]``, uint16). Material ids follow ``synth.scenes.MaterialSpec``: ids
are > 0 and unique over the part and table presets of :mod:`synth.materials` (``steel`` = 1,
..., table ``white`` = 10, ...); id 0 is reserved for "none" (no surface in the render). Pixels
of id 0 count in ``all`` and their domain group but in no material group. Names come from
the frame's labels (:func:`realdata.frames.frame_labels`); an id without a name is
labelled by its number (``material:7``).

Modules: :mod:`~model.metrics.regions` (definitions, regions, one frame),
:mod:`~model.metrics.accumulator`, :mod:`~model.metrics.tables`, :mod:`~model.metrics.scoring`
(the evaluation loop of the trainer and ``model evaluate``).
"""

from model.metrics.accumulator import MetricsAccumulator
from model.metrics.regions import (
    AVERAGES,
    DELTA_KEYS,
    DELTA_THRESHOLDS,
    GROUP_DEFINITIONS,
    MATERIAL_NONE,
    METRIC_DEFINITIONS,
    METRIC_KEYS,
    PART_REGIONS,
    REGION_DEFINITIONS,
    REGIONS,
    MetricSums,
    RegionMetrics,
    compute_metrics,
    region_masks,
)
from model.metrics.scoring import EvalItem, score_items
from model.metrics.tables import definitions_markdown, markdown_table

__all__ = [
    "AVERAGES",
    "DELTA_KEYS",
    "DELTA_THRESHOLDS",
    "EvalItem",
    "GROUP_DEFINITIONS",
    "MATERIAL_NONE",
    "METRIC_DEFINITIONS",
    "METRIC_KEYS",
    "MetricSums",
    "MetricsAccumulator",
    "PART_REGIONS",
    "REGIONS",
    "REGION_DEFINITIONS",
    "RegionMetrics",
    "compute_metrics",
    "definitions_markdown",
    "markdown_table",
    "region_masks",
    "score_items",
]
