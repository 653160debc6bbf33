# Experiment (docs/experiments.md, "On real sensors: two fills, their mean, and a gate between
# them"): the shipped network's config (configs/train/learning.yaml) with a pair of fills
# (nearest and joint bilateral in, a per-pixel gate between them, the `spread` input) and
# another pile frame's holes laid over half the samples (augment.transfer_holes). Two seeds,
# 1000 steps on 60 pile scenes: pile val part holes 9.07 / 8.82 mm (shipped 9.07 / 9.19), lower
# than the shipped network on 9 of 10 real rows in both seeds. Run from the repository root:
#   model train --config docs/experiments/pile_pair_transfer_holes.yaml --data runs/pile60 \
#     --out R --set optim.steps=1000 eval.every=250 tensorboard=false log_every=100 [seed=1]
# Otherwise configs/train/learning.yaml as of 2026-12-22. Not made the default: on the learning
# bench (bench/learning.py --config this file, 10 minutes, 3 seeds, AMD EPYC;
# docs/experiments/learning_epyc/) its part holes are level with the shipped config's (8.95 /
# 7.58 mm against 8.95 / 7.47) and the parts 9-10% worse: it hardly corrects measured pixels
# (so does the pair without transfer holes, seed 0; docs/experiments.md).
seed: 0
log_every: 50
checkpoint_every: 200
threads: 1
model:
  encoder: resnet18
  width: 0.375
  unet: true
  residual: true
  inputs: [rgb, depth, mask, spread]
  fill: nearest|joint_bilateral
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
  redegrade: true
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1, transfer_holes: 0.5}
eval: {region: parts_holes, max_frames: 32}
