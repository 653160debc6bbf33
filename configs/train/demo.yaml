# `make demo` training: the masked residual U-Net (ResNet-18, U-Net skips, validity mask,
# residual over the nearest fill), masked L1, AdamW with cosine decay, on the CPU in minutes.
# Keys are those of model.train.TrainConfig.
seed: 0
hflip: true
crop_hw: [128, 160]
log_every: 20
checkpoint_every: 100
model:
  encoder: resnet18
  unet: true
  residual: true
  use_mask: true
optim:
  steps: 500
  batch_size: 8
  lr: 0.0003
  weight_decay: 0.0001
  warmup_steps: 20
