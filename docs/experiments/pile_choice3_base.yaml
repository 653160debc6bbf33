# Experiment (docs/experiments.md, "On real sensors: the choice's base, a fourth fill, a base term"):
# the choice of three with transfer holes (pile_choice3_transfer_holes.yaml) plus the base term
# (loss.w_base: 0.5): the softmax mix of the three fills, before the correction, is scored
# by the prediction term too, so the choice learns to pick the fill nearest the truth on its
# own. Run from the repository root:
#   model train --config docs/experiments/pile_choice3_base.yaml --data runs/pile60 \
#     --out R --set optim.steps=1000 eval.every=250 tensorboard=false log_every=100 [seed=1]
#   .venv/bin/python bench/real_base.py --sets runs/real --checkpoint R/checkpoints/best.pt
# Otherwise pile_choice3_transfer_holes.yaml.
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
  fill: nearest|joint_bilateral|colorization
  upsampling: bilinear
  early_feedback: false
optim:
  steps: 1000
  batch_size: 8
  lr: 0.003
  weight_decay: 0.0001
  warmup_steps: 20
loss: {criterion: huber, huber_delta_m: 0.002, hole_share: 0.8, part_weight: 2.5, w_base: 0.5}
data:
  redegrade: true
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1, transfer_holes: 0.5}
eval: {region: parts_holes, max_frames: 32}
