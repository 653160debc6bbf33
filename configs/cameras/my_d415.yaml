# A camera model of your own: start from a preset and change what differs (fields of
# synth.camera_models.StereoCameraModel; nested sections are merged field by field).
# Use it with `synth render --set scene.sensor=configs/cameras/my_d415.yaml`.
base: d415
name: my_d415
baseline_m: 0.0550         # from your unit's calibration (rs-enumerate-devices -c)
ir_hfov_deg: 70.0
pattern:
  dots: 6000
  seed: 7
response:
  bits: 10
  exposure_target: 0.15
