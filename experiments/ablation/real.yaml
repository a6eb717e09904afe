# Real COLMAP maps from ../shared/datasets (each map is its own truth).
# COLMAP maps have no metric scale: the trial thresholds are in map units,
# chosen as ~1.3% of the median scene depth (~11 units), the same share as
# 5 cm at the synthetic room's ~4 m.
#   amloc ablate experiments/ablation/real.yaml -o out/real
name: real
seed: 2014
criteria: [quality, likelihood, d_opt, e_opt, t_opt, t_opt_position, t_opt_rotation,
           d_opt_expected, e_opt_expected, t_opt_expected]
trials:
  repetitions: 6
  pixel_noise: 1.0
  outlier_share: 0.2
  min_inliers: 15
  max_position_error: 0.15   # map units
  max_rotation_error_deg: 1.0
  start: prior
  prior_translation_sigma: 0.05
  true_recognition: default
scenes:
  - name: ar-colmap-7
    map: ../../../shared/datasets/colmap/ar-colmap-7
  - name: table-14
    map: ../../../shared/datasets/colmap/table-14
query_sets:
  - name: table1
    type: table1
    keyframe: middle
    step_deg: 3
    max_deg: 90
  - name: around
    type: around_keyframes
    count: 24
    translation_sigma: 0.5
    rotation_sigma_deg: 10
