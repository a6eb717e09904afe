// Keyframe bundle adjustment on Ceres + SuiteSparse (Mostegel, Wendel &
// Bischof, ICRA 2014, Sec. III: the SLAM back end refines keyframe poses and
// map points; the covariance-based localization criteria use the marginal
// covariances it exports).
//
// Problem (Ceres convention, cost = 1/2 sum):
//   minimise  1/2 sum_{(k, j) observed} rho( |pi_k(R_k p_j + t_k) - x_kj|^2 )
// over the variable keyframe poses (R_k, t_k) = cam_from_world, the variable
// points p_j (world, map units) and, by option, the focal lengths and
// distortion of the cameras; rho is the identity or a robust loss with a
// scale in pixels (Huber, Cauchy). Residuals and Jacobians: reprojection.h.
//
// Online use: BundleAdjust works on a Map in place given a
// BundleAdjustmentConfig of what varies, so a SLAM thread can run local BA
// keyframe by keyframe (BundleAdjustmentConfig::LocalWindow). The solve runs
// on copies of the parameters; the map is written back only when Ceres
// reports a usable solution (Summary::IsSolutionUsable, finite final cost),
// so a failing or diverging solve leaves the map untouched.
#pragma once

#include <optional>
#include <set>
#include <string>
#include <vector>

#include "amloc/core/types.h"
#include "amloc/map/map.h"

namespace amloc {

enum class BaLoss { kTrivial, kHuber, kCauchy };
// kAuto: DENSE_SCHUR when the reduced camera system has at most
// kBaDenseSchurMaxBlocks variable non-point parameter blocks (Ceres'
// guidance: DENSE_SCHUR for bundle adjustment with up to about a hundred
// cameras; on the BAL problems of docs/ba.md it is 1.1-1.5x faster than
// SPARSE_SCHUR), else SPARSE_SCHUR.
enum class BaLinearSolver { kSparseSchur, kDenseSchur, kIterativeSchur, kAuto };
inline constexpr int kBaDenseSchurMaxBlocks = 100;
enum class BaGauge {
  // Fix the first keyframe (lowest id) and the distance between the first two
  // keyframe centres, exactly (gauge_manifold.h). Removes exactly the 7 gauge
  // dof of a monocular map, so covariances are full rank and the metric
  // baseline of the initialisation is kept.
  kFirstAndBaseline,
  // Hold the two lowest-id keyframes constant (12 dof: over-constrains by 5).
  kFixTwoKeyframes,
  // No gauge fixing (the normal equations are rank deficient by 7; LM's
  // damping copes, covariances report rank deficiency). For tests/analysis.
  kNone,
};
enum class BaCovariance { kNone, kPoints, kPoses, kAll };

std::string BaLossName(BaLoss loss);
std::string BaLinearSolverName(BaLinearSolver solver);  // Ceres' names; "AUTO"
std::string BaGaugeName(BaGauge gauge);
std::string BaCovarianceName(BaCovariance covariance);
// Parsers for the CLI; nullopt on an unknown name.
std::optional<BaLinearSolver> BaLinearSolverFromName(const std::string& name);
std::optional<BaGauge> BaGaugeFromName(const std::string& name);
std::optional<BaCovariance> BaCovarianceFromName(const std::string& name);

struct BundleAdjustmentOptions {
  // Robust loss rho and its scale (px): Huber rho(s) = s for s <= a^2, else
  // 2 a sqrt(s) - a^2; Cauchy rho(s) = a^2 log(1 + s / a^2), s = |r|^2 (px^2).
  BaLoss loss = BaLoss::kTrivial;
  double loss_scale_px = 1.0;

  // Measurement sigma (px) per feature pyramid level: an observation by a
  // feature of level l enters whitened, r / level_sigma_px[l], so the robust
  // loss scale is then in sigma units (ORB-SLAM / amloc slam: 1.2^l). Empty
  // (default) or a level beyond the vector's end: sigma = 1 px. The RMSE of
  // the summary stays in plain pixels; the costs are of the whitened residuals.
  std::vector<double> level_sigma_px;

