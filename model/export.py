"""ONNX export of a trained network, with a parity check against PyTorch in ONNX Runtime.

The exported graph is the network alone: inputs ``rgb`` (N, 3, H, W) float32 in [0, 1],
``depth_fill`` (N, K, H, W) float32 metres (the input depth after the checkpoint's fill,
``model.completers.fill_stack(cfg.fill, ...)``; K for a choice of K fills, else 1), ``mask``
(N, 1, H, W) float32 validity; output ``depth`` (N, 1, H, W) float32 metres. The classical
fill stays outside the graph.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from model.checkpoint import load_network

PARITY_TOLERANCE_M = 1e-4


def export_onnx(
    checkpoint: str | Path,
    onnx_path: str | Path,
    height: int = 480,
    width: int = 640,
    opset: int = 18,
) -> Path:
    """Write the checkpoint's network as ONNX for frames of ``height`` x ``width`` pixels.

    The batch size is free; height and width are fixed at export (the stride padding and the
    unpooling index arithmetic do not trace symbolically), so export once per camera mode.
    """
    net = load_network(checkpoint, "cpu")
    onnx_path = Path(onnx_path)
    onnx_path.parent.mkdir(parents=True, exist_ok=True)
    args = _example_inputs(height, width, np.random.default_rng(0), net.fill_channels)
    batch = torch.export.Dim("batch", min=1, max=64)
    dynamic_shapes = {"rgb": {0: batch}, "depth_fill": {0: batch}, "mask": {0: batch}}
    tmp = onnx_path.with_name(f".{onnx_path.name}.tmp")
    with torch.no_grad():
        prog = torch.onnx.export(
            net,
            tuple(torch.from_numpy(a) for a in args),
            input_names=["rgb", "depth_fill", "mask"],
            output_names=["depth"],
            opset_version=opset,
            dynamic_shapes=dynamic_shapes,
            dynamo=True,
            external_data=False,
        )
    prog.save(str(tmp))
    tmp.replace(onnx_path)
    return onnx_path


def _example_inputs(h: int, w: int, rng: np.random.Generator, k: int = 1) -> tuple[np.ndarray, ...]:
    """Plausible inputs: random RGB, depth 0.3-1.5 m with ~20% holes (filled; ``k`` fills that
    agree on the measured pixels), its mask."""
    rgb = rng.random((1, 3, h, w), dtype=np.float32)
    depth = rng.uniform(0.3, 1.5, (1, k, h, w)).astype(np.float32)
    mask = (rng.random((1, 1, h, w)) > 0.2).astype(np.float32)
    depth = np.where(mask > 0, depth[:, :1], depth)
    return rgb, depth, mask


def check_parity(
    checkpoint: str | Path,
    onnx_path: str | Path,
    height: int = 480,
    width: int = 640,
    batches: tuple[int, ...] = (1, 2),
    seed: int = 0,
) -> dict:
    """Max |ONNX Runtime - PyTorch| depth, metres, per batch size; CPU execution."""
    import onnxruntime as ort

    net = load_network(checkpoint, "cpu")
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(seed)
    result = {"tolerance_m": PARITY_TOLERANCE_M, "height": height, "width": width, "batch": {}}
    for n in batches:
        inputs = _example_inputs(height, width, rng, net.fill_channels)
        rgb, depth, mask = (np.concatenate([a] * n) for a in inputs)
        with torch.no_grad():
            ref = net(torch.from_numpy(rgb), torch.from_numpy(depth), torch.from_numpy(mask))
        (got,) = sess.run(["depth"], {"rgb": rgb, "depth_fill": depth, "mask": mask})
        result["batch"][str(n)] = float(np.abs(got - ref.numpy()).max())
    result["max_abs_diff_m"] = max(result["batch"].values())
    result["ok"] = result["max_abs_diff_m"] <= PARITY_TOLERANCE_M
    return result


def export_and_check(
    checkpoint: str | Path, onnx_path: str | Path, height: int = 480, width: int = 640
) -> dict:
    """Export, then check parity for batches of 1 and 2 frames; writes
    ``<onnx>.parity.json``. Raises ValueError when the parity check fails."""
    path = export_onnx(checkpoint, onnx_path, height, width)
    result = check_parity(checkpoint, path, height, width)
    result["onnx"] = str(path)
    Path(f"{path}.parity.json").write_text(json.dumps(result, indent=1))
    if not result["ok"]:
        raise ValueError(
            f"{path}: ONNX Runtime differs from PyTorch by {result['max_abs_diff_m']:.2e} m "
            f"(tolerance {PARITY_TOLERANCE_M:.0e} m)"
        )
    return result
