"""Checkpoints: atomic save, safe load (``weights_only=True``), the network and its config.

A checkpoint is a ``torch.save`` dict. What every reader needs: ``model`` (the network's
state dict) and ``model_config`` (:class:`model.network.ModelConfig` as a plain dict, so the
network is rebuilt without the trainer). The trainer adds its own state (optimiser,
scheduler, RNG, step, best score, ``train_config``, ``pixel_scale``) for exact resume.
Older checkpoints (version 0.1, before per-sample depth centring) are upgraded on load.
:func:`average_checkpoints` makes one network of several runs' weights (a "model soup").

Nothing here imports the trainer, so inference, export and evaluation load networks without
the training loop (no import cycle in :mod:`model`).
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from model.network import DepthCompletionNet, ModelConfig
from realdata.config import from_dict, to_dict

REQUIRED_KEYS = ("model", "model_config")


def resolve_device(name: str) -> torch.device:
    """``auto`` -> CUDA when available, else CPU; ``cuda`` fails clearly without a GPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(name)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("--device cuda asked for, but torch sees no CUDA device")
    return dev


def save_checkpoint(obj: dict, path: str | Path) -> None:
    """Write ``obj`` to ``path`` atomically (a temporary file beside it, ``.NAME.PID.tmp``,
    then a rename; removed if the save fails). A process killed mid-save leaves the temporary
    file: :func:`remove_stale_temp_files` removes it, as ``model train`` does on (re)start.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        torch.save(obj, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def remove_stale_temp_files(folder: str | Path) -> list[Path]:
    """Remove the temporary files (``.NAME.PID.tmp``) that killed saves left in ``folder``;
    returns them. Call it only where no other process is saving into ``folder``."""
    stale = sorted(Path(folder).glob(".*.tmp")) if Path(folder).is_dir() else []
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def load_checkpoint(path: str | Path, device: torch.device | str = "cpu") -> dict:
    """The checkpoint dict of ``path``, loaded without running code from it.

    FileNotFoundError when it is missing; ValueError naming the file when it is not a torch
    file, holds code (refused by ``weights_only``) or is not a dict.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    try:
        ckpt = torch.load(path, map_location=device, weights_only=True)
    except Exception as err:  # torch raises several types for corrupt files
        raise ValueError(f"{path}: not a readable checkpoint: {err}") from err
    if not isinstance(ckpt, dict):
        raise ValueError(f"{path}: not a checkpoint (holds a {type(ckpt).__name__}, not a dict)")
    return ckpt


def model_config(ckpt: dict, source: str = "checkpoint") -> tuple[ModelConfig, dict]:
    """The network's config and weights of a checkpoint dict, upgraded to today's names.

    ValueError naming ``source`` when a required key is missing (a torch file that is not a
    checkpoint of this project) or the config has unknown keys.
    """
    missing = [k for k in REQUIRED_KEYS if k not in ckpt]
    if missing:
        raise ValueError(
            f"{source}: not a checkpoint of this project (no {', '.join(missing)}; "
            f"it has {sorted(map(str, ckpt))[:8]}); use a last.pt or best.pt of `model train`"
        )
    cfg_dict, state = _upgrade(ckpt["model_config"], ckpt["model"])
    return from_dict(ModelConfig, cfg_dict, source=f"{source} model_config"), state


def build_from_checkpoint(
    ckpt: dict, device: torch.device | str = "cpu", source: str = "checkpoint"
) -> DepthCompletionNet:
    """The network stored in a checkpoint, in eval mode; ValueError naming ``source`` when the
    weights do not fit the network its config describes."""
    cfg, state = model_config(ckpt, source)
    net = DepthCompletionNet(cfg).to(device)
    try:
        net.load_state_dict(state)
    except RuntimeError as err:
        raise ValueError(f"{source}: weights do not fit its model config: {err}") from err
    return net.eval()


def load_network(path: str | Path, device: torch.device | str = "cpu") -> DepthCompletionNet:
    """The network of the checkpoint file ``path``, in eval mode on ``device``."""
    return build_from_checkpoint(load_checkpoint(path, device), device, source=str(path))


