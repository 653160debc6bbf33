"""What a benchmark says about the machine it ran on."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path


def cpu_model() -> str:
    """The ``model name`` of /proc/cpuinfo (platform's processor elsewhere, then "unknown")."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run_meta(script: str, argv: list[str] | None, **extra) -> dict:
    """What a results file says about its run: the command (``script`` and ``argv``, or the
    process's arguments when None), the CPU model, the core count, torch's version when it is
    imported, and ``extra``."""
    args = sys.argv[1:] if argv is None else argv
    meta = {
        "command": f"python {script} " + " ".join(args),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
    }
    torch = sys.modules.get("torch")
    if torch is not None:
        meta["torch"] = torch.__version__
    return {**meta, **extra}
