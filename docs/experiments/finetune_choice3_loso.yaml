# Experiment (docs/experiments.md, "On real sensors: leave one sensor out"): finetune_choice3_g2.yaml
# with the real frames of every sensor but one (docs/experiments/real_loso.sh writes the set of
# each held-out sensor to runs/loso/sets/<sensor> and passes it as the second source with
# --set data.sources=[...]; the path below is 7-Scenes held out). From the network of
# pile_choice3_transfer_holes.yaml (nearest, joint bilateral and colorization under a per-pixel
# softmax; 1000 steps on the 60 pile scenes), 300 more steps at a third of its learning rate,
# BatchNorm statistics frozen, on the pile (weight 1, re-degraded online, half the samples with
# another pile frame's holes) and on the real frames of the 8 other sensors (their own depth as
# depth_gt, every sample given the holes of another of them, moved), weight 0.5. Each run is
# scored by hole transfer only on the sensor it never saw (bench/real_loso.py).
#   docs/experiments/real_loso.sh
seed: 0
init_from: runs/choice3/checkpoints/best.pt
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
    - {path: runs/loso/sets/sevenscenes, domain: real, weight: 0.5, val_weight: 0.0, transfer_holes: 1.0}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1, transfer_holes: 0.5}
eval: {every: 100, region: parts_holes, max_frames: 32}
