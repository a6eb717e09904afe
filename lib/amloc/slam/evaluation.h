// Trajectory evaluation: absolute trajectory error (ATE) after a Sim(3) or
// SE(3) alignment (Umeyama) and relative pose error (RPE), as in the TUM RGB-D
// benchmark (Sturm et al., IROS 2012).
//
//   Alignment (Umeyama, PAMI 1991, Eq. 40-42): given estimated camera centres
//   p_i and true ones q_i, find s, R, t minimising sum |q_i - (s R p_i + t)|^2:
//     mu_p, mu_q means, Sigma = (1/n) sum (q_i - mu_q)(p_i - mu_p)^T = U D V^T,
//     S = diag(1, 1, det(U V^T)), R = U S V^T,
//     s = trace(D S) / sigma_p^2 (1 for SE(3)), t = mu_q - s R mu_p.
//   ATE_i = |q_i - (s R p_i + t)| (m); reported as RMSE, mean, median, max.
//   RPE over a step of `rpe_delta` associated poses: with aligned estimated
//   poses P_i (world_from_cam, translation s R p_i + t, rotation R R_i) and true
//   poses Q_i,
//     E_i = (Q_i^-1 Q_{i+d})^-1 (P_i^-1 P_{i+d}),
//   RPE_trans = RMSE of |trans(E_i)| (m), RPE_rot = RMSE of angle(E_i) (deg).
//
// Association: each estimated pose is paired with the ground truth at its
// timestamp, linearly interpolated (positions) and slerped (rotations)
// between the two neighbouring ground-truth samples when both are within
// `max_gap_s`; otherwise with the nearest sample within `max_dt_s`; else it is
// left out.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/slam/sequence.h"

namespace amloc::slam {

struct Sim3d {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
};

// dst ~ s R src + t. nullopt for fewer than 3 points or a degenerate
// (collinear for SE(3) is fine; all identical points) configuration.
std::optional<Sim3d> UmeyamaAlignment(const std::vector<Eigen::Vector3d>& src,
                                      const std::vector<Eigen::Vector3d>& dst, bool with_scale);

struct EvalOptions {
  // Sim(3) (monocular, arbitrary scale) or SE(3) (metric) alignment.
  bool with_scale = true;
  double max_dt_s = 0.02;
  double max_gap_s = 0.2;
  int rpe_delta = 1;
  std::string Check() const;
};

struct TrajectoryErrors {
  int num_poses = 0;              // associated pairs
  int num_estimated = 0;
  bool with_scale = true;
  Sim3d alignment;                // truth_from_estimate
  double ate_rmse = 0, ate_mean = 0, ate_median = 0, ate_max = 0;
  double rpe_trans_rmse = 0, rpe_rot_rmse_deg = 0;
  int rpe_pairs = 0;
  double truth_length_m = 0;      // path length of the associated truth
  // Per associated pose: timestamp, aligned estimated centre, true centre, error.
  std::vector<timestamp_t> timestamps;
  std::vector<Eigen::Vector3d> estimated_aligned, truth;
  std::vector<double> ate;
};

// Throws InputError (source "trajectory") when fewer than 3 poses associate.
TrajectoryErrors EvaluateTrajectory(const std::vector<TimedPose>& estimate,
                                    const std::vector<TimedPose>& truth,
                                    const EvalOptions& options);

}  // namespace amloc::slam