  // Jacobians: hand-derived (true, default) or automatic differentiation of
  // the same residual (false; slower, kept as a check and baseline).
  bool analytic_jacobians = true;

  // A refined camera used by exactly one keyframe of the problem (BAL: one
  // camera per image) shares one parameter block with that keyframe's pose.
  // true (default; analytic Jacobians only): the rotation-vector block
  // [w, t, refined intrinsics] of reprojection.h, Euclidean, exactly the
  // tangent size (no Ceres manifold), with R and J_l computed once per camera
  // per evaluation point. false (and always with autodiff): [quaternion, t,
  // all intrinsics] on a quaternion x R^3 x subset manifold. Both solve the
  // same problem; the first is faster (docs/ba.md, Performance).
  bool rotation_vector_camera_blocks = true;

  // Intrinsics refinement (per camera, all keyframes of a camera share it).
  // Constant by default; the principal point stays fixed unless
  // refine_principal_point (it is poorly observable).
  bool refine_focal = false;
  bool refine_distortion = false;
  bool refine_principal_point = false;

  BaGauge gauge = BaGauge::kFirstAndBaseline;

  // Ceres solver settings: Levenberg-Marquardt trust region.
  BaLinearSolver linear_solver = BaLinearSolver::kSparseSchur;
  int max_iterations = 100;
  int num_threads = 1;
  double function_tolerance = 1e-6;   // Ceres' |dcost|/cost stop
  double gradient_tolerance = 1e-10;  // Ceres' max-norm gradient stop
  double parameter_tolerance = 1e-8;  // Ceres' relative step stop
  // Log Ceres' per-iteration progress (glog INFO).
  bool log_progress = false;

  // Outlier removal after convergence: observations of the optimised points
  // whose reprojection error exceeds this (px) are removed from the map, then
  // points left with fewer than two observations are dropped. <= 0 disables.
  double outlier_threshold_px = 0.0;
  // If outliers were removed, solve once more without them.
  bool resolve_after_outlier_removal = true;

  // Marginal covariances to export (ceres::Covariance, SuiteSparse QR), into
  // Point3D::covariance (3x3, world, map units^2) and Keyframe::pose_covariance
  // (6x6, tangent [delta_theta (full left rotation vector, rad), delta_t]).
  BaCovariance covariance = BaCovariance::kNone;

  // Human-readable problems ("" if fine). BundleAdjust throws InputError
  // (source "ba options") when not fine.
  std::string Check() const;
};

// A Gaussian prior on keyframe camera centres c = -R^T t (world, map units),
// from a sensor other than the camera (navdata odometry, an altimeter, GPS):
// on c_k alone (relative_to invalid) or on the displacement c_k - c_r of an
// odometry (relative_to = r). Its residual, 3 rows, is
//   r = sqrt_information (c_k [- c_r] - value)
// in sigma units like the whitened reprojection residuals, with no robust
// loss. A zero row leaves a direction free (an altimeter constrains the one
// along "up": one row u^T / sigma, value = h u). The prior's keyframes enter
// the problem (as constants unless they vary); a prior whose keyframes are
// all constant is left out. Not with intrinsics refinement (merged blocks):
// BundleAdjust throws InternalError.
struct CentrePrior {
  keyframe_t keyframe = kInvalidKeyframeId;
  keyframe_t relative_to = kInvalidKeyframeId;
  Eigen::Vector3d value = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sqrt_information = Eigen::Matrix3d::Identity();
};

// What varies. Keyframes not listed are not in the problem unless they
// observe a variable point, in which case they enter as constants. Points not
// listed (and not constant) are not in the problem.
struct BundleAdjustmentConfig {
  std::set<keyframe_t> variable_keyframes;
  // Keyframes held constant even if listed as variable.
  std::set<keyframe_t> constant_keyframes;
  // Points optimised (all their observations by keyframes in the map enter).
  std::set<point3D_t> variable_points;
  // Points that enter as constants (their observations by variable keyframes).
  std::set<point3D_t> constant_points;
  // Priors on keyframe centres (CentrePrior above).
  std::vector<CentrePrior> centre_priors;

