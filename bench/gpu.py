"""GPU benchmark: every GPU path of the project, each against its baseline in the same process.

    .venv/bin/python bench/gpu.py [--out bench/results] [--dry-run] [--sections ...]

``bench/gpu.sh`` runs it on a GPU machine as it is (at most 8 minutes on one GPU). Sections,
each in its own child process with a time limit (a crash or a hang is that section's failure,
not the script's), each a ratio against a baseline measured in the same child:

- ``train``: training samples/s of the paper's full model (``configs/train/ours.yaml``) at
  320x240, batch 16, float16 autocast with a gradient scaler (``optim.amp``) against float32
  (``bench/train.py``'s step, rounds interleaved), on a toy dataset made in numpy;
- ``inference``: frames/s of the paper's full model and of the shipped network
  (``configs/train/learning.yaml``) at 640x480, batch 1, as ``model predict`` runs them
  (``NetworkCompleter``: channels-last, one pass), float16 against float32 on the GPU and
  float32 on the CPU (goal: at least 200 frames/s in float16 for the full model);
- ``mitsuba``: seconds per IR pair at 640x360 of the active-stereo simulator, ``cuda_ad_rgb``
  against ``llvm_ad_rgb``, on the 4 views of demo scene 0 (the first pair of each variant,
  which compiles kernels, reported apart);
- ``cycles``: seconds per view of ``bpy.ops.render.render`` at 640x360 (demo config samples),
  Cycles on the GPU (OptiX, else CUDA) against the CPU, on demo scene 0;
- ``fusion``: seconds per integrated view and per ray-cast view of TSDF fusion
  (``realdata.fusion``, 4 mm voxels) on ``CUDA:0`` against ``CPU:0``, demo scene 0 at 640x360;
- ``ddp``: a one-rank ``torchrun`` DDP training run (NCCL) of a small network on the toy
  dataset, its backend, steps and seconds per step.

``--dry-run`` (no GPU needed: what CI-like machines can check) runs every section's CPU side
with small sizes and marks the GPU side ``skipped``; without it a missing GPU, a backend that
does not start or a section that fails is a failure: the row says which and why, and the
script exits 1. Writes ``gpu.json`` (device, CPU, per-section results) and ``gpu.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.gpu_report import failures, markdown  # noqa: E402
from bench.machine import cpu_model  # noqa: E402

SECTIONS = ("train", "inference", "mitsuba", "cycles", "fusion", "ddp")
LIMIT_S = {"train": 90, "inference": 60, "mitsuba": 90, "cycles": 120, "fusion": 45, "ddp": 60}
"""Each section's time limit on the GPU machine, 465 s together, inside ``bench/gpu.sh``'s 8
minutes (dry runs on a 2-core CPU get 5x). Cycles gets the most: OptiX compiles its kernels
on first use."""


class Skipped(Exception):
    """The GPU side of a section in a dry run."""


def _median(xs: list[float]) -> float:
    xs = sorted(xs)
    return xs[len(xs) // 2]


def _gpu(dry: bool) -> str:
    """``cuda``; Skipped in a dry run; RuntimeError when torch sees no GPU."""
    import torch

    if dry:
        raise Skipped("dry run")
    if not torch.cuda.is_available():
        raise RuntimeError("torch sees no CUDA device (torch.cuda.is_available() is False)")
    return "cuda"


def _gpu_side(dry: bool, fn, *args) -> dict:
    """A section's GPU side as a row part: ``fn(*args)`` once :func:`_gpu` found the GPU, or
    ``skipped`` in a dry run (no GPU: RuntimeError, the section fails)."""
    try:
        _gpu(dry)
    except Skipped as why:
        return {"status": "skipped", "why": str(why)}
    return {"status": "ok", **fn(*args)}


def _against(base: dict, gpu: dict, names: tuple[str, str], ratios: dict[str, str]) -> dict:
    """A row of a baseline and its GPU side, with ``ratio name: timing key`` speed-ups (the
    baseline's seconds over the GPU's) where the GPU side ran."""
    row = {names[0]: base, names[1]: gpu}
    if gpu["status"] == "ok":
        row.update({r: base[k] / gpu[k] for r, k in ratios.items()})
    return row


def _demo_config(*overrides: str):
    from realdata.config import load_config
    from synth.render import SynthConfig

    size = ["scene.rig.width=640", "scene.rig.height=360"]
    return load_config(SynthConfig, ROOT / "configs" / "synth" / "demo.yaml", [*size, *overrides])


# ----------------------------------------------------------------------------- sections


def section_train(dry: bool, tmp: Path) -> dict:
    from bench.train import bench_loader, bench_step
    from model.train import TrainConfig
    from realdata.config import load_config
    from realdata.toy import make_toy_dataset

    cfg = load_config(TrainConfig, ROOT / "configs" / "train" / "ours.yaml")
    batch = 2 if dry else 16
    data = make_toy_dataset(tmp / "toy", scenes=4, views=2, w=320, h=240)

    def run(device: str, formats: list[str], steps: int) -> dict:
        args = argparse.Namespace(
            crop=[240, 320], redegrade=False, batch=batch, steps=2, workers=0, device=device
        )
        b = bench_loader(data, args, cfg.model.fill)["batch"]
        args = argparse.Namespace(device=device, amp=False, formats=formats, steps=steps)
        res = bench_step(cfg, b, args)
        return {f: {"samples_per_s": r["samples_per_s"]} for f, r in res.items()}

    def gpu() -> dict:
        r = run("cuda", ["fp32", "fp16"], 25)
        return {
            **r,
            "ratio_fp16_over_fp32": r["fp16"]["samples_per_s"] / r["fp32"]["samples_per_s"],
        }

    cpu = run("cpu", ["fp32"], 2) if dry else {"status": "not measured (GPU run)"}
    return {
        "size": [240, 320],
        "batch": batch,
        "model": "ours.yaml",
        "cpu": cpu,
        "gpu": _gpu_side(dry, gpu),
    }


def _frames_per_s(completer, rgb, raw, repeats: int, sync) -> dict:
    """Frames/s of the network forward as ``NetworkCompleter`` runs it, and end to end."""
    import torch

    from model.inference import run_network

    b = completer.batch(rgb, raw)
    with torch.inference_mode():
        for _ in range(3):
            run_network(completer.net, b["rgb"], b["fill"], b["mask"], False)
        sync()
        t = time.perf_counter()
        for _ in range(repeats):
            run_network(completer.net, b["rgb"], b["fill"], b["mask"], False)
        sync()
        forward = (time.perf_counter() - t) / repeats
    completer.complete(rgb, raw)
    t = time.perf_counter()
    for _ in range(max(1, repeats // 10)):
        completer.complete(rgb, raw)
    end_to_end = (time.perf_counter() - t) / max(1, repeats // 10)
    return {"forward_fps": 1.0 / forward, "end_to_end_fps": 1.0 / end_to_end}


def section_inference(dry: bool, tmp: Path) -> dict:
    import numpy as np
    import torch

    from model.checkpoint import save_checkpoint
    from model.inference import NetworkCompleter
    from model.network import DepthCompletionNet
    from model.train import TrainConfig
    from realdata.config import load_config, to_dict
    from realdata.toy import toy_view

    rgb, _, raw = toy_view(np.random.default_rng(0), 640, 480)
    rows = {}
    for name in ("ours", "learning"):
        cfg = load_config(TrainConfig, ROOT / "configs" / "train" / f"{name}.yaml").model
        torch.manual_seed(0)
        path = tmp / f"{name}.pt"
        save_checkpoint(
            {"model": DepthCompletionNet(cfg).state_dict(), "model_config": to_dict(cfg)}, path
        )

        def on(device: str, half: bool, repeats: int, path=path) -> dict:
            c = NetworkCompleter(path, device, half=half, flip=False, working_width=0)
            sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)
            return _frames_per_s(c, rgb, raw, repeats, sync)

        cpu = on("cpu", False, 2 if dry else 5)
        fp32 = _gpu_side(dry, on, "cuda", False, 100)
        fp16 = _gpu_side(dry, on, "cuda", True, 100)
        row = {"cpu_fp32": cpu, "gpu_fp32": fp32, "gpu_fp16": fp16}
        if fp16["status"] == "ok":
            row["fp16_over_fp32"] = fp16["forward_fps"] / fp32["forward_fps"]
            row["fp16_over_cpu"] = fp16["forward_fps"] / cpu["forward_fps"]
            if name == "ours":
                row["goal_200_fps_met"] = fp16["forward_fps"] >= 200
        rows[name] = row
    return {"size": [480, 640], "batch": 1, "models": rows}


def section_mitsuba(dry: bool, tmp: Path) -> dict:
    import numpy as np

    from bench.active_stereo import demo_scenes
    from synth.artifacts.active_stereo import ActiveStereoConfig, ActiveStereoSimulator

    spec = demo_scenes(1)[0]
    views = 2 if dry else len(spec.views)

    def pairs(variant: str) -> dict:
        cfg = ActiveStereoConfig(ir_width=640, spp=16, variant=variant)
        times, first = [], None
        with ActiveStereoSimulator(spec, cfg) as sim:
            for vi in range(views):
                t = time.perf_counter()
                left, _ = sim.renderer.render(vi, vi)
                dt = time.perf_counter() - t
                if first is None:
                    first = dt
                else:
                    times.append(dt)
        return {
            "ir_size": list(np.asarray(left).shape[:2]),
            "first_pair_s": first,
            "pair_s": _median(times),
            "pairs": len(times),
        }

    llvm = pairs("llvm_ad_rgb")
    cuda = _gpu_side(dry, pairs, "cuda_ad_rgb")
    return _against(llvm, cuda, ("llvm_ad_rgb", "cuda_ad_rgb"), {"speedup": "pair_s"})


def section_cycles(dry: bool, tmp: Path) -> dict:
    from bench.render import bare_render_seconds

    cfg = _demo_config(*(["scene.rig.views=2", "render.samples=2"] if dry else []))

    def per_view(device: str) -> dict:
        c = dataclasses.replace(cfg, render=dataclasses.replace(cfg.render, device=device))
        times = bare_render_seconds(c, 0, 1)
        return {
            "first_view_s": times[0],
            "view_s": _median(times[1:] or times),
            "views": len(times),
        }

    gpu = _gpu_side(dry, per_view, "GPU")
    row = _against(per_view("CPU"), gpu, ("cpu", "gpu"), {"speedup": "view_s"})
    return {"samples": cfg.render.samples, **row}


def section_fusion(dry: bool, tmp: Path) -> dict:
    import numpy as np

    from bench.fusion import real_like_scene
    from realdata.fusion import FusionConfig, fuse_views, render_view

    views = real_like_scene(_demo_config(), 0, 0)

    def speed(device: str) -> dict:
        fcfg = FusionConfig(voxel_m=0.004, device=device)
        fuse_views([(v["truth"], None, v["intr"], v["T"]) for v in views[:1]], fcfg)  # warm-up
        fused = fuse_views([(v["truth"], None, v["intr"], v["T"]) for v in views], fcfg)
        t = time.perf_counter()
        for v in views:
            render_view(fused, v["intr"], v["T"])
        return {
            "integrate_s_per_view": fused.seconds["integrate"] / len(views),
            "extract_s": fused.seconds["extract"],
            "render_s_per_view": (time.perf_counter() - t) / len(views),
            "views": len(views),
            "triangles": int(fused.triangles),
            "voxel_m": 0.004,
            "depth_m_median": float(np.median(views[0]["truth"][views[0]["truth"] > 0])),
        }

    gpu = _gpu_side(dry, speed, "CUDA:0")
    ratios = {"integrate_speedup": "integrate_s_per_view", "render_speedup": "render_s_per_view"}
    return _against(speed("CPU:0"), gpu, ("cpu", "gpu"), ratios)


def ddp_worker(data: str, out: str) -> None:
    """One rank under torchrun: a short run of the tiny preset; writes the backend it used."""
    import torch
    import torch.distributed as dist

    from model.train import TrainConfig, train
    from realdata.config import load_config

    cfg = load_config(
        TrainConfig,
        ROOT / "configs" / "train" / "tiny.yaml",
        ["optim.steps=20", "optim.batch_size=8", "tensorboard=false", "log_every=10"],
    )
    device = "cuda" if torch.cuda.is_available() else "cpu"
    t = time.perf_counter()
    summary = train(cfg, data, out, device=device)
    info = {
        "backend": dist.get_backend() if dist.is_initialized() else "none (not distributed)",
        "world_size": dist.get_world_size() if dist.is_initialized() else 1,
        "device": device,
        "steps": summary["step"],
        "wall_s": time.perf_counter() - t,
        "s_per_step": summary["seconds_per_step"],
    }
    Path(out, "ddp.json").write_text(json.dumps(info))


def section_ddp(dry: bool, tmp: Path) -> dict:
    from realdata.toy import make_toy_dataset

    data = make_toy_dataset(tmp / "toy", scenes=4, views=2, w=96, h=64)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    if dry:
        env["CUDA_VISIBLE_DEVICES"] = ""  # gloo on the CPU: the same code path, no NCCL
    else:
        _gpu(dry)
    out = tmp / "ddp"
    cmd = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=1",
        str(Path(__file__)), "--ddp-worker", str(data), str(out),
    ]  # fmt: skip
    proc = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"torchrun exited {proc.returncode}: {proc.stderr[-2000:]}")
    info = json.loads((out / "ddp.json").read_text())
    want = "gloo" if dry else "nccl"
    if info["backend"] != want:
        raise RuntimeError(f"the one-rank run used backend {info['backend']!r}, not {want!r}")
    return {"status": "ok" if not dry else "ok (gloo, dry run)", **info}


# ----------------------------------------------------------------------------- driver


def run_section(name: str, dry: bool) -> dict:
    """One section in a child process with its time limit; failures become the row."""
    limit = LIMIT_S[name] * (5 if dry else 1)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "row.json"
        cmd = [sys.executable, str(Path(__file__)), "--section", name, "--row", str(out)]
        t = time.perf_counter()
        try:
            proc = subprocess.run(
                cmd + (["--dry-run"] if dry else []),
                capture_output=True,
                text=True,
                timeout=limit,
                cwd=ROOT,
            )
        except subprocess.TimeoutExpired:
            return {"status": "failed", "why": f"no result within its {limit} s limit"}
        wall = time.perf_counter() - t
        if proc.returncode != 0 or not out.is_file():
            tail = (proc.stderr or proc.stdout)[-1500:]
            return {"status": "failed", "why": f"exit {proc.returncode}: {tail}", "wall_s": wall}
        return {**json.loads(out.read_text()), "wall_s": wall}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--dry-run", action="store_true", help="CPU sides only, GPU sides skipped")
    ap.add_argument("--sections", nargs="+", default=list(SECTIONS), choices=SECTIONS)
    ap.add_argument("--section", choices=SECTIONS, help=argparse.SUPPRESS)
    ap.add_argument("--row", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--ddp-worker", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.ddp_worker:
        ddp_worker(*args.ddp_worker)
        return 0
    if args.section:  # the child: one section, its row written as JSON
        with tempfile.TemporaryDirectory() as tmp:
            try:
                row = globals()[f"section_{args.section}"](args.dry_run, Path(tmp))
            except Exception as err:
                traceback.print_exc()
                row = {"status": "failed", "why": f"{type(err).__name__}: {err}"}
        args.row.write_text(json.dumps(row, default=str))
        return 0
    import torch

    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    result = {
        "command": "python bench/gpu.py " + " ".join(argv or sys.argv[1:]),
        "dry_run": args.dry_run,
        "gpu": gpu or "no CUDA device",
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "torch": torch.__version__,
        "cuda": torch.version.cuda,
        "sections": {},
    }
    args.out.mkdir(parents=True, exist_ok=True)
    name = "gpu_dry_run" if args.dry_run else "gpu"
    for sec in args.sections:
        print(f"{sec} ...", file=sys.stderr, flush=True)
        result["sections"][sec] = run_section(sec, args.dry_run)
        (args.out / f"{name}.json").write_text(json.dumps(result, indent=1, default=str))
        print(f"{sec}: {json.dumps(result['sections'][sec], default=str)[:400]}", file=sys.stderr)
    (args.out / f"{name}.md").write_text(markdown(result))
    print((args.out / f"{name}.md").read_text())
    failed = [f for row in result["sections"].values() for f in failures(row)]
    if failed:
        print(f"bench/gpu.py: {len(failed)} path(s) failed (see {name}.md)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
