# The network of bench/learning.py and of `make demo`: a residual U-Net sized for a 2-core CPU
# (ResNet-18 at half width), trained on the parts' holes. Keys are those of model.train.TrainConfig.
#
# - model: ResNet-18 encoder at width 0.5 (about a quarter of the full network's compute),
#   U-Net skips, bilinear decoder, residual over the joint-bilateral fill, depth centred per
#   sample and in centimetres, validity mask in.
# - loss: Huber with a 2 mm threshold; holes carry 70% of the prediction term whatever their
#   pixel count, part pixels weigh 2x.
# - data: online re-degradation (a fresh parametric draw per sample), 128x160 crops, one loader
#   worker next to one torch thread.
# - eval: the best checkpoint is the one with the lowest MAE on the parts' holes.
seed: 0
log_every: 50
checkpoint_every: 200
threads: 1
model:
  encoder: resnet18
  width: 0.5
  unet: true
  residual: true
  inputs: [rgb, depth, mask]
  fill: joint_bilateral
  upsampling: bilinear
  early_feedback: false
optim:
  steps: 1000
  batch_size: 8
  lr: 0.002
  weight_decay: 0.0001
  warmup_steps: 20
loss: {criterion: huber, huber_delta_m: 0.002, hole_share: 0.7, part_weight: 2.0}
data:
  redegrade: true
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1}
eval: {region: parts_holes, max_frames: 32}
