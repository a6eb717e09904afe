# Reference ablation (committed results in notebooks-data/ablation/).
# Sized to finish in a few minutes on 2 cores:
#   amloc ablate experiments/ablation/reference.yaml -o notebooks-data/ablation
#   /usr/bin/python3 experiments/ablation/plot.py notebooks-data/ablation
name: reference
seed: 2014

# Covariance-based criteria: 1 px pixel noise, BA point covariances when present.
fisher:
  pixel_sigma: 1.0
  use_point_covariance: true

# Everything except the (slow, numerically identical) Ceres covariance path is
# evaluated for every pose; t_opt_ceres is listed too so its cost is measured.
criteria: [quality, likelihood, d_opt, e_opt, t_opt, t_opt_position, t_opt_rotation,
           d_opt_expected, e_opt_expected, t_opt_expected, t_opt_ceres]

trials:
  repetitions: 6
  pixel_noise: 1.0
  outlier_share: 0.2
  min_inliers: 15
  max_position_error: 0.05     # m
  max_rotation_error_deg: 1.0
  start: prior                 # a tracker: the previous pose is the motion prior
  true_recognition: default    # cos^2, S0 = [0.2, 0.35, 1.3, 2.0] (not the measure's model)

scenes:
  - name: sparse-1
    synth: {seed: 1, texture: sparse, sparse_density: 10, pixel_noise: 0.5, point_noise: 0.01,
            pose_noise_translation: 0.005, pose_noise_rotation: 0.002}
  - name: sparse-2
    synth: {seed: 2, texture: sparse, sparse_density: 10, pixel_noise: 0.5, point_noise: 0.01,
            pose_noise_translation: 0.005, pose_noise_rotation: 0.002, yaw_offset: 1.57}
  - name: rich-1
    synth: {seed: 1, texture: rich, rich_density: 30, pixel_noise: 0.5, point_noise: 0.01,
            pose_noise_translation: 0.005, pose_noise_rotation: 0.002}
  - name: rich-2
    synth: {seed: 2, texture: rich, rich_density: 30, pixel_noise: 0.5, point_noise: 0.01,
            pose_noise_translation: 0.005, pose_noise_rotation: 0.002, yaw_offset: 1.57}

query_sets:
  - name: table1
    type: table1
    keyframe: all
    step_deg: 3
    max_deg: 90
    loss_success_rate: 0.5
  - name: around
    type: around_keyframes
    count: 32
    translation_sigma: 0.4
    rotation_sigma_deg: 15
  - name: grid
    type: candidate_grid
    keyframe: last
    xyz_step: 0.6
    xyz_range: 0.6
    yaw_step: 0.3
    yaw_range: 0.3
