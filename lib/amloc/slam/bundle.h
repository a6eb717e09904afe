// The SLAM front end's pose refinement (tracking) and windowed bundle
// adjustment (mapping), in the front end's terms (undistorted normalised
// observations, per-level sigmas). Both are thin adapters onto lib/amloc/ba,
// the project's one BA back end: RefinePose onto MotionOnlyBundleAdjust
// (ba/motion_only.h), SolveBundle onto BundleAdjust (ba/bundle_adjustment.h).
// Both minimise robust reprojection errors in undistorted pixel units:
//
//   r_ij = (f / sigma_ij) * ( pi(R_i X_j + t_i) - x_ij ),   pi(p) = (p_x/p_z, p_y/p_z)
//
// with x_ij the undistorted normalised observation, f the mean focal length
// (px), sigma_ij = scale_factor^level (px) the feature's level scale, and a
// Huber loss of width sqrt(huber_chi2) (chi2 with 2 dof, 95 %: 5.991), as in
// ORB-SLAM's motion-only BA and local BA. The adapters pose the problem on a
// PINHOLE camera (f, f, 0, 0) observing f * x_ij, whitened by 1 / sigma_ij
// (ba: MotionOnlyObservation::sqrt_information, and
// BundleAdjustmentOptions::level_sigma_px). Poses are cam_from_world with the
// rotation as an Eigen quaternion (x, y, z, w storage) on Ceres'
// EigenQuaternionManifold (left perturbation R <- Exp(dtheta) R; see
// geometry/rigid3.h), translations in R^3.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/ba/motion_only.h"
#include "amloc/geometry/rigid3.h"

namespace amloc::slam {

struct PoseObservation {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector2d normalized = Eigen::Vector2d::Zero();  // undistorted x/z, y/z
  double sigma_px = 1.0;
};

struct PoseRefineOptions {
  // Rounds of (solve, classify outliers); outliers of a round are left out
  // of the next, and may come back if they fit again (ORB-SLAM's scheme).
  int rounds = 3;
  // Ceres iterations per round.
  int max_iterations = 10;
  // Huber width and outlier threshold, both as chi2 of the whitened 2D error.
  double huber_chi2 = 5.991;
  double outlier_chi2 = 5.991;
  std::string Check() const;
};

struct PoseRefineResult {
  Rigid3d cam_from_world;
  std::vector<char> inlier;  // per observation
  int num_inliers = 0;
  // The covariance of the refined pose from the image alone (the inliers'
  // reprojection terms; a prior is left out, so that a caller fusing the
  // pose with its own prediction does not count the prior twice):
  //   Sigma = s2 (sum_i J_i^T J_i)^-1,  J_i = d r_i / d(dtheta, dc),
  // r_i the whitened residual (f / sigma_i)(pi(R (X_i - c)) - x_i) of the
  // header, dtheta a rotation of world_from_cam in world axes
  // (R_wc <- Exp(dtheta) R_wc, rad), dc its camera centre (map units); tangent
  // order [dtheta, dc], J_i over the inliers. s2 = variance_factor =
  // max(1, median_i |r_i|^2 / (2 ln 2)) over every observation in front of
  // the camera, inlier or not (the median of chi2 with 2 dof is 2 ln 2): the
  // residuals' own scale where it is larger than the level sigmas say; the
  // inliers alone would not show it, since the outlier test cuts their
  // distribution at outlier_chi2. False with fewer than 4 inliers or a
  // singular information (every inlier on one ray).
  bool has_covariance = false;
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  double variance_factor = 1.0;
};

// Motion-only refinement of one camera pose against fixed 3D points
// (MotionOnlyBundleAdjust, DENSE_QR, `rounds` rounds of `max_iterations`).
// `focal` is the mean focal length (px). Needs >= 3 observations (otherwise
// returns the initial pose with every observation an outlier).
// `prior`: an optional pose prior (ba/motion_only.h, MotionOnlyPosePrior).
// The result carries the image-only covariance at the refined pose
// (PoseRefineResult::covariance).
PoseRefineResult RefinePose(const Rigid3d& initial_cam_from_world,
                            const std::vector<PoseObservation>& observations, double focal,
                            const PoseRefineOptions& options,
                            const std::optional<MotionOnlyPosePrior>& prior = std::nullopt);

struct BundleObservation {
  int camera = 0;  // index into BundleProblem::cams_from_world
  int point = 0;   // index into BundleProblem::points
  Eigen::Vector2d normalized = Eigen::Vector2d::Zero();
  double sigma_px = 1.0;
};

// A prior on camera `camera`'s centre, or on the displacement
// c_camera - c_relative_to (relative_to >= 0): ba's CentrePrior
// (ba/bundle_adjustment.h) in camera indices, residual
// sqrt_information (c [- c_r] - value).
struct BundleCentrePrior {
  int camera = 0;
  int relative_to = -1;
  Eigen::Vector3d value = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sqrt_information = Eigen::Matrix3d::Identity();
};

struct BundleProblem {
  std::vector<Rigid3d> cams_from_world;
  std::vector<char> camera_fixed;  // per camera
  std::vector<Eigen::Vector3d> points;
  std::vector<BundleObservation> observations;
  // Priors on camera centres (an odometry, an altimeter); a camera with a
  // prior is in the problem even without observations.
  std::vector<BundleCentrePrior> centre_priors;
  double focal = 1.0;
};

struct BundleOptions {
  int max_iterations = 10;
  double huber_chi2 = 5.991;
  // Ceres threads (the mapping thread uses one).
  int num_threads = 1;
  std::string Check() const;
};

struct BundleSummary {
  bool usable = false;  // Ceres returned a usable solution
  int centre_priors = 0;  // BundleProblem::centre_priors in the problem
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
  double seconds = 0;
};

// Windowed BA in place: free cameras and all points are optimised; fixed
// cameras hold the gauge. With no fixed camera the first one is fixed.
// Solved by BundleAdjust (SPARSE_SCHUR on SuiteSparse, analytic Jacobians,
// Levenberg-Marquardt, BaGauge::kNone: the fixed cameras are the gauge).
BundleSummary SolveBundle(BundleProblem* problem, const BundleOptions& options);

// Whitened squared reprojection error (chi2, 2 dof) of an observation, or
// +inf when the point is behind the camera.
double ReprojectionChi2(const Rigid3d& cam_from_world, const Eigen::Vector3d& point,
                        const Eigen::Vector2d& normalized, double sigma_px, double focal);

// PoseRefineResult's covariance of `cam_from_world`: the information of the
// observations marked in `use` (nullptr: all), the variance factor of all
// of them. True and *covariance, *variance_factor set,
// or false (fewer than 4 usable observations in front of the camera, or a
// singular information).
bool PoseCovariance(const Rigid3d& cam_from_world, const std::vector<PoseObservation>& observations,
                    const std::vector<char>* use, double focal,
                    Eigen::Matrix<double, 6, 6>* covariance, double* variance_factor);

}  // namespace amloc::slam
