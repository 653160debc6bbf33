# Experiment (docs/experiments.md, "On real sensors: tuned on the camera's own frames"): a
# network that never saw a sensor (a leave-one-sensor-out fine-tune, docs/experiments/
# real_loso.sh; init_from is set per sensor by docs/experiments/real_own.sh) fine-tuned 300
# more steps on the pile (weight 1, re-degraded online, half the samples with another pile
# frame's holes) and on that sensor's own frames as they came off it (weight 1), without
# truth: each frame's own depth with every pixel that hole transfer or the fused truth scores
# on it removed, and every pixel that sees such a point from another of its frames
# (bench/real_selfsup_set.py --hide --hide-seen 0.02), every sample given the holes of another of its frames
# (a camera of one frame lends it its own), moved, the loss on the measured depth there.
# Scored by hole transfer on that sensor (bench/real_loso.py), last.pt.
#   docs/experiments/real_own.sh
seed: 0
init_from: runs/loso/d435/checkpoints/best.pt
freeze_norm_stats: true
log_every: 50
checkpoint_every: 100
threads: 1
model:
  encoder: resnet18
  width: 0.375
  unet: true
  residual: true
  inputs: [rgb, depth, mask, spread]
  fill: nearest|joint_bilateral|colorization
  upsampling: bilinear
  early_feedback: false
optim:
  steps: 300
  batch_size: 8
  lr: 0.001
  weight_decay: 0.0001
  warmup_steps: 20
loss: {criterion: huber, huber_delta_m: 0.002, hole_share: 0.8, part_weight: 2.5}
data:
  sources:
    - {path: runs/pile60, domain: synthetic, redegrade: true}
    - {path: runs/own/sets/d435, domain: real, weight: 1.0, val_weight: 0.0, transfer_holes: 1.0}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1, transfer_holes: 0.5}
eval: {every: 100, region: parts_holes, max_frames: 32}
