# Framed on the parts: a heap of 20-30 industrial parts, mostly bare metal, at the table
# centre, seen from 0.3-0.5 m from its centroid looking down at it, each view backed off until
# every part is at least 0.33 m away (beyond the D415's 0.3 m minimum range: without that, 17%
# of the part holes were the heap's top too near to measure, and 69% of the fills' error), 4
# views at a quarter of the D415's 1280x720 colour resolution, degraded by the parametric
# artifact model. Parts are about 30% of the valid ground-truth pixels (demo.yaml: 4%), see
# bench/results/framing.md. Keys are those of synth.render.SynthConfig.
#
# Training families: 12 of the 16 industrial ones. Held out for evaluation on unseen objects
# (configs/synth/pile_heldout.yaml, this file with only those families): hex_bolt, spur_gear,
# pipe_tee, bearing_ring. Each has kin in training (hex_nut and shaft, flange, pipe_elbow,
# washer), so the held-out set tests new shapes, not a new kind of object.
name: pile
val_fraction: 0.2
scene:
  tables: [white, blue, metal]
  textures:
    probability: 0.0   # plain tables: no random textures
  parts:
    families: [l_bracket, hex_nut, washer, flange, shaft, u_bracket, keyed_shaft, pipe_elbow,
               channel, hole_plate, hinge, hex_key]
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
