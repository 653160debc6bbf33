# synth tune settings (keys of synth.tune.TuneConfig): which parameters of the parametric
# model to fit, within which bounds, how hard to search, and the statistics compared.
params: [edge_band_px, flying_pixel_fraction, specular_dropout, smooth_metal_dropout,
         smooth_metal_roughness, grazing_start_deg, grazing_full_deg, grazing_max_dropout,
         dropout_blob_px,
         disparity_noise_px, disparity_offset_px, blob_noise_px]
bounds: {}            # e.g. {edge_band_px: [0.5, 4.0]}; defaults in synth.tune.TUNABLE
seed: 0
maxiter: 15           # differential-evolution generations
popsize: 6            # population per parameter
max_frames: 48        # target frames used, evenly spaced (0 = all)
split: ""             # only this split of the target ("" = all)
assume_metallic: 0.0  # for frames without material passes (real captures)
assume_roughness: 0.5
stats:
  min_count: 200
  error_weight: 1.0
  error_scale_mm_per_m2: 20.0
