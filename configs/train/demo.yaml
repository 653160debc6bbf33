# `make demo` training: configs/train/learning.yaml (the network of bench/learning.py) for 4
# minutes of training time on whatever machine runs it (optim.time_budget_s; the cosine decay
# follows the minutes spent, `steps` only has to exceed the steps a run can make), one cosine
# decay. Keys are those of model.train.TrainConfig; the notes below are learning.yaml's.
#
# - model: ResNet-18 encoder at width 0.375 (about a seventh of the full network's compute),
#   U-Net skips, bilinear decoder, residual over the joint-bilateral fill, depth centred per
#   sample and in centimetres, validity mask in.
# - loss: Huber with a 2 mm threshold; holes carry 80% of the prediction term whatever their
#   pixel count, part pixels weigh 2.5x.
# - data: online re-degradation (a fresh parametric draw per sample), 128x160 crops, one loader
#   worker next to one torch thread.
# - eval: the best checkpoint is the one with the lowest MAE on the parts' holes.
# Chosen from measured curves (bench/learning.py, seed 0, AMD EPYC 2 cores): ResNet-18 at full
# width takes ~3.5x as long a step (1.2 against 0.34 s, network alone) and got too few steps
# in 10 minutes; at width 0.5, lr 2e-3 / holes 70% gave 8.74 mm on held-out-scene part holes
# at 10 minutes (799 steps), lr 3e-3 / holes 80% 8.65 mm (934 steps): the difference is within
# what the step count explains. Width 0.375 with part weight 2.5 (3 seeds, Intel Xeon 2 cores,
# docs/experiments.md fourth round): ~1,360 steps in 10 minutes against ~1,000 at width 0.5, part
# holes 0.69x joint bilateral against 0.71x.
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
  steps: 100000
  time_budget_s: 240
  batch_size: 8
  lr: 0.003
  weight_decay: 0.0001
  warmup_steps: 20
loss: {criterion: huber, huber_delta_m: 0.002, hole_share: 0.8, part_weight: 2.5}
data:
  redegrade: true
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1}
eval: {region: parts_holes, max_frames: 32}
