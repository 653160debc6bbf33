"""Inference benchmark: ms per frame of the networks and of every classical completer, with
each network's FLOPs against this machine's measured matrix-multiply throughput.

    .venv/bin/python bench/inference.py [--repeats 5] [--device cpu] [--half] [--out bench/results]

In one run, on one device:

1. Matrix-multiply throughput: the median of 10 float32 (float16 with ``--half``) 2048x2048
   ``torch.mm`` after 3 warm-ups, GFLOP/s = 2 n^3 / t. This is the roof a convolution network
   can reach on this machine (oneDNN's convolutions are matrix multiplies).
2. Networks, untrained (weights do not change the time): the ResNet-18 and ResNet-34 U-Nets of
   the paper's full model (``ModelConfig()``: unpooling, U-Net skips, residual, mask, early
   heads left out at inference) and the Ma & Karaman preset (``MA_KARAMAN``), at 640x480 and
   320x240, batch 1. FLOPs counted by ``torch.utils.flop_counter`` (2 per multiply-add) for
   one forward; bound = FLOPs / throughput; ms = median of ``--repeats`` forwards after 2
   warm-ups, in ``torch.inference_mode``, with the default contiguous layout and with
   ``channels_last`` (what :class:`model.inference.NetworkCompleter` uses); ratio = ms / bound
   (goal on CPU: <= 2). Also ``NetworkCompleter.complete`` end to end (nearest fill, tensor
   conversion, forward) for ResNet-18.
3. Classical completers (:data:`model.completers.COMPLETERS`) at both sizes, median of
   ``--repeats`` calls after one warm-up, on the real D415 depth of
   ``../shared/realdata-samples/d3roma-d415`` (resized with nearest-neighbour sampling, holes
   as the camera made them) when present, else on a synthetic plane with a box and holes.

Writes ``inference.json`` and ``inference.md`` in ``--out``; prints the table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import cpu_model  # noqa: E402
from model.completers import COMPLETERS, get_completer  # noqa: E402
from model.inference import NetworkCompleter  # noqa: E402
from model.network import MA_KARAMAN, DepthCompletionNet, ModelConfig  # noqa: E402
from realdata.config import to_dict  # noqa: E402

SIZES = ((480, 640), (240, 320))
NETWORKS = {
    "resnet18 U-Net (ours)": ModelConfig(encoder="resnet18"),
    "resnet34 U-Net (ours)": ModelConfig(encoder="resnet34"),
    "Ma & Karaman (resnet18, upproj)": MA_KARAMAN,
}
D415 = ROOT.parent / "shared" / "realdata-samples" / "d3roma-d415" / "assets_examples"


def matmul_gflops(device: torch.device, dtype: torch.dtype, n: int = 2048) -> float:
    a = torch.randn(n, n, device=device, dtype=dtype)
    b = torch.randn(n, n, device=device, dtype=dtype)
    times = []
    for i in range(13):
        _sync(device)
        t = time.perf_counter()
        a @ b
        _sync(device)
        if i >= 3:
            times.append(time.perf_counter() - t)
    return 2 * n**3 / statistics.median(times) / 1e9


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def median_ms(fn, repeats: int, warmup: int, device: torch.device) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        _sync(device)
        t = time.perf_counter()
        fn()
        _sync(device)
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1000


def bench_network(
    cfg: ModelConfig, hw: tuple[int, int], device, dtype, repeats: int, gflops: float
) -> dict:
    torch.manual_seed(0)
    net = DepthCompletionNet(cfg).eval().to(device, dtype)
    h, w = hw
    x = (
        torch.rand(1, 3, h, w, device=device, dtype=dtype),
        torch.rand(1, 1, h, w, device=device, dtype=dtype) + 0.5,
        torch.ones(1, 1, h, w, device=device, dtype=dtype),
    )
    with torch.inference_mode():
        with FlopCounterMode(display=False) as counter:
            net(*x)
        flops = counter.get_total_flops()
        ms = median_ms(lambda: net(*x), repeats, 2, device)
        net = net.to(memory_format=torch.channels_last)
        xc = tuple(v.contiguous(memory_format=torch.channels_last) for v in x)
        ms_cl = median_ms(lambda: net(*xc), repeats, 2, device)
    bound = flops / (gflops * 1e9) * 1000
    return {
        "gflops": flops / 1e9,
        "params_m": sum(p.numel() for p in net.parameters()) / 1e6,
        "ms": ms,
        "ms_channels_last": ms_cl,
        "bound_ms": bound,
        "ratio": ms / bound,
        "ratio_channels_last": ms_cl / bound,
        "fps_channels_last": 1000 / ms_cl,
    }


def test_frame(hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, str]:
    """(rgb uint8, depth float32 m, source) at (h, w)."""
    h, w = hw
    if (D415 / "0000_depth.png").is_file():
        depth = cv2.imread(str(D415 / "0000_depth.png"), cv2.IMREAD_UNCHANGED)
        rgb = cv2.imread(str(D415 / "0000_rgb.png"))[..., ::-1]
        depth = cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST)
        rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
        return np.ascontiguousarray(rgb), depth.astype(np.float32) * 0.001, "D415 (d3roma)"
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    depth = 0.8 + 0.2 * yy / h
    box = (abs(xx - w / 2) < w / 6) & (abs(yy - h / 2) < h / 6)
    depth = np.where(box, depth - 0.08, depth).astype(np.float32)
    rgb = np.where(box[..., None], 200, 60).astype(np.uint8)
    holes = rng.random((h, w)) < 0.05
    holes |= cv2.dilate(cv2.Canny(box.astype(np.uint8) * 255, 1, 1), np.ones((5, 5))) > 0
    return rgb, np.where(holes, 0, depth).astype(np.float32), "synthetic plane + box"


def run(args) -> dict:
    device = torch.device(args.device)
    dtype = torch.float16 if args.half else torch.float32
    gflops = matmul_gflops(device, dtype)
    result = {
        "device": str(device),
        "dtype": str(dtype),
        "threads": torch.get_num_threads(),
        "cpus": os.cpu_count(),
        "cpu": cpu_model(),
        "loadavg_before": os.getloadavg(),
        "matmul_gflops": gflops,
        "networks": {},
        "completers": {},
    }
    for name, cfg in NETWORKS.items():
        for hw in SIZES:
            key = f"{name} @ {hw[1]}x{hw[0]}"
            result["networks"][key] = r = bench_network(
                cfg, hw, device, dtype, args.repeats, gflops
            )
            print(
                f"{key}: {r['gflops']:.1f} GFLOP, {r['ms_channels_last']:.0f} ms "
                f"(bound {r['bound_ms']:.0f} ms)",
                file=sys.stderr,
            )
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = Path(tmp) / "r18.pt"
        net = DepthCompletionNet(NETWORKS["resnet18 U-Net (ours)"])
        torch.save({"model": net.state_dict(), "model_config": to_dict(net.cfg)}, ckpt)
        completer = NetworkCompleter(ckpt, args.device, half=args.half, flip=False)  # one pass
        for hw in SIZES:
            rgb, depth, source = test_frame(hw)
            ms = median_ms(
                lambda rgb=rgb, depth=depth: completer.complete(rgb, depth), args.repeats, 2, device
            )
            result["networks"][f"resnet18 U-Net (ours) @ {hw[1]}x{hw[0]}"]["complete_ms"] = ms
    for hw in SIZES:
        rgb, depth, source = test_frame(hw)
        result["frame"] = source
        for name in COMPLETERS:
            c = get_completer(name)
            ms = median_ms(
                lambda c=c, rgb=rgb, depth=depth: c.complete(rgb, depth, None),
                args.repeats,
                1,
                device,
            )
            result["completers"][f"{name} @ {hw[1]}x{hw[0]}"] = {"ms": ms}
    result["loadavg_after"] = os.getloadavg()
    return result


def table(r: dict) -> str:
    lines = [
        f"Device {r['device']} ({r['cpu']}, {r['threads']} threads), {r['dtype']}; measured "
        f"matrix-multiply throughput {r['matmul_gflops']:.0f} GFLOP/s; load average "
        f"{r['loadavg_before'][0]:.2f} before, {r['loadavg_after'][0]:.2f} after.",
        "",
        "| network @ size | GFLOP | params (M) | bound ms | ms (contiguous) | ms (channels_last) "
        "| x bound (channels_last) | x bound (best layout) | frames/s | complete() ms |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for k, n in r["networks"].items():
        c = n.get("complete_ms")
        lines.append(
            f"| {k} | {n['gflops']:.1f} | {n['params_m']:.1f} | {n['bound_ms']:.0f} | "
            f"{n['ms']:.0f} | {n['ms_channels_last']:.0f} | {n['ratio_channels_last']:.2f} | "
            f"{min(n['ratio'], n['ratio_channels_last']):.2f} | "
            f"{n['fps_channels_last']:.1f} | {'' if c is None else f'{c:.0f}'} |"
        )
    lines += [
        "",
        f"Classical completers on the {r['frame']} frame:",
        "",
        "| completer @ size | ms |",
        "|---|---:|",
    ]
    lines += [f"| {k} | {v['ms']:.1f} |" for k, v in r["completers"].items()]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--half", action="store_true", help="float16 (CUDA)")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args()
    r = run(args)
    args.out.mkdir(parents=True, exist_ok=True)
    suffix = "" if args.device == "cpu" else f"_{args.device.replace(':', '')}"
    (args.out / f"inference{suffix}.json").write_text(json.dumps(r, indent=1))
    text = table(r)
    (args.out / f"inference{suffix}.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
