#!/usr/bin/env bash
# Small-scale version of the paper's Table 2 (docs/experiments.md): Ma & Karaman with their own
# hyperparameters, Ma & Karaman after an Optuna search, ours after the same search (same
# trials, steps, seed, search space and data for both models).
#
# PRESET=learning (default): ours is the shipped network (configs/train/learning.yaml), every
# run 400 steps of batch 4 on 96x128 crops, 2 trials, scored on holes (85% real, 15% NYUv2).
# (Ma & Karaman's full-width ResNet-18 at batch 8 on 128x160 took over 5 s a step on the
# 2-core EPYC under load: 300 steps x 3 trials did not fit a session.)
# PRESET=target: the shipped network and Ma & Karaman trained on the target alone (the
# physically simulated, TSDF-fused split; no NYUv2 stand-in, which under BatchNorm keeps the
# residual at its fill), 600 steps of batch 8 on 96x128 crops, 2 trials, scored on holes.
# PRESET=ours: the first version of this table (the paper's full model, configs/train/ours.yaml,
# 150 steps of batch 4 on 96x128, 4 trials), whose residual runs never left their nearest fill.
set -euo pipefail
REAL=${REAL:-/work/runs/as16_fused}
NYU=${NYU:-/work/runs/nyu_standin}
PRESET=${PRESET:-learning}
BIN=.venv/bin
SOURCES="data.sources=[{path: $REAL, domain: real, weight: 1, val_weight: 0.85}, {path: $NYU, domain: nyuv2, weight: 1, val_weight: 0.15}]"
if [ "$PRESET" = target ]; then
  OUT=${OUT:-/work/runs/experiments/table2_target}
  STEPS=${STEPS:-600}
  TRIALS=${TRIALS:-2}
  SOURCES="data.sources=[{path: $REAL, domain: real, weight: 1, val_weight: 1}]"
  COMMON=(optim.batch_size=8 "data.augment.crop_hw=[96,128]" eval.every=100 eval.max_frames=12
          eval.region=holes tensorboard=false log_every=50 data.redegrade=false "$SOURCES")
  PRESET=learning
elif [ "$PRESET" = learning ]; then
  OUT=${OUT:-/work/runs/experiments/table2_learning}
  STEPS=${STEPS:-400}
  TRIALS=${TRIALS:-2}
  COMMON=(optim.batch_size=4 "data.augment.crop_hw=[96,128]" eval.every=100 eval.max_frames=12
          eval.region=holes tensorboard=false log_every=50 data.redegrade=false "$SOURCES")
else
  OUT=${OUT:-/work/runs/experiments/table2}
  STEPS=${STEPS:-150}
  TRIALS=${TRIALS:-4}
  COMMON=(optim.batch_size=4 "data.augment.crop_hw=[96,128]" eval.every=50 eval.max_frames=12
          tensorboard=false log_every=50 "$SOURCES")
fi
$BIN/model train --config configs/train/ma_karaman.yaml --out "$OUT/ma_karaman_own" --device cpu \
  --set optim.steps=$STEPS "${COMMON[@]}"
for preset in ma_karaman "$PRESET"; do
  $BIN/model tune-hparams --config configs/train/$preset.yaml --out "$OUT/tune_$preset" \
    --trials "$TRIALS" --steps "$STEPS" --seed 0 --device cpu --set "${COMMON[@]}"
done
