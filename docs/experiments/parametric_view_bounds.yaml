# Experiment (docs/experiments.md, "On real sensors: the left band a stereo camera cannot
# match"): the parametric artifact model as the pile was made with (every default) plus the
# holes where either IR imager does not see the surface (stereo_view_bounds), for the pile's
# online re-degradation (a source's redegrade_config; docs/experiments/real_loso.sh PILE_DEGRADE).
stereo_view_bounds: true
