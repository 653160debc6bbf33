"""The report of the GPU benchmark (``bench/gpu.py``): ``gpu.md`` from its result, and the
failures a result holds."""

from __future__ import annotations


def failures(row: dict, path: str = "") -> list[str]:
    """Every ``failed`` status in a row, with where it is."""
    out = []
    if row.get("status") == "failed":
        out.append(f"{path or 'section'}: {row.get('why', '')[:300]}")
    for k, v in row.items():
        if isinstance(v, dict):
            out += failures(v, f"{path}.{k}" if path else k)
    return out


def markdown(result: dict) -> str:
    lines = [
        f"# GPU paths ({'dry run on the CPU' if result['dry_run'] else result['gpu']})",
        "",
        f"CPU: {result['cpu']} ({result['cores']} cores); torch {result['torch']}; "
        f"command: `{result['command']}`.",
        "",
        "| section | figure | GPU | baseline | ratio |",
        "|---|---|---:|---:|---:|",
    ]

    def fmt(x, spec=".3g"):
        return "-" if x is None else format(x, spec)

    s = result["sections"]

    def status(part: dict) -> str | None:
        return None if part.get("status", "ok").startswith("ok") else part["status"]

    t = s.get("train", {})
    if "gpu" in t:
        g, cpu = t["gpu"], t.get("cpu", {})
        base = (
            fmt(g["fp32"]["samples_per_s"])
            if not status(g)
            else f"CPU fp32 {fmt(cpu['fp32']['samples_per_s'])}"
            if "fp32" in cpu
            else status(g)
        )
        lines.append(
            f"| train | samples/s, fp16 autocast vs fp32, {t['size'][1]}x{t['size'][0]}, "
            f"batch {t['batch']} | {status(g) or fmt(g['fp16']['samples_per_s'])} | {base} | "
            f"{fmt(g.get('ratio_fp16_over_fp32'), '.2f')} |"
        )
    for name, row in s.get("inference", {}).get("models", {}).items():
        f16, cpu = row["gpu_fp16"], row["cpu_fp32"]
        lines.append(
            f"| inference ({name}) | forward frames/s 640x480, GPU fp16 vs CPU fp32 | "
            f"{status(f16) or fmt(f16['forward_fps'])} | {fmt(cpu['forward_fps'])} | "
            f"{fmt(row.get('fp16_over_cpu'), '.1f')} |"
        )
        f32 = row["gpu_fp32"]
        lines.append(
            f"| inference ({name}) | forward frames/s, GPU fp16 vs GPU fp32 | "
            f"{status(f16) or fmt(f16['forward_fps'])} | {status(f32) or fmt(f32['forward_fps'])}"
            f" | {fmt(row.get('fp16_over_fp32'), '.2f')} |"
        )
    pairs = [
        ("mitsuba", "s per IR pair 640x360, cuda_ad_rgb vs llvm_ad_rgb", "cuda_ad_rgb",
         "llvm_ad_rgb", "pair_s", "speedup"),
        ("cycles", "s per view 640x360, GPU vs CPU", "gpu", "cpu", "view_s", "speedup"),
        ("fusion", "s per integrated view, CUDA vs CPU", "gpu", "cpu", "integrate_s_per_view",
         "integrate_speedup"),
        ("fusion", "s per ray-cast view, CUDA vs CPU", "gpu", "cpu", "render_s_per_view",
         "render_speedup"),
    ]  # fmt: skip
    for sec, what, g, b, key, ratio in pairs:
        row = s.get(sec, {})
        if g not in row:
            continue
        lines.append(
            f"| {sec} | {what} | {status(row[g]) or fmt(row[g][key])} | "
            f"{status(row[b]) or fmt(row[b][key])} | {fmt(row.get(ratio), '.1f')} |"
        )
    d = s.get("ddp", {})
    if "backend" in d:
        lines.append(
            f"| ddp | one-rank torchrun run, backend {d['backend']} on {d['device']} | "
            f"{d['steps']} steps, {fmt(d['wall_s'])} s | | |"
        )
    failed = [f"{k}: {f}" for k, row in s.items() for f in failures(row)]
    lines += ["", "Failed: none." if not failed else "Failed:"]
    lines += [f"- {f}" for f in failed]
    return "\n".join(lines) + "\n"
