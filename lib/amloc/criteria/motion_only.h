// The motion-only bundle adjustment problem of one camera pose against fixed
// 3D points, on Ceres: the literal covariance path of the covariance-based
// criteria (ceres::Covariance on the problem, compared with the analytic
// inverse Fisher information of fisher.h), and the pose refinement of the
// localization trials.
//
// Parametrisation (identical to fisher.h, so the tangent spaces match):
//   block 1: q_world_from_cam, 4 doubles in Eigen storage order (x, y, z, w),
//            on LeftQuaternionManifold: q <- Exp(delta_theta) * q, delta_theta
//            in rad, world frame;
//   block 2: c, the camera centre in world (m), Euclidean.
// Tangent order of the returned 6x6 covariance: [delta_theta, delta_c].
//
// Residual of observation f (autodiff, independent of fisher.cc's analytic
// Jacobians): r_f = sqrt(w_f) L_f^T (pi(R^T (X_f - c)) - x_f), with
// Sigma_f^-1 = L_f L_f^T, Sigma_f = sigma^2 I + J_point Sigma_point J_point^T
// frozen at the linearisation pose, so that J^T J = I of fisher.h.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/criteria/fisher.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"

namespace amloc {

// One 2D-3D correspondence for the motion-only problem.
struct PoseObservation {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  // Inverse of Sigma_f (px^-2), already multiplied by the weight w_f.
  Eigen::Matrix2d information = Eigen::Matrix2d::Identity();
};

// The correspondences fisher.h would use at `world_from_cam`: every visible
// point with its exact projection as the pixel and w_f Sigma_f^-1.
std::vector<PoseObservation> VisibleObservations(const Map& map, const Camera& camera,
                                                 const Rigid3d& world_from_cam,
                                                 const FisherOptions& options,
                                                 const PointWeightFn& weight = {});

struct MotionOnlyCovarianceOptions {
  // Ceres covariance algorithm: true = DENSE_SVD (robust, reports rank
  // deficiency through min_reciprocal_condition_number), false = SPARSE_QR.
  bool dense_svd = true;
  // Smallest reciprocal condition number accepted (Ceres' option).
  double min_reciprocal_condition_number = 1e-14;
  int num_threads = 1;
};

// ceres::Covariance of the pose block of the motion-only problem built from
// `observations` at `world_from_cam` (6x6, tangent order [delta_theta,
// delta_c]). nullopt when there are fewer than 3 observations (fewer than 6
// residuals) or Ceres reports the problem rank deficient.
std::optional<Matrix6d> MotionOnlyCovariance(const Camera& camera,
                                             const Rigid3d& world_from_cam,
                                             const std::vector<PoseObservation>& observations,
                                             const MotionOnlyCovarianceOptions& options = {});

struct MotionOnlyRefineOptions {
  enum class Loss { kNone, kHuber, kCauchy };
  // Robust loss on the whitened residual: Huber (outliers keep a bounded,
  // non-vanishing influence) or Cauchy (influence decays like 1/r, for
  // matches that still contain gross outliers).
  Loss loss = Loss::kHuber;
  // Loss scale (whitened units: px when sigma = 1 px).
  double loss_scale = 2.0;
  int max_iterations = 50;
  double function_tolerance = 1e-10;
  double gradient_tolerance = 1e-12;
  double parameter_tolerance = 1e-12;

  std::string Check() const;
};

struct MotionOnlyRefineSummary {
  bool converged = false;  // Ceres reported usable solution
  int iterations = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
};

// Refines `world_from_cam` in place (Levenberg-Marquardt, dense QR).
MotionOnlyRefineSummary RefinePoseMotionOnly(const Camera& camera,
                                             const std::vector<PoseObservation>& observations,
                                             const MotionOnlyRefineOptions& options,
                                             Rigid3d* world_from_cam);

}  // namespace amloc
