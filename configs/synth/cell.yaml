# A robot cell: the heap of configs/synth/pile.yaml (same parts, materials, lighting and
# artifact model) on its table in a room (floor and four walls, synth.sampler.RoomConfig, with
# the table's surface), seen from 0.8-1.6 m at 25-55 degrees elevation: the table's edges, the
# floor and walls behind it give depth edges and surfaces 1-4 m away, as in real rooms and
# table-top captures. Keys are those of synth.render.SynthConfig.
name: cell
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
    distance_m: [0.8, 1.6]      # from that centroid: the heap, the table's edges and the room
    elevation_deg: [25.0, 55.0]
    target_jitter_m: 0.01
    min_range_m: 0.33          # each view backs off until every part is 0.33 m away or more
    width: 320
    height: 180
  room:
    probability: 1.0            # every scene in a room: floor and 4 walls, the table's surface
    floor_drop_m: [0.7, 0.9]
    wall_gap_m: [0.2, 1.5]
    height_m: 2.0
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
