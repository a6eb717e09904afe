// Motion-only bundle adjustment: one camera pose refined against fixed 3D
// points (tracking in the SLAM front end, the pose refinement of the
// localization trials). The project's one pose-only refinement; it uses the
// same reprojection residual and analytic Jacobians as the keyframe BA
// (reprojection.h), with the point and the intrinsics held constant.
//
// Problem (Ceres convention, cost = 1/2 sum):
//   minimise over cam_from_world = (R, t)
//     1/2 sum_i rho( | W_i (pi(R X_i + t) - x_i) |^2 )
// with pi the camera model of `camera` (COLMAP models, geometry/camera.h),
// x_i the observed pixel, W_i a 2x2 square-root information matrix
// (W_i^T W_i = Sigma_i^-1; identity = 1 px; I / sigma for a feature of
// sigma px) and rho the identity, Huber or Cauchy loss on the whitened
// squared error with a scale in whitened units.
//
// Parameter block: the pose as in reprojection.h, (qx, qy, qz, qw, tx, ty, tz)
// of cam_from_world on CreatePoseManifold() (Ceres' EigenQuaternionManifold:
// left perturbation, tangent = half the rotation vector). Levenberg-Marquardt
// with DENSE_QR (6 unknowns).
//
// Rounds (ORB-SLAM's motion-only scheme): with `rounds` > 1 and
// `outlier_chi2` > 0, after each solve every observation is classified by its
// whitened squared error (< outlier_chi2: inlier), and the next round solves
// over the inliers only (an outlier may come back if it fits again).
// Observations behind the camera at the start of a round are left out of it
// (their residual is undefined).
//
// Pose prior (optional, MotionOnlyOptions::prior; e.g. the IMU-propagated
// pose of a visual-inertial tracker): six more residuals, no robust loss,
//   r_rot = D_rot^-1 2 vec(q_E) sign(w_E),  q_E = q_wc q_wc_prior^-1
//           (the rotation error in world axes: x, y tilt, z yaw; D_rot =
//           diag(sigma_tilt, sigma_tilt, sigma_yaw) in radians),
//   r_c   = (c - c_prior) / sigma_centre   (camera centres, metres),
// added to every round. It holds the directions the image leaves loose (a
// distant, roughly planar scene trades yaw for sideways translation) and
// barely moves the others.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/ba/bundle_adjustment.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"

namespace amloc {

struct MotionOnlyObservation {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector2d observed = Eigen::Vector2d::Zero();  // pixel of the camera model
  // W: residual = W (pi - x); W^T W is the information (px^-2).
  Eigen::Matrix2d sqrt_information = Eigen::Matrix2d::Identity();
};

struct MotionOnlyPosePrior {
  Rigid3d cam_from_world;
  double sigma_tilt_rad = 0.01;   // > 0
  double sigma_yaw_rad = 0.01;    // > 0, about the world's z axis
  double sigma_centre_m = 0.05;   // > 0
};

struct MotionOnlyOptions {
  BaLoss loss = BaLoss::kHuber;
  // Loss scale a in whitened units (Huber rho(s) = s for s <= a^2, else
  // 2 a sqrt(s) - a^2; Cauchy rho(s) = a^2 log(1 + s / a^2)).
  double loss_scale = 1.0;
  // Ceres iterations per round and tolerances (Ceres' defaults).
  int max_iterations = 10;
  double function_tolerance = 1e-6;
  double gradient_tolerance = 1e-10;
  double parameter_tolerance = 1e-8;
  // Solve/classify rounds; outlier_chi2 <= 0 disables the classification
  // (every observation stays an inlier, one round suffices).
  int rounds = 1;
  double outlier_chi2 = 0.0;
  // A round with fewer usable observations is not solved (the pose stays).
  int min_observations = 3;
  // Pose prior (see the header); none by default.
  std::optional<MotionOnlyPosePrior> prior;
  // "" if fine.
  std::string Check() const;
};

struct MotionOnlySummary {
  // The last solve returned a usable solution (Ceres); false also when no
  // round had enough observations. The pose is written only when usable.
  bool usable = false;
  int rounds_solved = 0;
  int iterations = 0;  // Ceres iterations (incl. iteration 0) summed over rounds
  double initial_cost = 0.0;  // of the first solve
  double final_cost = 0.0;    // of the last solve
  // Per observation: whitened squared error below outlier_chi2 at the final
  // pose (all 1 when outlier_chi2 <= 0, except behind the camera).
  std::vector<char> inlier;
  int num_inliers = 0;
};

// Refines `cam_from_world` in place.
MotionOnlySummary MotionOnlyBundleAdjust(const Camera& camera,
                                         const std::vector<MotionOnlyObservation>& observations,
                                         const MotionOnlyOptions& options, Rigid3d* cam_from_world);

// |W (pi(R X + t) - x)|^2 of one observation, +inf if the point is behind the
// camera (camera z < kBaMinDepth).
double MotionOnlySquaredError(const Camera& camera, const Rigid3d& cam_from_world,
                              const MotionOnlyObservation& observation);

}  // namespace amloc
