# Experiment (docs/experiments.md, "On real sensors: the choice's base, a fourth fill, a base
# term"): finetune_choice3_g2.yaml with the base term kept (loss.w_base: 0.5), from the network
# of pile_choice3_base.yaml (nearest, joint bilateral and colorization under a per-pixel
# softmax, the softmax mix also scored alone; 1000 steps on the 60 pile scenes) trained on for 300 more steps at a third of its
# learning rate, BatchNorm statistics frozen, on the pile (weight 1, re-degraded online, half
# the samples with another pile frame's holes) and on the real frames of NYU, Redwood, D415, Kinect v2, ARKit
# (their own depth as depth_gt, every sample given the holes of another of them, moved),
# weight 0.5. Score it by hole transfer only on the sensors it never saw: 7-Scenes, D435, SUN RGB-D, TUM (and 7-Scenes fused truth).
#   .venv/bin/python bench/real_set.py --samples ../shared/realdata-samples --out runs/real
#   .venv/bin/python bench/real_selfsup_set.py --imported runs/real/imported \
#     --sensors nyu redwood d415 kinect_v2 arkit --out runs/selfsup_g2
#   model train --config docs/experiments/pile_choice3_base.yaml --data runs/pile60 \
#     --out runs/choice3_base --device cpu --set optim.steps=1000 eval.every=250 tensorboard=false log_every=100
#   model train --config docs/experiments/finetune_choice3_base_g2.yaml --out R --device cpu \
#     --set tensorboard=false
seed: 0
init_from: runs/choice3_base/checkpoints/best.pt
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
loss: {criterion: huber, huber_delta_m: 0.002, hole_share: 0.8, part_weight: 2.5, w_base: 0.5}
data:
  sources:
    - {path: runs/pile60, domain: synthetic, redegrade: true}
    - {path: runs/selfsup_g2, domain: real, weight: 0.5, val_weight: 0.0, transfer_holes: 1.0}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1, transfer_holes: 0.5}
eval: {every: 100, region: parts_holes, max_frames: 32}
