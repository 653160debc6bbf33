#!/usr/bin/env bash
# The small-scale experiment of docs/experiments.md: sim-to-real table and both ablation sets.
# Data (made beforehand, see docs/experiments.md): REAL = a fused active-stereo batch
# (`realdata fuse`), NYU = bench/nyu_standin.py, SYN = a parametric batch (the demo's, or 16
# scenes of configs/synth/pile.yaml).
set -euo pipefail
REAL=${REAL:-/work/runs/as16_fused}
NYU=${NYU:-/work/runs/nyu_standin}
SYN=${SYN:-runs/demo/data}
OUT=${OUT:-/work/runs/experiments}
STEPS=${STEPS:-150}
BIN=.venv/bin
COMMON=(optim.batch_size=4 "data.augment.crop_hw=[96,128]" eval.every=50 eval.max_frames=12
        tensorboard=false log_every=50)
# Sim-to-real with the shipped network (configs/train/learning.yaml: width 0.375, hole-share
# Huber loss, residual over joint bilateral; the synthetic frames re-degraded online), steps
# rather than minutes so that the load of the machine does not change the result.
S2R_STEPS=${S2R_STEPS:-700}
$BIN/model sim2real --config configs/train/learning.yaml --real "$REAL" --nyuv2 "$NYU" \
  --synthetic "$SYN" --out "$OUT/sim2real_learning_$S2R_STEPS" --steps "$S2R_STEPS" --device cpu \
  --set eval.region=holes eval.every=100 eval.max_frames=12 tensorboard=false log_every=50
[ "${ONLY_SIM2REAL:-0}" = 1 ] && exit 0
# The runs of the old settings (paper's L1, nearest fill; see docs/experiments.md "Data" on).
$BIN/model sim2real --config configs/train/ours.yaml --real "$REAL" --nyuv2 "$NYU" \
  --synthetic "$SYN" --out "$OUT/sim2real" --steps "$STEPS" --device cpu --set "${COMMON[@]}"
SOURCES="data.sources=[{path: $REAL, domain: real, weight: 1, val_weight: 0.85}, {path: $NYU, domain: nyuv2, weight: 1, val_weight: 0.15}]"
for set in decremental incremental; do
  $BIN/model ablate --set configs/ablation/$set --out "$OUT/ablation" --steps "$STEPS" \
    --device cpu --set-override "${COMMON[@]}" "$SOURCES"
done
# The decremental ablation of the shipped network (docs/experiments.md, "Ablation of the shipped
# network"), on the learning bench's pile batch: PILE = 60 scenes of configs/synth/pile.yaml, seed 0.
if [ -n "${PILE:-}" ]; then
  $BIN/model ablate --set configs/ablation/network --data "$PILE" --out "$OUT/ablation" \
    --steps 450 --device cpu --set-override eval.every=150 tensorboard=false
  $BIN/model train --config configs/ablation/network/full.yaml --data "$PILE" \
    --out "$OUT/ablation/network_extra/paper_loss" --device cpu --set optim.steps=450 \
    eval.every=150 tensorboard=false loss.hole_share=null loss.criterion=l1
fi
# The rows one seed could not tell from noise, over 3 seeds (docs/experiments.md, "Ablation of
# the shipped network"): PILE as above, OUT_SEEDS the runs' folder.
if [ -n "${PILE:-}" ] && [ -n "${OUT_SEEDS:-}" ]; then
  A=configs/ablation/network
  for S in 0 1 2; do
    $BIN/model ablate --set $A/full.yaml $A/rgb.yaml $A/redegrade.yaml --data "$PILE" \
      --out "$OUT_SEEDS/seed$S" --steps 450 --device cpu --set-override eval.every=150 \
      tensorboard=false seed=$S
    $BIN/model train --config $A/full.yaml --data "$PILE" --out "$OUT_SEEDS/seed$S/paper_loss" \
      --device cpu --set optim.steps=450 eval.every=150 tensorboard=false loss.hole_share=null \
      loss.criterion=l1 seed=$S
  done
  $BIN/python bench/ablation_seeds.py "$OUT_SEEDS" --out docs/experiments/ablation_seeds.md
fi
