# Ma & Karaman (ICRA 2018) preset: ResNet-18 encoder, up-projection decoder, no skips,
# RGB + raw depth in (no fill, no mask), depth out, L1 (their best loss). Their optimiser: SGD,
# lr 0.01, momentum 0.9, weight decay 1e-4, lr x0.2 every 5 epochs (here every 100 steps).
# Absolute depth in metres (no per-sample centring) and the plain masked mean, as theirs.
seed: 0
log_every: 20
checkpoint_every: 100
optim: {optimizer: sgd, steps: 500, batch_size: 8, lr: 0.01, momentum: 0.9, weight_decay: 0.0001,
  schedule: step, step_every: 100, step_gamma: 0.2, warmup_steps: 0}
model:
  encoder: resnet18
  inputs: [rgb, depth]
  fill: none
  residual: false
  upsampling: upproj
  unet: false
  early_feedback: false
  rgb_head: false
  decoder_channels: [256, 128, 64, 32, 16]
  depth_unit_m: 1.0
  depth_centre: false
loss: {criterion: l1, w_pred: 1.0, hole_share: null}
data:
  augment: {hflip: true, crop_hw: [128, 160]}
