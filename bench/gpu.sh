#!/usr/bin/env bash
# Every GPU path of the project against its baseline, in one run of at most 8 minutes on one GPU
# (bench/gpu.py: AMP training, half-precision inference, Mitsuba cuda_ad_rgb, Cycles on the GPU,
# fusion on CUDA, a one-rank NCCL DDP run). Run from anywhere on a machine with an NVIDIA GPU:
#
#     bench/gpu.sh                 # writes bench/results/gpu.json and gpu.md; exit 1 if a path failed
#     bench/gpu.sh --dry-run       # no GPU: the CPU baselines, GPU sides marked skipped
#
# It sets the project up first (make setup with the CUDA build of torch) when .venv is missing;
# a .venv made by a plain `make setup` holds the CPU build: remove it first. Extra arguments go to
# bench/gpu.py (--sections, --out).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
[ -x "$PY" ] || make setup TORCH=torch==2.14.1  # the CUDA build
dry=0
for a in "$@"; do [ "$a" = "--dry-run" ] && dry=1; done
if [ "$dry" = 0 ]; then
  nvidia-smi -L || { echo "bench/gpu.sh: no NVIDIA GPU visible (nvidia-smi failed)" >&2; exit 1; }
fi
export PYTHONUNBUFFERED=1
limit=$([ "$dry" = 1 ] && echo 3600 || echo 480)
timeout "$limit" "$PY" bench/gpu.py "$@"
