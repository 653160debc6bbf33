"""Batches of a mixed dataset: the domain-weighted batch sampler, seeded by (seed, step), and
the loader."""

from __future__ import annotations

import itertools
import random
from collections.abc import Iterable, Iterator, Mapping, Sequence

import numpy as np
import torch

from model.data.samples import collate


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
