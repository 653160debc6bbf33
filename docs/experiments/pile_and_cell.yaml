# Experiment (docs/experiments.md, "On real sensors: training in a robot cell"): the shipped
# network's config (configs/train/learning.yaml) trained half on the 60 pile scenes and half on
# 60 scenes of configs/synth/cell.yaml (the same heaps in a room, seen from 0.8-1.6 m), both
# re-degraded online; the best checkpoint is still chosen on the pile's val part holes
# (val_weight 0 for the cell). Run from the repository root, with runs/pile60 and runs/cell60:
#   synth render --config configs/synth/cell.yaml --out runs/cell60 --scenes 60 --seed 1000 --workers 2
#   model train --config docs/experiments/pile_and_cell.yaml --out R \
#     --set optim.steps=1000 eval.every=250 tensorboard=false log_every=100
# Otherwise configs/train/learning.yaml as of 2026-12-22.
seed: 0
log_every: 50
checkpoint_every: 200
threads: 1
model:
  encoder: resnet18
  width: 0.375
  unet: true
  residual: true
  inputs: [rgb, depth, mask]
  fill: joint_bilateral
  upsampling: bilinear
  early_feedback: false
optim:
  steps: 1000
  batch_size: 8
  lr: 0.003
  weight_decay: 0.0001
  warmup_steps: 20
loss: {criterion: huber, huber_delta_m: 0.002, hole_share: 0.8, part_weight: 2.5}
data:
  sources:
    - {path: runs/pile60, domain: synthetic, redegrade: true}
    - {path: runs/cell60, domain: cell, redegrade: true, val_weight: 0.0}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1}
eval: {region: parts_holes, max_frames: 32}
