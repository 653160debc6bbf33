# Experiment (docs/experiments.md, "On real sensors: fine-tuning the shipped network on real
# frames without truth"), the control: finetune_selfsup_g1.yaml without its real source, so the
# shipped network trained on for 300 more steps on the 60 pile scenes alone (what fine-tuning
# itself does to the parts and to the real rows, without real frames).
#   model train --config docs/experiments/finetune_pile_only.yaml --out R --device cpu \
#     --set tensorboard=false
seed: 0
init_from: runs/ref/shipped/checkpoints/best.pt
log_every: 50
checkpoint_every: 100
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
  steps: 300
  batch_size: 8
  lr: 0.001
  weight_decay: 0.0001
  warmup_steps: 20
loss: {criterion: huber, huber_delta_m: 0.002, hole_share: 0.8, part_weight: 2.5}
data:
  sources:
    - {path: runs/pile60, domain: synthetic, redegrade: true}
  workers: 1
  augment: {hflip: true, crop_hw: [128, 160], color_jitter: 0.1}
eval: {every: 100, region: parts_holes, max_frames: 32}
