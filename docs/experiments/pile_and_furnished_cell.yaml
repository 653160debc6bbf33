# Experiment (docs/experiments.md, "On real sensors: a per-sample depth unit, GroupNorm,
# furniture, longer runs"): docs/experiments/pile_and_cell.yaml with the cell's rooms furnished (3-6 boxes
# on the floor against the walls, scene.room.furniture) and the per-sample depth unit
# (model.depth_reference_m 0.5). Run from the repository root, with runs/pile60 and runs/cellf60:
#   synth render --config configs/synth/cell.yaml --out runs/cellf60 --scenes 60 --seed 2000 \
#     --workers 2 --set scene.room.furniture=[3,6]
#   model train --config docs/experiments/pile_and_furnished_cell.yaml --out R \
#     --set eval.every=250 tensorboard=false log_every=100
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
  depth_reference_m: 0.5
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
    - {path: runs/cellf60, domain: cell, redegrade: true, val_weight: 0.0}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1}
eval: {region: parts_holes, max_frames: 32}
