# Ablation (network), after the paper's ablation table: -depth_centre: the depth input absolute (centimetres from the camera), not centred per sample.
# Decremental from the shipped network (configs/train/learning.yaml); keys are those of
# model.train.TrainConfig; every run of the set shares the training budget (--steps).
seed: 0
log_every: 50
checkpoint_every: 200
threads: 1
model:
  encoder: resnet18
  width: 0.375
  depth_centre: false
  unet: true
  residual: true
  inputs: [rgb, depth, mask]
  fill: joint_bilateral
  upsampling: bilinear
  early_feedback: false
optim: {steps: 1000, batch_size: 8, lr: 0.003, weight_decay: 0.0001, warmup_steps: 20}
loss: {criterion: huber, huber_delta_m: 0.002, hole_share: 0.8, part_weight: 2.5}
data:
  redegrade: true
  workers: 1
  augment:
    hflip: true
    crop_hw: [128, 160]
    color_jitter: 0.1
eval: {region: parts_holes, max_frames: 32}
