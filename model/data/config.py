"""The data configs: one source (:class:`SourceConfig`), augmentation, the mix of sources."""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from realdata.nyuv2 import NYUv2Config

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
    """``frames`` (a dataset on disk) or ``nyuv2`` (NYU Depth v2, which ``model train``
    imports into the frame format first, under ``<run>/nyuv2/``:
    :func:`model.data.import_nyuv2_sources`)."""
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
    transfer_holes: float | None = None
    """This source's share (0-1) of training samples given another of its frames' holes (a
    source of one frame: its own, moved; :attr:`AugmentConfig.transfer_holes`); None =
    ``data.augment.transfer_holes``. With 1.0
    and ``depth_gt`` set to the measurement itself, real captures without ground truth train
    by hole transfer: the loss sees the sensor's own depth under holes moved from its other
    frames."""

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
        if self.transfer_holes is not None and not 0.0 <= self.transfer_holes <= 1.0:
            raise ValueError(
                f"{self.path}: transfer_holes must be in [0, 1], got {self.transfer_holes}"
            )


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
    transfer_holes: float = 0.0
    """Probability in [0, 1] that a training sample also gets the holes of another frame of its
    source (its stored measurement's holes, mirrored and shifted circularly by random amounts),
    laid over its own before the crop; its fill is then made anew. Such holes do not follow the
    scene's geometry, as in hole-transfer validation of real sensors
    (:mod:`realdata.hole_transfer`), where holes learned only at metal edges do not hold."""
    transfer_in_place: float = 0.0
    """Probability in [0, 1] that transferred holes (:attr:`transfer_holes`, or a source's own)
    are only mirrored, not shifted: holes along a camera's image borders (the band a stereo
    camera cannot match at one side, a registration border) then stay along the borders, as
    they come off the camera and as hole transfer scores them; shifted, they cross the frame.
    A source of one frame lends it its own holes, so those kept in place and mirrored on
    neither axis (a quarter of them) add none. 0 draws no extra random number (earlier runs
    repeat exactly)."""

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
        if not 0.0 <= self.transfer_holes <= 1.0:
            raise ValueError(f"transfer_holes must be in [0, 1], got {self.transfer_holes}")
        if not 0.0 <= self.transfer_in_place <= 1.0:
            raise ValueError(f"transfer_in_place must be in [0, 1], got {self.transfer_in_place}")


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


def import_nyuv2_sources(
    sources: Sequence[SourceConfig], folder: str | Path, main: bool = True, wait=lambda: None
) -> tuple[SourceConfig, ...]:
    """``sources`` with each ``kind: nyuv2`` source imported into the frame format.

    Source ``k`` goes to ``folder/nyuv2_<k>`` by :func:`realdata.nyuv2.import_nyuv2` with its
    ``nyuv2`` config (resumable: frames already there are kept; another config is refused) and
    is replaced by a ``kind: frames`` source of that folder, same domain (``nyuv2`` unless
    set), weights and ``split_by``. ``main``: whether this process imports (rank 0);
    ``wait()`` runs after each import on every process (a barrier under DDP).
    """
    from realdata.nyuv2 import DOMAIN, import_nyuv2

    out = []
    for k, src in enumerate(sources):
        if src.kind != "nyuv2":
            out.append(src)
            continue
        dst = Path(folder) / f"nyuv2_{k}"
        if main:
            n = import_nyuv2(src.path, dst, src.nyuv2)
            if n:
                print(f"{src.path}: imported {n} NYUv2 frames into {dst}", file=sys.stderr)
        wait()
        out.append(
            dataclasses.replace(
                src, path=str(dst), kind="frames", domain=src.domain or DOMAIN, nyuv2=NYUv2Config()
            )
        )
    return tuple(out)
