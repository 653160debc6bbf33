# The embedded default batch of `make demo`: metal parts on white, blue and metal-sheet
# tables, 4 views each at a quarter of the D415's 1280x720 colour resolution, degraded by
# the parametric artifact model. Keys are those of synth.render.SynthConfig.
name: demo
val_fraction: 0.2
scene:
  tables: [white, blue, metal]
  textures:
    probability: 0.0   # plain tables: no random textures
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
    levels: {bright: 1.0}   # every scene at the bright level
    hdri_probability: 0.0   # uniform ambient world light, no HDRI
render:
  samples: 16
  denoise: true
artifacts:
  model: parametric
