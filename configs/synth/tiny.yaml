# A seconds-long batch for tests and smoke checks: 4 tiny views, few samples.
name: tiny
val_fraction: 0.5
scene:
  parts:
    count: [1, 2]
  rig:
    views: 4
    width: 64
    height: 36
render:
  samples: 2
  denoise: false