def average_checkpoints(paths: list[str | Path]) -> dict:
    """One checkpoint whose weights are the mean of those of ``paths`` ("model soup", after
    Wortsman et al. 2022: runs fine-tuned from one start differ by their batches and seeds
    and lie in one basin, so their mean weights are one network of one network's cost).

    Floating-point tensors (weights, BatchNorm statistics) are averaged in float64 and
    stored in their own dtype; integer ones (BatchNorm's ``num_batches_tracked``) come from
    the first checkpoint. The result holds ``model``, ``model_config``, ``pixel_scale``,
    ``package_version`` (of the first) and ``averaged_from`` (the paths): a network to run,
    not a run to resume. ValueError naming the files when there are none, or when their
    networks, weight shapes or pixel scales (what inference resizes to) differ.
    """
    if not paths:
        raise ValueError("average_checkpoints: no checkpoints given")
    first = load_checkpoint(paths[0])
    cfg, state = model_config(first, str(paths[0]))
    total = {k: v.to(torch.float64) if v.is_floating_point() else v for k, v in state.items()}
    scale = first.get("pixel_scale") or {}
    for path in paths[1:]:
        ckpt = load_checkpoint(path)
        theirs, other = model_config(ckpt, str(path))
        if theirs != cfg:
            a, b = to_dict(cfg), to_dict(theirs)
            diff = {k: (a.get(k), b.get(k)) for k in sorted(a) if a.get(k) != b.get(k)}
            raise ValueError(f"{paths[0]} and {path}: other networks, not averaged: {diff}")
        if set(other) != set(state) or any(other[k].shape != state[k].shape for k in state):
            raise ValueError(f"{paths[0]} and {path}: the weights' names or shapes differ")
        if (ckpt.get("pixel_scale") or {}) != scale:
            raise ValueError(
                f"{paths[0]} and {path}: trained at other pixel scales "
                f"({scale} and {ckpt.get('pixel_scale')}), not averaged"
            )
        for k, v in other.items():
            if v.is_floating_point():
                total[k] += v.to(torch.float64)
    n = len(paths)
    mean = {k: (v / n).to(state[k].dtype) if v.is_floating_point() else v for k, v in total.items()}
    return {
        "model": mean,
        "model_config": to_dict(cfg),
        "pixel_scale": scale,
        "package_version": first.get("package_version"),
        "averaged_from": [str(p) for p in paths],
    }


def _upgrade(cfg: dict, state: dict) -> tuple[dict, dict]:
    """Config and weights of an older checkpoint in today's names and meanings: version 0.1
    (:func:`_upgrade_v01`), and checkpoints from before per-sample depth centring and the
    centimetre depth unit (``depth_centre`` absent: absolute depth in ``depth_unit_m``)."""
    cfg, state = _upgrade_v01(cfg, state)
    cfg = dict(cfg)
    if "depth_centre" not in cfg:
        cfg["depth_centre"] = False
        cfg.setdefault("depth_unit_m", 1.0)
        cfg.setdefault("early_feedback", True)
    return cfg, state


def _upgrade_v01(cfg: dict, state: dict) -> tuple[dict, dict]:
    """Config and weights of a version 0.1 checkpoint (``use_mask``, one bilinear decoder
    block per level in ``blocks.N``, no early heads) in today's names, so they still load."""
    if "use_mask" not in cfg:
        return cfg, state
    cfg = dict(cfg)
    use_mask = cfg.pop("use_mask")
    cfg.setdefault("inputs", ["rgb", "depth", "mask"] if use_mask else ["rgb", "depth"])
    cfg.setdefault("upsampling", "bilinear")
    cfg.setdefault("early_feedback", False)
    renamed = {}
    for k, v in state.items():
        if k.startswith("blocks."):
            _, level, rest = k.split(".", 2)
            k = f"levels.{level}.post.{rest}"
        renamed[k] = v
    return cfg, renamed
