# The demo batch with the physically based active-stereo simulator in place of the parametric
# model: each view's IR pair is rendered in Mitsuba under the D415's dot projector at
# 640x360 (half the native IR resolution) and matched with SGBM; ir_left.png / ir_right.png
# are written next to the frame. About 1.6 s of IR work per view on 2 CPU cores, on top of
# the Blender render. Keys are those of synth.render.SynthConfig.
name: active_stereo
val_fraction: 0.2
scene:
  sensor: d415          # camera model: d415, d435 or a YAML file (synth.camera_models)
  tables: [white, blue, metal]
  textures:
    probability: 0.0
  parts:
    families: [l_bracket, hex_nut, washer, flange, shaft]
    count: [3, 6]
    materials: [steel, aluminium, chrome, brass, copper, painted]
    spread_m: 0.14
  rig:
    views: 4
    distance_m: [0.55, 0.8]
    elevation_deg: [45.0, 70.0]
    width: 320
    height: 180
  lighting:
    count: [1, 2]
    power_w: [3.0, 20.0]
    ambient: [0.05, 0.4]
    levels: {bright: 1.0, dark: 1.0}
    hdri_probability: 0.0
render:
  samples: 16
  denoise: true
artifacts:
  model: active_stereo
  active_stereo:
    camera: ""          # "" = the scene's sensor
    ir_width: 640
    spp: 16
    ambient_bright: 0.03
    ambient_dark: 0.003
