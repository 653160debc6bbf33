"""Run by test_distributed under torchrun: train a few steps, save each rank's parameters.

python -m torch.distributed.run --nproc_per_node=2 tests/model/ddp_worker.py DATA OUT
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import torch
import torch.distributed as dist

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from model.train import train  # noqa: E402
from tests.model.test_distributed import ddp_config  # noqa: E402


def main() -> int:
    data, out = Path(sys.argv[1]), Path(sys.argv[2])
    cfg = ddp_config()
    rank = int(os.environ.get("RANK", "0"))

    def dump(state):
        if state.step == cfg.optim.steps:
            torch.save(state.net.state_dict(), out / f"params_rank{rank}.pt")
            group = f"{dist.get_backend()} {dist.get_world_size()}" if dist.is_initialized() else ""
            (out / f"distributed_rank{rank}.txt").write_text(group)

    train(cfg, data, out, device="cpu", hooks=[dump])
    return 0


if __name__ == "__main__":
    sys.exit(main())