  // Every keyframe and point varies (global BA).
  static BundleAdjustmentConfig Global(const Map& map);
  // The `window` most recent keyframes (highest ids) vary with every point
  // they observe; other keyframes observing those points are held constant.
  // window <= 0 or >= #keyframes gives Global.
  static BundleAdjustmentConfig LocalWindow(const Map& map, int window);
};

enum class CovarianceStatus { kNotRequested, kOk, kRankDeficient, kFailed };
std::string CovarianceStatusName(CovarianceStatus status);

struct BundleAdjustmentSummary {
  bool success = false;             // solution written back to the map
  std::string termination;          // Ceres: CONVERGENCE, NO_CONVERGENCE, FAILURE...
  std::string message;              // Ceres' message, or why nothing was solved
  std::string linear_solver;        // e.g. SPARSE_SCHUR
  std::string sparse_library;       // e.g. SUITE_SPARSE
  std::string gauge;
  int num_threads = 1;

  // Costs: Ceres convention 1/2 sum rho(|r|^2) (px^2), of the last solve;
  // initial_cost is of the first solve.
  double initial_cost = 0.0;
  double final_cost = 0.0;
  // RMSE of the reprojection errors (px): sqrt(sum |r|^2 / #observations),
  // without the robust loss, over the observations in the problem.
  double initial_rmse_px = 0.0;
  double final_rmse_px = 0.0;
  int iterations = 0;  // Ceres iterations summed over solves

  // Problem size (first solve).
  int num_residual_blocks = 0;
  int num_residuals = 0;
  int num_parameter_blocks = 0;
  int num_parameters = 0;            // ambient, variable blocks only
  int num_effective_parameters = 0;  // tangent, variable blocks only
  int num_variable_keyframes = 0;
  int num_constant_keyframes = 0;
  int num_variable_points = 0;
  int num_constant_points = 0;
  int num_variable_cameras = 0;
  int num_centre_priors = 0;     // BundleAdjustmentConfig::centre_priors in the problem
  int observations_skipped = 0;  // behind the camera at the start

  // Outlier removal.
  int observations_removed = 0;
  int points_dropped = 0;

  // Covariance export.
  CovarianceStatus covariance_status = CovarianceStatus::kNotRequested;
  std::string covariance_message;
  int num_point_covariances = 0;
  int num_pose_covariances = 0;

  // Timing (s): total wall time and Ceres' phases summed over solves.
  double time_s = 0.0;
  double preprocessor_time_s = 0.0;
  double minimizer_time_s = 0.0;
  double postprocessor_time_s = 0.0;
  double residual_evaluation_time_s = 0.0;
  double jacobian_evaluation_time_s = 0.0;
  double linear_solver_time_s = 0.0;
  double covariance_time_s = 0.0;
  double setup_time_s = 0.0;  // building the problem from the map

  // Ceres' trace of the first solve: cost (Ceres convention) and time since
  // Solve() was called (s), per iteration, iteration 0 first.
  std::vector<double> iteration_costs;
  std::vector<double> iteration_times_s;
  // Process CPU time (s, all threads: CLOCK_PROCESS_CPUTIME_ID) from the
  // start of BundleAdjust (problem construction included) to the end of each
  // iteration of the first solve, iteration 0 first (benchmarks: the work to
  // reach a cost, less sensitive to other processes than wall time).
  std::vector<double> iteration_cpu_times_s;

  // One line: costs, RMSE, iterations, termination, time.
  std::string BriefReport() const;
};

// Runs bundle adjustment on `map` in place (see the file comment).
// Throws InputError if options.Check() fails, InternalError on an
// inconsistent config (unknown ids). Numerical failure is reported in the
// summary (success = false, map untouched).
BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options,
                                     const BundleAdjustmentConfig& config, Map* map);

// Sum of squared reprojection errors and count over the observations of
// `map` (all points): for RMSE = sqrt(sum / count). Observations behind the
// camera are skipped.
void SumSquaredReprojectionErrors(const Map& map, double* sum, int* count);

}  // namespace amloc
