# Evaluation on unseen objects: configs/synth/pile.yaml with only the held-out part families,
# hex_bolt, spur_gear, pipe_tee and bearing_ring, none of which pile.yaml trains on (its 12
# training families: l_bracket, hex_nut, washer, flange, shaft, u_bracket, keyed_shaft,
# pipe_elbow, channel, hole_plate, hinge, hex_key). Everything but name and parts.families is
# pile.yaml's; keep the two in step (tests/synth/test_framing.py checks it). These parts are
# smaller on average (hex bolts most of all), so they cover less of the view than pile.yaml's
# (bench/results/framing.md). Render with another --seed
# than the training batch: the table is drawn first, so the same seed repeats the tables.
# Keys are those of synth.render.SynthConfig.
name: pile_heldout
val_fraction: 0.2
scene:
  tables: [white, blue, metal]
  textures:
    probability: 0.0   # plain tables: no random textures
  parts:
    families: [hex_bolt, spur_gear, pipe_tee, bearing_ring]   # held out of pile.yaml
    count: [20, 30]    # fewer parts leave the far views mostly table
    # 8 of 10 presets are bare metal; painted and painted_metal (flake paint, clear coat).
    materials: [steel, aluminium, chrome, brass, copper, brushed_stainless, zinc_plated,
                black_oxide, painted, painted_metal]
    clutter: 1.0       # every part dropped on the heap (synth.placement.drop_height)
    # Drop points within 0.25 m of the centre: a heap about 0.6 m across and 0.1-0.2 m high.
    # A smaller radius stacks the same parts into a taller, narrower tower (a part keeps a pose
    # that is stable on the table, it is not re-settled on the parts below): less of the view
    # is parts, and more of them are nearer than the sensor's minimum range.
    pile_radius_m: 0.25
    spread_m: 0.25     # unused at clutter 1.0
  rig:
    views: 4
    target: parts               # look at the heap's centroid, not at the table centre below it
    distance_m: [0.3, 0.5]      # from that centroid, then backed off by min_range_m: 0.4-0.6 m
    elevation_deg: [50.0, 80.0]
    target_jitter_m: 0.01
    min_range_m: 0.33          # each view backs off until every part is 0.33 m away or more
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
