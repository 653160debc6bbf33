# Experiment (docs/experiments.md, "On real sensors: real frames without truth, by hole
# transfer", the other fold): as pile_selfsup_w05.yaml, with the real frames of the other five
# sensors (NYU, Redwood, D415, Kinect v2, ARKit: their own depth as depth_gt, every sample given
# the holes of another of them, moved), weight 0.5 against the pile's 1. Score it by hole
# transfer only on the four sensors it never saw (7-Scenes, D435, SUN RGB-D, TUM) and on
# 7-Scenes fused truth.
#   .venv/bin/python bench/real_set.py --samples ../shared/realdata-samples --out runs/real
#   .venv/bin/python bench/real_selfsup_set.py --imported runs/real/imported \
#     --sensors nyu redwood d415 kinect_v2 arkit --out runs/selfsup_g2
#   model train --config docs/experiments/pile_selfsup_g2_w05.yaml --out R --device cpu \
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
    - {path: runs/selfsup_g2, domain: real, weight: 0.5, val_weight: 0.0, transfer_holes: 1.0}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1}
eval: {region: parts_holes, max_frames: 32}
