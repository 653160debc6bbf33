# A few steps, for tests and smoke checks.
log_every: 1
checkpoint_every: 2
optim:
  steps: 3
  batch_size: 2
  warmup_steps: 1
