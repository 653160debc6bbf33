# Tuned by synth tune (metaldepth 0.1.0) on /work/data/real/sevenscenes_fused, starting from configs/synth/pile.yaml;
# report: tuned_report.md. Distance 0.1515 -> 0.0752.
name: pile
scene:
  parts:
    families:
    - l_bracket
    - hex_nut
    - washer
    - flange
    - shaft
    - u_bracket
    - keyed_shaft
    - pipe_elbow
    - channel
    - hole_plate
    - hinge
    - hex_key
    count:
    - 20
    - 30
    materials:
    - steel
    - aluminium
    - chrome
    - brass
    - copper
    - brushed_stainless
    - zinc_plated
    - black_oxide
    - painted
    - painted_metal
    spread_m: 0.25
    cad_folder: ''
    cad_units_m: 0.001
    clutter: 1.0
    pile_radius_m: 0.25
  rig:
    views: 4
    distance_m:
    - 0.3
    - 0.5
    elevation_deg:
    - 50.0
    - 80.0
    azimuth_jitter_deg: 10.0
    target_jitter_m: 0.01
    target: parts
    min_range_m: 0.33
    width: 320
    height: 180
  lighting:
    count:
    - 1
    - 2
    power_w:
    - 3.0
    - 20.0
    height_m:
    - 0.9
    - 1.6
    size_m:
    - 0.2
    - 0.6
    ambient:
    - 0.05
    - 0.4
    levels:
      bright: 1.0
    dark_power_scale: 0.2
    dark_ambient_scale: 0.2
    hdri_probability: 0.0
    hdris:
    - city.exr
    - courtyard.exr
    - forest.exr
    - interior.exr
    - night.exr
    - studio.exr
    - sunrise.exr
    - sunset.exr
    hdri_strength:
    - 0.1
    - 0.5
    hdri_rotation_deg:
    - 0.0
    - 360.0
  tables:
  - white
  - blue
  - metal
  table_size_m:
  - 1.2
  - 0.8
  textures:
    kinds:
    - noise
    - checker
    - brushed
    - voronoi
    scale_per_m:
    - 3.0
    - 40.0
    probability: 0.0
  protocol:
    enabled: false
    poses: 4
  sensor: d415
render:
  samples: 16
  denoise: true
  device: CPU
  threads: 0
  max_bounces: 4
  filter_width: 1.5
artifacts:
  model: parametric
  parametric:
    min_depth_m: 0.3
    max_depth_m: 6.0
    stereo_occlusion: true
    projector_occlusion: true
    occlusion_tolerance_px: 0.5
    edge_threshold_rel: 0.04
    edge_band_px: 0.02410086494369912
    edge_band_jitter: 0.8
    flying_pixel_fraction: 0.6644626340600761
    specular_lobe_deg: 8.0
    specular_lobe_per_roughness_deg: 40.0
    specular_dropout: 0.9
    smooth_metal_dropout: 0.2
    smooth_metal_roughness: 0.5
    grazing_start_deg: 70.43905120600465
    grazing_full_deg: 63.73639906920708
    grazing_max_dropout: 0.01130786824062363
    dropout_blob_px: 4.517483451174945
    dent_weight: 0.5
    dent_max_roughness: 0.3
    dent_max_distance_m: 0.15
    disparity_noise_px: 0.06796633676286573
    disparity_offset_px: 0.007193242343863648
    blob_noise_px: 0.0900138926980561
    blob_noise_scale_px: 16.0
    subpixel_px: 0.03125
    ir_width_px: 1280
    postprocess:
      spatial: false
      spatial_alpha: 0.5
      spatial_delta_m: 0.0257
      spatial_iterations: 2
      hole_filling: none
  active_stereo:
    camera: ''
    ir_width: 0
    spp: 16
    variant: auto
    max_depth: 4
    ambient_bright: 0.03
    ambient_dark: 0.003
    materials:
      albedo_floor: 0.25
      albedo_gain: 0.65
      lambertian_roughness: 0.9
    match:
      min_disparity_px: 0
      num_disparities: 128
      block_px: 9
      p1: 8.0
      p2: 32.0
      uniqueness_pct: 10
      lr_max_diff_px: 1
      texture_threshold: 4.0
      speckle_window_px: 100
      speckle_range_px: 2
      refine_iterations: 1
      subpixel_px: 0.03125
      mode: sgbm_3way
    threads: 0
val_fraction: 0.2
