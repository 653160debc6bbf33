"""This process's place in a ``torchrun`` run, and the few collectives the trainer needs.

One process (no ``torchrun``): :class:`Dist` with rank 0 of 1, not distributed, and every
collective here is a no-op. Under ``torchrun`` (one rank too) the process group is NCCL on
GPUs and gloo on the CPU; rank 0 alone writes files and decides (best checkpoint, early stop,
time budget), and broadcasts its decisions.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Dist:
    """This process's place in a (possibly single-process) run; ``distributed``: in a
    ``torchrun`` process group (also with one rank), the model wrapped in DDP."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    distributed: bool = False

    @property
    def main(self) -> bool:
        return self.rank == 0


def init_distributed(device: torch.device) -> tuple[Dist, torch.device]:
    """Join the ``torchrun`` process group (NCCL on CUDA, else gloo) when launched by torchrun
    (``TORCHELASTIC_RUN_ID`` set; one rank too, which runs the DDP path on one device) or with
    ``WORLD_SIZE`` > 1; the device becomes ``cuda:LOCAL_RANK`` on GPUs."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1 and "TORCHELASTIC_RUN_ID" not in os.environ:
        return Dist(), device
    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    if device.type == "cuda":
        device = torch.device("cuda", local)
        torch.cuda.set_device(device)
    if not dist.is_initialized():
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return Dist(rank, world, local, distributed=True), device


def mean_over_ranks(values: list[torch.Tensor], d: Dist) -> list[float]:
    """Scalars averaged over the ranks: one collective and one host sync for all of them."""
    t = torch.stack([v.detach().float() for v in values])
    if d.world_size > 1:
        dist.all_reduce(t)
        t = t / d.world_size
    return t.tolist()


def barrier(d: Dist) -> None:
    if d.world_size > 1:
        dist.barrier()


def broadcast_flag(flag: bool, d: Dist, device: torch.device) -> bool:
    """Rank 0's ``flag`` on every rank."""
    t = torch.tensor([float(flag)], device=device)
    if d.world_size > 1:
        dist.broadcast(t, 0)
    return bool(t.item())
