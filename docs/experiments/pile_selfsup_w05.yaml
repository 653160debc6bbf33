# Experiment (docs/experiments.md, "On real sensors: real frames without truth, by hole
# transfer"): the shipped network's config (configs/train/learning.yaml) trained on the 60 pile
# scenes (re-degraded online) and on real frames of four sensors without ground truth
# (7-Scenes Kinect, D435, SUN RGB-D, TUM: their own depth as depth_gt, every sample given the
# holes of another of them, moved), weight 0.5 against the pile's 1. Score it by hole transfer only on
# the other sensors (NYU, Redwood, D415, Kinect v2, ARKit): these four's depth was its target.
#   .venv/bin/python bench/real_set.py --samples ../shared/realdata-samples --out runs/real
#   .venv/bin/python bench/real_selfsup_set.py --imported runs/real/imported \
#     --sensors sevenscenes d435 sun tum --out runs/selfsup_g1
#   model train --config docs/experiments/pile_selfsup_w05.yaml --out R --device cpu \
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
    - {path: runs/selfsup_g1, domain: real, weight: 0.5, val_weight: 0.0, transfer_holes: 1.0}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1}
eval: {region: parts_holes, max_frames: 32}
