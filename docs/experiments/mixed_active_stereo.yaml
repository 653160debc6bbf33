# The mixed run of docs/experiments.md ("After issue 1/5"): configs/train/demo.yaml with two
# sources drawn 1:1, the pile batch (re-degraded online by the parametric model) and the
# physically simulated, TSDF-fused batch (kept as rendered), validated on the latter only.
#   model train --config docs/experiments/mixed_active_stereo.yaml --out runs/as16_mixed
# Keys are those of model.train.TrainConfig.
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
  steps: 850
  batch_size: 8
  lr: 0.003
  weight_decay: 0.0001
  warmup_steps: 20
loss: {criterion: huber, huber_delta_m: 0.002, hole_share: 0.8, part_weight: 2.0}
data:
  sources:
    - {path: runs/pile, domain: synthetic, weight: 1, val_weight: 0, redegrade: true}
    - {path: runs/as16_fused, domain: active_stereo, weight: 1, val_weight: 1}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1}
eval: {region: holes, max_frames: 32}
