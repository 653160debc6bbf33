"""Frame-format datasets as torch samples.

Parsing (which frames, where) is :mod:`realdata.frames`; this module only loads and
transforms. A sample is a dict of float32 tensors:

- ``rgb`` (3, H, W) in [0, 1]
- ``depth_raw`` (1, H, W) metres, 0 = invalid
- ``mask`` (1, H, W) 1 where ``depth_raw`` is valid
- ``fill`` (1, H, W) metres, ``depth_raw`` with holes filled by the configured classical
  completer (``ModelConfig.fill``: nearest by default; ``none`` leaves the holes 0; (2, H, W)
  for a pair ``a|b``, one fill a channel); computed once per frame and cached when the input
  is fixed, per sample when it is re-degraded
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

Modules: :mod:`~model.data.samples` (frame to sample, one-folder dataset, flip, crop,
collate), :mod:`~model.data.config`, :mod:`~model.data.augment`, :mod:`~model.data.mixed`
(the mixed-domain dataset), :mod:`~model.data.batches` (batch sampler, loader).
"""

from model.data.augment import augment_sample
from model.data.batches import MixedBatchSampler, build_loader, seed_worker
from model.data.config import (
    FRAME_KINDS,
    SPLIT_BY,
    AugmentConfig,
    DataConfig,
    SourceConfig,
    import_nyuv2_sources,
)
from model.data.mixed import MixedDataset, NoFramesError
from model.data.samples import (
    FRAME_EXTRAS,
    FrameDataset,
    arrays_to_sample,
    collate,
    frame_to_sample,
    hflip,
    random_crop,
    refill,
)

__all__ = [
    "import_nyuv2_sources",
    "AugmentConfig",
    "DataConfig",
    "FRAME_EXTRAS",
    "FRAME_KINDS",
    "FrameDataset",
    "MixedBatchSampler",
    "MixedDataset",
    "NoFramesError",
    "SPLIT_BY",
    "SourceConfig",
    "arrays_to_sample",
    "augment_sample",
    "build_loader",
    "collate",
    "frame_to_sample",
    "hflip",
    "random_crop",
    "refill",
    "seed_worker",
]
