# Experiment (docs/experiments.md, "On real sensors: the fill and the artifact model"): the shipped
# network's config (configs/train/learning.yaml) trained on the 60 pile scenes re-degraded online
# with the artifact parameters tuned to the 7-Scenes Kinect frames (synth tune, docs/experiments/
# tune_7scenes/tuned.yaml) instead of the pile's own. Run from the repository root:
#   model train --config docs/experiments/pile_kinect_tuned.yaml --out R \
#     --set optim.steps=1000 eval.every=250 tensorboard=false log_every=100
# Otherwise configs/train/learning.yaml as of 2026-12-22 (data.redegrade: true becomes the source's own).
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
    - {path: runs/pile60, redegrade: true, redegrade_config: docs/experiments/tune_7scenes/tuned.yaml}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1}
eval: {region: parts_holes, max_frames: 32}
