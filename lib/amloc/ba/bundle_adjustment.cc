#include "amloc/ba/bundle_adjustment.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <map>
#include <memory>
#include <memory_resource>
#include <sstream>
#include <ctime>
#include <unordered_map>

#include <Eigen/Geometry>
#include <ceres/ceres.h>
#include <ceres/product_manifold.h>

#include "amloc/ba/cpu_time.h"
#include "amloc/ba/gauge_manifold.h"
#include "amloc/ba/reprojection.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/timer.h"

namespace amloc {

std::string BaLossName(BaLoss loss) {
  switch (loss) {
    case BaLoss::kTrivial: return "trivial";
    case BaLoss::kHuber: return "huber";
    case BaLoss::kCauchy: return "cauchy";
  }
  return "unknown";
}

std::string BaLinearSolverName(BaLinearSolver solver) {
  switch (solver) {
    case BaLinearSolver::kSparseSchur: return "SPARSE_SCHUR";
    case BaLinearSolver::kDenseSchur: return "DENSE_SCHUR";
    case BaLinearSolver::kIterativeSchur: return "ITERATIVE_SCHUR";
    case BaLinearSolver::kAuto: return "AUTO";
  }
  return "unknown";
}

std::string BaGaugeName(BaGauge gauge) {
  switch (gauge) {
    case BaGauge::kFirstAndBaseline: return "first-and-baseline";
    case BaGauge::kFixTwoKeyframes: return "two-keyframes";
    case BaGauge::kNone: return "none";
  }
  return "unknown";
}

std::string BaCovarianceName(BaCovariance covariance) {
  switch (covariance) {
    case BaCovariance::kNone: return "none";
    case BaCovariance::kPoints: return "points";
    case BaCovariance::kPoses: return "poses";
    case BaCovariance::kAll: return "all";
  }
  return "unknown";
}

std::string CovarianceStatusName(CovarianceStatus status) {
  switch (status) {
    case CovarianceStatus::kNotRequested: return "not_requested";
    case CovarianceStatus::kOk: return "ok";
    case CovarianceStatus::kRankDeficient: return "rank_deficient";
    case CovarianceStatus::kFailed: return "failed";
  }
  return "unknown";
}

std::optional<BaLinearSolver> BaLinearSolverFromName(const std::string& name) {
  std::string n = name;
  std::transform(n.begin(), n.end(), n.begin(),
                 [](unsigned char c) { return c == '-' ? '_' : std::toupper(c); });
  for (auto s : {BaLinearSolver::kSparseSchur, BaLinearSolver::kDenseSchur,
                 BaLinearSolver::kIterativeSchur, BaLinearSolver::kAuto}) {
    if (BaLinearSolverName(s) == n) return s;
  }
  return std::nullopt;
}

std::optional<BaGauge> BaGaugeFromName(const std::string& name) {
  for (auto g : {BaGauge::kFirstAndBaseline, BaGauge::kFixTwoKeyframes, BaGauge::kNone}) {
    if (BaGaugeName(g) == name) return g;
  }
  return std::nullopt;
}

std::optional<BaCovariance> BaCovarianceFromName(const std::string& name) {
  for (auto c : {BaCovariance::kNone, BaCovariance::kPoints, BaCovariance::kPoses,
                 BaCovariance::kAll}) {
    if (BaCovarianceName(c) == name) return c;
  }
  return std::nullopt;
}

std::string BundleAdjustmentOptions::Check() const {
  if (!(loss_scale_px > 0) || !std::isfinite(loss_scale_px))
    return "loss_scale_px must be a positive number";
  if (max_iterations < 0) return "max_iterations must be >= 0";
  if (num_threads < 1) return "num_threads must be >= 1";
  if (!(function_tolerance >= 0) || !(gradient_tolerance >= 0) || !(parameter_tolerance >= 0))
    return "tolerances must be >= 0";
  if (!std::isfinite(outlier_threshold_px)) return "outlier_threshold_px must be finite";
  for (double sigma : level_sigma_px) {
    if (!(sigma > 0) || !std::isfinite(sigma)) return "level_sigma_px must be positive numbers";
  }
  return "";
}

BundleAdjustmentConfig BundleAdjustmentConfig::Global(const Map& map) {
  BundleAdjustmentConfig c;
  for (const auto& [id, kf] : map.keyframes()) c.variable_keyframes.insert(id);
  for (const auto& [id, p] : map.points()) c.variable_points.insert(id);
  return c;
}

BundleAdjustmentConfig BundleAdjustmentConfig::LocalWindow(const Map& map, int window) {
  if (window <= 0 || window >= static_cast<int>(map.keyframes().size())) return Global(map);
  BundleAdjustmentConfig c;
  auto it = map.keyframes().rbegin();
  for (int i = 0; i < window; ++i, ++it) c.variable_keyframes.insert(it->first);
  for (keyframe_t id : c.variable_keyframes) {
    for (const Feature& f : map.keyframe(id).features) {
      if (f.IsMapped()) c.variable_points.insert(f.point3D_id);
    }
  }
  // Other observing keyframes enter as constants automatically (BundleAdjust).
  return c;
}

std::string BundleAdjustmentSummary::BriefReport() const {
  std::ostringstream s;
  s << "BA " << (success ? "ok" : "failed") << ": cost " << initial_cost << " -> " << final_cost
    << ", RMSE " << initial_rmse_px << " -> " << final_rmse_px << " px, " << iterations
    << " iterations, " << termination << ", " << num_variable_keyframes << "+"
    << num_constant_keyframes << " keyframes (variable+constant), " << num_variable_points
    << " points, " << num_residual_blocks << " observations";
  if (observations_removed > 0 || points_dropped > 0) {
    s << ", removed " << observations_removed << " outlier observations and " << points_dropped
      << " points";
  }
  if (covariance_status != CovarianceStatus::kNotRequested)
    s << ", covariance " << CovarianceStatusName(covariance_status);
  s << ", " << time_s << " s";
  return s.str();
}

void SumSquaredReprojectionErrors(const Map& map, double* sum, int* count) {
  *sum = 0;
  *count = 0;
  for (const auto& [id, p] : map.points()) {
    for (const TrackElement& e : p.track) {
      const auto err = map.ReprojectionError(p, e);
      if (err) {
        *sum += *err * *err;
        ++*count;
      }
    }
  }
}

namespace {

using Pose7 = std::array<double, 7>;

Pose7 ToPose7(const Rigid3d& t) {
  const Eigen::Quaterniond q = t.rotation.normalized();
  return {q.x(), q.y(), q.z(), q.w(), t.translation.x(), t.translation.y(), t.translation.z()};
}

Rigid3d FromPose7(const Pose7& p) {
  return Rigid3d(Eigen::Quaterniond(p[3], p[0], p[1], p[2]).normalized(),
                 Eigen::Vector3d(p[4], p[5], p[6]));
}

// The camera centre c = -R^T t of a cam_from_world Pose7 block.
template <typename T>
Eigen::Matrix<T, 3, 1> CentreOfPose7(const T* pose) {
  const Eigen::Map<const Eigen::Quaternion<T>> q(pose);
  const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(pose + 4);
  return -(q.conjugate() * t);
}

// CentrePrior's residual S (c_k - value) on one Pose7 block ...
struct CentrePriorCost {
  Eigen::Vector3d value;
  Eigen::Matrix3d sqrt_information;
  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    const Eigen::Matrix<T, 3, 1> e = CentreOfPose7(pose) - value.cast<T>();
    Eigen::Map<Eigen::Matrix<T, 3, 1>> r(residual);
    r = sqrt_information.cast<T>() * e;
    return true;
  }
};
// ... and S (c_k - c_r - value) on two.
struct RelativeCentrePriorCost {
  Eigen::Vector3d value;
  Eigen::Matrix3d sqrt_information;
  template <typename T>
  bool operator()(const T* pose_k, const T* pose_r, T* residual) const {
    const Eigen::Matrix<T, 3, 1> e =
        CentreOfPose7(pose_k) - CentreOfPose7(pose_r) - value.cast<T>();
    Eigen::Map<Eigen::Matrix<T, 3, 1>> r(residual);
    r = sqrt_information.cast<T>() * e;
    return true;
  }
};

struct Observation {
  keyframe_t keyframe_id;
  point3D_t point_id;
  TrackElement element;
  Eigen::Vector2d xy;
  double sigma_px = 1.0;  // options.level_sigma_px of the feature's level
};

// r / sigma and its Jacobians (BundleAdjustmentOptions::level_sigma_px).
class WhitenedCost : public ceres::CostFunction {
 public:
  WhitenedCost(std::unique_ptr<ceres::CostFunction> inner, double sigma_px)
      : inner_(std::move(inner)), inv_sigma_(1.0 / sigma_px) {
    set_num_residuals(inner_->num_residuals());
    *mutable_parameter_block_sizes() = inner_->parameter_block_sizes();
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    if (!inner_->Evaluate(parameters, residuals, jacobians)) return false;
    const int m = num_residuals();
    for (int i = 0; i < m; ++i) residuals[i] *= inv_sigma_;
    if (jacobians) {
      const auto& sizes = parameter_block_sizes();
      for (size_t b = 0; b < sizes.size(); ++b) {
        if (!jacobians[b]) continue;
        for (int i = 0; i < m * sizes[b]; ++i) jacobians[b][i] *= inv_sigma_;
      }
    }
    return true;
  }

 private:
  std::unique_ptr<ceres::CostFunction> inner_;
  double inv_sigma_;
};

ceres::CostFunction* Whitened(std::unique_ptr<ceres::CostFunction> cost, double sigma_px) {
  if (sigma_px == 1.0) return cost.release();
  return new WhitenedCost(std::move(cost), sigma_px);
}

// Parameter copies of one solve and the Ceres problem built on them.
class BaProblem {
 public:
  BaProblem(const BundleAdjustmentOptions& options, const BundleAdjustmentConfig& config,
            const Map& map, BundleAdjustmentSummary* summary)
      : options_(options),
        map_(map),
        arena_bytes_(ArenaBytes(map)),
        arena_storage_(new std::byte[arena_bytes_]),  // not zeroed: the arena hands it out
        arena_(arena_storage_.get(), arena_bytes_) {
    Build(config, summary);
  }

  int NumObservations() const { return static_cast<int>(observations_.size()); }

  double Rmse() const {
    double sum = 0;
    int n = 0;
    point3D_t last_point_id = kInvalidPoint3DId;  // observations are grouped by point
    const double* point = nullptr;
    for (const Observation& o : observations_) {
      if (o.point_id != last_point_id) {
        last_point_id = o.point_id;
        point = points_.at(o.point_id).data();
      }
      double r[2];
      const auto rv = rv_blocks_.find(o.keyframe_id);
      if (rv != rv_blocks_.end()) {
        if (EvaluateRotationVectorReprojection(*rv_cameras_.at(o.keyframe_id), rv->second.data(),
                                               point, o.xy, r)) {
          sum += r[0] * r[0] + r[1] * r[1];
          ++n;
        }
        continue;
      }
      const Camera& cam = map_.camera(map_.keyframe(o.keyframe_id).camera_id);
      const auto c = combined_.find(o.keyframe_id);
      const double* pose = c != combined_.end() ? c->second.data() : poses_.at(o.keyframe_id).data();
      const double* params =
          c != combined_.end() ? c->second.data() + 7 : intrinsics_.at(cam.id).data();
      if (EvaluateReprojection(cam.model, pose, point, params, o.xy, r)) {
        sum += r[0] * r[0] + r[1] * r[1];
        ++n;
      }
    }
    return n > 0 ? std::sqrt(sum / n) : 0.0;
  }

  // cpu_times: if not null, the process CPU time minus cpu_start at the end
  // of every iteration.
  ceres::Solver::Summary Solve(double cpu_start = 0, std::vector<double>* cpu_times = nullptr) {
    ceres::Solver::Options so;
    so.minimizer_type = ceres::TRUST_REGION;
    so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    switch (ResolvedLinearSolver()) {
      case BaLinearSolver::kAuto:  // resolved above
      case BaLinearSolver::kSparseSchur: so.linear_solver_type = ceres::SPARSE_SCHUR; break;
      case BaLinearSolver::kDenseSchur: so.linear_solver_type = ceres::DENSE_SCHUR; break;
      case BaLinearSolver::kIterativeSchur:
        so.linear_solver_type = ceres::ITERATIVE_SCHUR;
        so.preconditioner_type = ceres::SCHUR_JACOBI;
        break;
    }
    so.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
    so.max_num_iterations = options_.max_iterations;
    so.num_threads = options_.num_threads;
    so.function_tolerance = options_.function_tolerance;
    so.gradient_tolerance = options_.gradient_tolerance;
    so.parameter_tolerance = options_.parameter_tolerance;
    so.logging_type = options_.log_progress ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    // Schur ordering: points first (eliminated), then poses and intrinsics.
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    for (auto& [id, p] : points_) ordering->AddElementToGroup(p.data(), 0);
    for (auto& [id, p] : poses_) {
      if (!Merged(id)) ordering->AddElementToGroup(p.data(), 1);
    }
    for (auto& [id, c] : intrinsics_) {
      if (!merged_cameras_.count(id)) ordering->AddElementToGroup(c.data(), 1);
    }
    for (auto& [id, c] : combined_) ordering->AddElementToGroup(c.data(), 1);
    for (auto& [id, x] : rv_blocks_) ordering->AddElementToGroup(x.data(), 1);
    so.linear_solver_ordering = ordering;
    CpuTimeCallback cpu_callback(cpu_start, cpu_times);
    if (cpu_times) so.callbacks.push_back(&cpu_callback);
    ceres::Solver::Summary s;
    ceres::Solve(so, problem_.get(), &s);
    return s;
  }

  // options.linear_solver with kAuto resolved on this problem.
  BaLinearSolver ResolvedLinearSolver() const {
    if (options_.linear_solver != BaLinearSolver::kAuto) return options_.linear_solver;
    // Variable non-point blocks: the blocks of the reduced camera system.
    size_t blocks = rv_blocks_.size() + combined_.size();
    for (const auto& [id, p] : poses_) {
      if (!Merged(id) && variable_keyframes_.count(id)) ++blocks;
    }
    for (camera_t id : variable_cameras_) {
      if (!merged_cameras_.count(id)) ++blocks;
    }
    return blocks <= static_cast<size_t>(kBaDenseSchurMaxBlocks) ? BaLinearSolver::kDenseSchur
                                                                 : BaLinearSolver::kSparseSchur;
  }

  // Computes the requested covariances into `point_cov` / `pose_cov`.
  CovarianceStatus Covariance(BaCovariance which, std::string* message,
                              std::map<point3D_t, Eigen::Matrix3d>* point_cov,
                              std::map<keyframe_t, Matrix6d>* pose_cov) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::SPARSE_QR;
    co.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
    co.num_threads = options_.num_threads;
    ceres::Covariance covariance(co);
    std::vector<std::pair<const double*, const double*>> blocks;
    const bool want_points = which == BaCovariance::kPoints || which == BaCovariance::kAll;
    const bool want_poses = which == BaCovariance::kPoses || which == BaCovariance::kAll;
    if (want_points) {
      for (point3D_t id : variable_points_) blocks.emplace_back(points_[id].data(), points_[id].data());
    }
    if (want_poses) {
      for (keyframe_t id : variable_keyframes_) {
        const double* x = rv_blocks_.count(id)    ? rv_blocks_[id].data()
                          : combined_.count(id) ? combined_[id].data()
                                                : poses_[id].data();
        blocks.emplace_back(x, x);
      }
    }
    if (blocks.empty()) {
      *message = "no variable blocks";
      return CovarianceStatus::kOk;
    }
    if (!covariance.Compute(blocks, problem_.get())) {
      *message =
          "ceres::Covariance::Compute (SPARSE_QR, SuiteSparse) failed: the Jacobian is rank "
          "deficient (is the gauge fixed? are all points seen from two views with parallax?)";
      return CovarianceStatus::kRankDeficient;
    }
    if (want_points) {
      for (point3D_t id : variable_points_) {
        Eigen::Matrix<double, 3, 3, Eigen::RowMajor> c;
        if (!covariance.GetCovarianceBlock(points_[id].data(), points_[id].data(), c.data())) {
          *message = "GetCovarianceBlock failed for point " + std::to_string(id);
          return CovarianceStatus::kFailed;
        }
        (*point_cov)[id] = c;
      }
    }
    if (want_poses) {
      // Ceres' quaternion tangent is half the rotation vector: scale to rad.
      const Eigen::Matrix<double, 6, 1> s = (Eigen::Matrix<double, 6, 1>() << 2, 2, 2, 1, 1, 1).finished();
      for (keyframe_t id : variable_keyframes_) {
        Matrix6d c6;
        double* x = poses_[id].data();
        if (rv_blocks_.count(id)) {
          // Rotation-vector block [w, t, c]: no manifold, tangent = ambient;
          // the left rotation vector is J_l(w) dw (reprojection.h), in rad.
          double* xr = rv_blocks_[id].data();
          const int n = rv_cameras_.at(id)->BlockSize();
          Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(n, n);
          if (!covariance.GetCovarianceBlockInTangentSpace(xr, xr, c.data())) {
            *message = "GetCovarianceBlockInTangentSpace failed for keyframe " + std::to_string(id);
            return CovarianceStatus::kFailed;
          }
          Eigen::Matrix3d rotation, left_jacobian;
          So3ExpAndLeftJacobian(xr, &rotation, &left_jacobian);
          Matrix6d T = Matrix6d::Identity();
          T.topLeftCorner<3, 3>() = left_jacobian;
          (*pose_cov)[id] = T * c.topLeftCorner(6, 6) * T.transpose();
          continue;
        }
        if (combined_.count(id)) {
          // Pose + intrinsics block: the pose is the leading 6 of the tangent.
          double* xc = combined_[id].data();
          const int n = 6 + static_cast<int>(camera_varying_[map_.keyframe(id).camera_id].size());
          Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(n, n);
          if (!covariance.GetCovarianceBlockInTangentSpace(xc, xc, c.data())) {
            *message = "GetCovarianceBlockInTangentSpace failed for keyframe " + std::to_string(id);
            return CovarianceStatus::kFailed;
          }
          c6 = c.topLeftCorner(6, 6);
        } else if (gauge_manifold_ && id == gauge_second_) {
          Eigen::Matrix<double, 5, 5, Eigen::RowMajor> c5;
          if (!covariance.GetCovarianceBlockInTangentSpace(x, x, c5.data())) {
            *message = "GetCovarianceBlockInTangentSpace failed for keyframe " + std::to_string(id);
            return CovarianceStatus::kFailed;
          }
          const Eigen::Matrix<double, 6, 5> P = gauge_manifold_->TangentToPoseTangent(x);
          c6 = P * c5 * P.transpose();
        } else {
          Eigen::Matrix<double, 6, 6, Eigen::RowMajor> c;
          if (!covariance.GetCovarianceBlockInTangentSpace(x, x, c.data())) {
            *message = "GetCovarianceBlockInTangentSpace failed for keyframe " + std::to_string(id);
            return CovarianceStatus::kFailed;
          }
          c6 = c;
        }
        (*pose_cov)[id] = s.asDiagonal() * c6 * s.asDiagonal();
      }
    }
    return CovarianceStatus::kOk;
  }

  // Writes the parameter copies back into `map`.
  void WriteBack(Map* map) const {
    for (keyframe_t id : variable_keyframes_) {
      const auto rv = rv_blocks_.find(id);
      if (rv != rv_blocks_.end()) {
        const RotationVectorCamera& cam = *rv_cameras_.at(id);
        const double* x = rv->second.data();
        map->keyframe(id).cam_from_world = Rigid3d(Eigen::Quaterniond(cam.Rotation(x)).normalized(),
                                                   Eigen::Vector3d(x[3], x[4], x[5]));
        map->camera(map->keyframe(id).camera_id).params = cam.Params(x);
        continue;
      }
      const auto c = combined_.find(id);
      if (c == combined_.end()) {
        map->keyframe(id).cam_from_world = FromPose7(poses_.at(id));
        continue;
      }
      Pose7 pose;
      std::copy(c->second.begin(), c->second.begin() + 7, pose.begin());
      map->keyframe(id).cam_from_world = FromPose7(pose);
      map->camera(map->keyframe(id).camera_id).params.assign(c->second.begin() + 7, c->second.end());
    }
    for (point3D_t id : variable_points_) map->point(id).xyz = points_.at(id);
    for (camera_t id : variable_cameras_) {
      if (!merged_cameras_.count(id)) {
        map->camera(id).params.assign(intrinsics_.at(id).begin(), intrinsics_.at(id).end());
      }
    }
  }

  const std::vector<Observation>& observations() const { return observations_; }
  // Pose in a merged pose+camera block (quaternion or rotation vector).
  bool Merged(keyframe_t id) const { return combined_.count(id) > 0 || rv_blocks_.count(id) > 0; }
  const std::set<keyframe_t>& variable_keyframes() const { return variable_keyframes_; }
  const std::set<point3D_t>& variable_points() const { return variable_points_; }
  const std::set<keyframe_t>& gauge_fixed() const { return gauge_fixed_; }

 private:
  void Build(const BundleAdjustmentConfig& config, BundleAdjustmentSummary* summary) {
    for (keyframe_t id : config.variable_keyframes) THROW_CHECK_MSG(map_.HasKeyframe(id), "keyframe " << id);
    for (keyframe_t id : config.constant_keyframes) THROW_CHECK_MSG(map_.HasKeyframe(id), "keyframe " << id);
    for (point3D_t id : config.variable_points) THROW_CHECK_MSG(map_.HasPoint(id), "point " << id);
    for (point3D_t id : config.constant_points) THROW_CHECK_MSG(map_.HasPoint(id), "point " << id);

    auto keyframe_varies = [&](keyframe_t id) {
      return config.variable_keyframes.count(id) > 0 && config.constant_keyframes.count(id) == 0;
    };
    // Gather observations (keyframe lookups cached: there are few keyframes
    // and many observations).
    struct KeyframeInfo {
      const Keyframe* keyframe;
      bool varies;
    };
    std::unordered_map<keyframe_t, KeyframeInfo> keyframe_info;
    keyframe_info.reserve(map_.keyframes().size());
    for (const auto& [id, kf] : map_.keyframes()) keyframe_info[id] = {&kf, keyframe_varies(id)};
    {
      size_t track_elements = 0;
      for (point3D_t pid : config.variable_points) track_elements += map_.point(pid).track.size();
      for (point3D_t pid : config.constant_points) track_elements += map_.point(pid).track.size();
      observations_.reserve(track_elements);
    }
    auto add_point_observations = [&](point3D_t pid, bool point_varies) {
      const Point3D& p = map_.point(pid);
      for (const TrackElement& e : p.track) {
        const KeyframeInfo& info = keyframe_info.at(e.keyframe_id);
        const bool kf_varies = info.varies;
        if (!point_varies && !kf_varies) continue;
        const Keyframe& kf = *info.keyframe;
        if ((kf.cam_from_world * p.xyz).z() < kBaMinDepth) {
          ++summary->observations_skipped;
          continue;
        }
        const Feature& feature = kf.features.at(e.feature_idx);
        const double sigma = feature.level < options_.level_sigma_px.size()
                                 ? options_.level_sigma_px[feature.level]
                                 : 1.0;
        observations_.push_back({e.keyframe_id, pid, e, feature.xy, sigma});
      }
    };
    for (point3D_t pid : config.variable_points) {
      if (config.constant_points.count(pid)) continue;
      add_point_observations(pid, true);
    }
    for (point3D_t pid : config.constant_points) add_point_observations(pid, false);

    // Parameter copies (observations are grouped by point).
    point3D_t last_point = kInvalidPoint3DId;
    for (const Observation& o : observations_) {
      if (!poses_.count(o.keyframe_id)) {
        const Keyframe& kf = map_.keyframe(o.keyframe_id);
        poses_[o.keyframe_id] = ToPose7(kf.cam_from_world);
        if (keyframe_varies(o.keyframe_id)) variable_keyframes_.insert(o.keyframe_id);
        if (!intrinsics_.count(kf.camera_id))
          intrinsics_[kf.camera_id].assign(map_.camera(kf.camera_id).params.begin(),
                                           map_.camera(kf.camera_id).params.end());
      }
      if (o.point_id != last_point && !points_.count(o.point_id)) {
        last_point = o.point_id;
        points_[o.point_id] = map_.point(o.point_id).xyz;
        if (!config.constant_points.count(o.point_id)) variable_points_.insert(o.point_id);
      }
    }

    // Keyframes of the centre priors (those with a varying keyframe).
    THROW_CHECK_MSG(config.centre_priors.empty() ||
                        !(options_.refine_focal || options_.refine_distortion ||
                          options_.refine_principal_point),
                    "centre priors do not work with intrinsics refinement");
    for (const CentrePrior& prior : config.centre_priors) {
      THROW_CHECK_MSG(map_.HasKeyframe(prior.keyframe), "centre prior: keyframe " << prior.keyframe);
      const bool relative = prior.relative_to != kInvalidKeyframeId;
      THROW_CHECK_MSG(!relative || map_.HasKeyframe(prior.relative_to),
                      "centre prior: keyframe " << prior.relative_to);
      THROW_CHECK_MSG(prior.value.allFinite() && prior.sqrt_information.allFinite(),
                      "centre prior of keyframe " << prior.keyframe << " is not finite");
      if (!keyframe_varies(prior.keyframe) && !(relative && keyframe_varies(prior.relative_to)))
        continue;
      for (keyframe_t id : {prior.keyframe, prior.relative_to}) {
        if (id == kInvalidKeyframeId || poses_.count(id)) continue;
        poses_[id] = ToPose7(map_.keyframe(id).cam_from_world);
        if (keyframe_varies(id)) variable_keyframes_.insert(id);
      }
      centre_priors_.push_back(prior);
    }

    // Gauge, on the two lowest-id keyframes of the map.
    keyframe_t first = kInvalidKeyframeId, second = kInvalidKeyframeId;
    {
      auto it = map_.keyframes().begin();
      if (it != map_.keyframes().end()) first = (it++)->first;
      if (it != map_.keyframes().end()) second = it->first;
    }
    auto fix = [&](keyframe_t id) {
      if (variable_keyframes_.erase(id)) gauge_fixed_.insert(id);
    };
    if (options_.gauge == BaGauge::kFixTwoKeyframes) {
      fix(first);
      fix(second);
    } else if (options_.gauge == BaGauge::kFirstAndBaseline) {
      const bool first_in_problem = poses_.count(first) > 0;
      fix(first);
      if (first_in_problem && variable_keyframes_.count(second)) {
        const Eigen::Vector3d c0 = map_.keyframe(first).Centre();
        const Eigen::Vector3d c1 = map_.keyframe(second).Centre();
        if ((c1 - c0).norm() > 0) {
          gauge_manifold_ = std::make_unique<BaselineGaugeManifold>(c0);
          gauge_second_ = second;
        } else {
          fix(second);  // degenerate zero baseline: hold it
        }
      }
    }

    // Variable cameras: used by a variable keyframe, refinement requested.
    const bool refine =
        options_.refine_focal || options_.refine_distortion || options_.refine_principal_point;
    for (keyframe_t id : variable_keyframes_) {
      const camera_t cid = map_.keyframe(id).camera_id;
      if (!refine || variable_cameras_.count(cid)) continue;
      const CameraModelId model = map_.camera(cid).model;
      std::vector<int> varying;
      auto add = [&](const std::vector<int>& v) { varying.insert(varying.end(), v.begin(), v.end()); };
      if (options_.refine_focal) add(FocalParamIndices(model));
      if (options_.refine_distortion) add(DistortionParamIndices(model));
      if (options_.refine_principal_point) add(PrincipalPointParamIndices(model));
      if (varying.empty()) continue;
      variable_cameras_.insert(cid);
      camera_varying_[cid] = varying;
    }

    // A refined camera used by exactly one keyframe of the problem, a variable
    // one on the plain pose manifold, is merged into that keyframe's block
    // (reprojection.h: uniform block sizes, Ceres' templated Schur path).
    std::map<camera_t, int> camera_users;
    for (const auto& [id, p] : poses_) ++camera_users[map_.keyframe(id).camera_id];
    for (keyframe_t id : variable_keyframes_) {
      const camera_t cid = map_.keyframe(id).camera_id;
      if (!variable_cameras_.count(cid) || camera_users[cid] != 1) continue;
      if (gauge_manifold_ && id == gauge_second_) continue;
      merged_cameras_.insert(cid);
      if (options_.analytic_jacobians && options_.rotation_vector_camera_blocks) {
        auto cam = std::make_unique<RotationVectorCamera>();
        cam->model = map_.camera(cid).model;
        cam->rotation0 = FromPose7(poses_[id]).rotation.toRotationMatrix();
        cam->params.assign(intrinsics_[cid].begin(), intrinsics_[cid].end());
        cam->varying = camera_varying_[cid];
        const Pose7& pose = poses_[id];
        const std::vector<double> x = cam->InitialBlock(Eigen::Vector3d(pose[4], pose[5], pose[6]));
        rv_blocks_[id].assign(x.begin(), x.end());
        rv_cameras_[id] = std::move(cam);
        continue;
      }
      std::vector<double> block(poses_[id].begin(), poses_[id].end());
      block.insert(block.end(), intrinsics_[cid].begin(), intrinsics_[cid].end());
      combined_[id].assign(block.begin(), block.end());
    }
    for (auto& [id, x] : rv_blocks_) {
      rv_cameras_[id]->UpdateCache(x.data());
      rv_cache_.Add(rv_cameras_[id].get(), x.data());
    }

    // The Ceres problem.
    ceres::Problem::Options po;
    // This object owns the costs, losses and manifolds (Ceres' ownership
    // bookkeeping is a map insert per residual block), and every residual
    // block gets two or three distinct blocks of the sizes its cost declares,
    // so Ceres' per-block safety checks (a sort and an allocation per residual
    // block) are skipped.
    po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.disable_all_safety_checks = true;
    if (!rv_cache_.empty()) po.evaluation_callback = &rv_cache_;
    problem_ = std::make_unique<ceres::Problem>(po);
    switch (options_.loss) {
      case BaLoss::kTrivial: break;
      case BaLoss::kHuber: loss_ = std::make_unique<ceres::HuberLoss>(options_.loss_scale_px); break;
      case BaLoss::kCauchy: loss_ = std::make_unique<ceres::CauchyLoss>(options_.loss_scale_px); break;
    }
    pose_manifold_ = CreatePoseManifold();
    costs_.reserve(observations_.size());
    auto own = [&](ceres::CostFunction* cost) {
      costs_.emplace_back(cost);
      return cost;
    };
    point3D_t last_point_id = kInvalidPoint3DId;
    double* last_point_block = nullptr;
    for (const Observation& o : observations_) {
      if (o.point_id != last_point_id) {
        last_point_id = o.point_id;
        last_point_block = points_[o.point_id].data();
      }
      const auto rv = rv_blocks_.find(o.keyframe_id);
      if (rv != rv_blocks_.end()) {
        problem_->AddResidualBlock(
            own(Whitened(
                CreateRotationVectorReprojectionCost(rv_cameras_[o.keyframe_id].get(), o.xy),
                o.sigma_px)),
            loss_.get(), rv->second.data(), last_point_block);
        continue;
      }
      const camera_t cid = map_.keyframe(o.keyframe_id).camera_id;
      const auto c = combined_.find(o.keyframe_id);
      if (c != combined_.end()) {
        problem_->AddResidualBlock(
            own(Whitened(CreateReprojectionCostWithIntrinsics(map_.camera(cid).model, o.xy,
                                                              options_.analytic_jacobians),
                         o.sigma_px)),
            loss_.get(), c->second.data(), last_point_block);
        continue;
      }
      problem_->AddResidualBlock(
          own(Whitened(
              CreateReprojectionCost(map_.camera(cid).model, o.xy, options_.analytic_jacobians),
              o.sigma_px)),
          loss_.get(), poses_[o.keyframe_id].data(), last_point_block, intrinsics_[cid].data());
    }
    for (const CentrePrior& prior : centre_priors_) {
      if (prior.relative_to != kInvalidKeyframeId) {
        problem_->AddResidualBlock(
            own(new ceres::AutoDiffCostFunction<RelativeCentrePriorCost, 3, 7, 7>(
                new RelativeCentrePriorCost{prior.value, prior.sqrt_information})),
            nullptr, poses_[prior.keyframe].data(), poses_[prior.relative_to].data());
      } else {
        problem_->AddResidualBlock(
            own(new ceres::AutoDiffCostFunction<CentrePriorCost, 3, 7>(
                new CentrePriorCost{prior.value, prior.sqrt_information})),
            nullptr, poses_[prior.keyframe].data());
      }
    }
    for (auto& [id, p] : poses_) {
      if (Merged(id)) continue;
      if (!variable_keyframes_.count(id)) {
        problem_->SetParameterBlockConstant(p.data());
      } else if (gauge_manifold_ && id == gauge_second_) {
        problem_->SetManifold(p.data(), gauge_manifold_.get());
      } else {
        problem_->SetManifold(p.data(), pose_manifold_.get());
      }
    }
    for (auto& [id, p] : points_) {
      if (!variable_points_.count(id)) problem_->SetParameterBlockConstant(p.data());
    }
    for (auto& [id, block] : combined_) {
      const camera_t cid = map_.keyframe(id).camera_id;
      const int n = static_cast<int>(intrinsics_[cid].size());
      std::vector<int> constant;
      const std::vector<int>& varying = camera_varying_[cid];
      for (int i = 0; i < n; ++i) {
        if (std::find(varying.begin(), varying.end(), i) == varying.end()) constant.push_back(i);
      }
      subset_manifolds_.push_back(
          std::make_unique<ceres::ProductManifold<ceres::EigenQuaternionManifold,
                                                  ceres::EuclideanManifold<3>, ceres::SubsetManifold>>(
              ceres::EigenQuaternionManifold(), ceres::EuclideanManifold<3>(),
              ceres::SubsetManifold(n, constant)));
      problem_->SetManifold(block.data(), subset_manifolds_.back().get());
    }
    for (auto& [cid, params] : intrinsics_) {
      if (merged_cameras_.count(cid)) continue;
      if (!variable_cameras_.count(cid)) {
        problem_->SetParameterBlockConstant(params.data());
        continue;
      }
      std::vector<int> constant;
      const std::vector<int>& varying = camera_varying_[cid];
      for (int i = 0; i < static_cast<int>(params.size()); ++i) {
        if (std::find(varying.begin(), varying.end(), i) == varying.end()) constant.push_back(i);
      }
      if (!constant.empty()) {
        subset_manifolds_.push_back(
            std::make_unique<ceres::SubsetManifold>(static_cast<int>(params.size()), constant));
        problem_->SetManifold(params.data(), subset_manifolds_.back().get());
      }
    }

    summary->num_variable_keyframes = static_cast<int>(variable_keyframes_.size());
    summary->num_constant_keyframes = static_cast<int>(poses_.size() - variable_keyframes_.size());
    summary->num_variable_points = static_cast<int>(variable_points_.size());
    summary->num_constant_points = static_cast<int>(points_.size() - variable_points_.size());
    summary->num_variable_cameras = static_cast<int>(variable_cameras_.size());
    summary->num_centre_priors = static_cast<int>(centre_priors_.size());
  }

  // Room for every parameter copy, so that they are allocated in one buffer
  // in program order: Ceres orders the blocks of an elimination group by
  // address (ParameterBlockOrdering holds std::set<double*>), and heap
  // addresses differ from solve to solve inside one process, which changed
  // the Schur elimination's summation order and broke bit-for-bit
  // determinism (amloc slam runs two BAs per keyframe).
  static size_t ArenaBytes(const Map& map) {
    const size_t entities = map.points().size() + map.keyframes().size() + map.cameras().size();
    size_t param_doubles = 0;
    for (const auto& [id, c] : map.cameras()) param_doubles += c.params.size();
    return 256 * entities + 8 * (2 * param_doubles + 24 * map.keyframes().size()) + 4096;
  }

  const BundleAdjustmentOptions& options_;
  const Map& map_;
  size_t arena_bytes_;
  std::unique_ptr<std::byte[]> arena_storage_;
  std::pmr::monotonic_buffer_resource arena_;
  std::vector<Observation> observations_;
  std::pmr::map<keyframe_t, Pose7> poses_{&arena_};
  std::pmr::map<point3D_t, Eigen::Vector3d> points_{&arena_};
  std::pmr::map<camera_t, std::pmr::vector<double>> intrinsics_{&arena_};
  std::set<keyframe_t> variable_keyframes_, gauge_fixed_;
  std::vector<CentrePrior> centre_priors_;  // those in the problem
  std::set<point3D_t> variable_points_;
  std::set<camera_t> variable_cameras_;
  std::map<camera_t, std::vector<int>> camera_varying_;
  // Keyframes whose pose and (sole-user) camera share one block.
  std::pmr::map<keyframe_t, std::pmr::vector<double>> combined_{&arena_};
  // Keyframes whose pose and (sole-user) camera share one rotation-vector
  // block (options.rotation_vector_camera_blocks), and their cameras.
  std::pmr::map<keyframe_t, std::pmr::vector<double>> rv_blocks_{&arena_};
  std::map<keyframe_t, std::unique_ptr<RotationVectorCamera>> rv_cameras_;
  RotationVectorCache rv_cache_;
  std::set<camera_t> merged_cameras_;
  keyframe_t gauge_second_ = kInvalidKeyframeId;
  std::unique_ptr<ceres::LossFunction> loss_;
  std::unique_ptr<ceres::Manifold> pose_manifold_;
  std::unique_ptr<BaselineGaugeManifold> gauge_manifold_;
  std::vector<std::unique_ptr<ceres::Manifold>> subset_manifolds_;
  std::vector<std::unique_ptr<ceres::CostFunction>> costs_;  // of problem_'s residual blocks
  std::unique_ptr<ceres::Problem> problem_;
};

// One pass: build, optionally solve (and write back on success), optionally
// compute covariances. Fills `s` (accumulating iterations and times).
bool RunPass(const BundleAdjustmentOptions& options, const BundleAdjustmentConfig& config,
             bool solve, bool first_pass, Map* map, BundleAdjustmentSummary* s,
             std::vector<Observation>* observations, std::set<point3D_t>* variable_points,
             double cpu_start) {
  Timer setup;
  BundleAdjustmentSummary local;
  BaProblem problem(options, config, *map, &local);
  s->setup_time_s += setup.ElapsedSeconds();
  if (first_pass) {
    s->num_variable_keyframes = local.num_variable_keyframes;
    s->num_constant_keyframes = local.num_constant_keyframes;
    s->num_variable_points = local.num_variable_points;
    s->num_constant_points = local.num_constant_points;
    s->num_variable_cameras = local.num_variable_cameras;
    s->num_centre_priors = local.num_centre_priors;
    s->observations_skipped = local.observations_skipped;
  }
  if (problem.NumObservations() == 0) {
    s->termination = "NOT_RUN";
    s->message = "no observations to optimise";
    return false;
  }
  const double rmse_before = problem.Rmse();
  if (first_pass) s->initial_rmse_px = rmse_before;
  if (solve) {
    const ceres::Solver::Summary cs =
        problem.Solve(cpu_start, first_pass ? &s->iteration_cpu_times_s : nullptr);
    if (first_pass) {
      s->initial_cost = cs.initial_cost;
      s->num_residual_blocks = cs.num_residual_blocks;
      s->num_residuals = cs.num_residuals;
      s->num_parameter_blocks = cs.num_parameter_blocks_reduced;
      s->num_parameters = cs.num_parameters_reduced;
      s->num_effective_parameters = cs.num_effective_parameters_reduced;
      s->linear_solver = ceres::LinearSolverTypeToString(cs.linear_solver_type_used);
      s->sparse_library =
          ceres::SparseLinearAlgebraLibraryTypeToString(cs.sparse_linear_algebra_library_type);
      for (const ceres::IterationSummary& it : cs.iterations) {
        s->iteration_costs.push_back(it.cost);
        s->iteration_times_s.push_back(it.cumulative_time_in_seconds);
      }
    }
    s->final_cost = cs.final_cost;
    s->iterations += static_cast<int>(cs.iterations.size()) - 1;  // without iteration 0
    s->termination = ceres::TerminationTypeToString(cs.termination_type);
    s->message = cs.message;
    s->preprocessor_time_s += cs.preprocessor_time_in_seconds;
    s->minimizer_time_s += cs.minimizer_time_in_seconds;
    s->postprocessor_time_s += cs.postprocessor_time_in_seconds;
    s->residual_evaluation_time_s += cs.residual_evaluation_time_in_seconds;
    s->jacobian_evaluation_time_s += cs.jacobian_evaluation_time_in_seconds;
    s->linear_solver_time_s += cs.linear_solver_time_in_seconds;
    if (!cs.IsSolutionUsable() || !std::isfinite(cs.final_cost)) {
      LOG(WARNING) << "BA solve failed (" << s->termination << "): " << cs.message
                   << "; the map is left untouched";
      return false;
    }
    problem.WriteBack(map);
    s->final_rmse_px = problem.Rmse();
  } else {
    s->final_rmse_px = rmse_before;
  }

  // Covariances of what varied; stale ones of moved entities are cleared.
  for (keyframe_t id : problem.variable_keyframes()) map->keyframe(id).pose_covariance.reset();
  for (point3D_t id : problem.variable_points()) map->point(id).covariance.reset();
  if (options.covariance != BaCovariance::kNone && !(first_pass && options.outlier_threshold_px > 0)) {
    Timer t;
    std::map<point3D_t, Eigen::Matrix3d> point_cov;
    std::map<keyframe_t, Matrix6d> pose_cov;
    s->covariance_status = problem.Covariance(options.covariance, &s->covariance_message,
                                              &point_cov, &pose_cov);
    s->covariance_time_s += t.ElapsedSeconds();
    if (s->covariance_status == CovarianceStatus::kOk) {
      for (const auto& [id, c] : point_cov) map->point(id).covariance = c;
      for (const auto& [id, c] : pose_cov) map->keyframe(id).pose_covariance = c;
      if (options.covariance != BaCovariance::kPoints) {
        // Gauge-fixed keyframes are exactly known in this gauge.
        for (keyframe_t id : problem.gauge_fixed()) map->keyframe(id).pose_covariance = Matrix6d::Zero();
      }
      s->num_point_covariances = static_cast<int>(point_cov.size());
      s->num_pose_covariances = static_cast<int>(pose_cov.size());
    } else {
      LOG(WARNING) << "covariance: " << s->covariance_message;
    }
  }
  *observations = problem.observations();
  *variable_points = problem.variable_points();
  return true;
}

}  // namespace

BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options,
                                     const BundleAdjustmentConfig& config, Map* map) {
  THROW_CHECK(map != nullptr);
  const std::string problem = options.Check();
  if (!problem.empty()) throw InputError("ba options", "", "", problem);
  Timer total;
  const double cpu_start = ProcessCpuSeconds();
  BundleAdjustmentSummary s;
  s.gauge = BaGaugeName(options.gauge);
  s.num_threads = options.num_threads;
  s.linear_solver = BaLinearSolverName(options.linear_solver);
  s.sparse_library = "SUITE_SPARSE";
  std::vector<Observation> observations;
  std::set<point3D_t> variable_points;
  s.success = RunPass(options, config, /*solve=*/true, /*first_pass=*/true, map, &s,
                      &observations, &variable_points, cpu_start);
  if (s.success && options.outlier_threshold_px > 0) {
    // Remove observations of variable points above the threshold.
    for (const Observation& o : observations) {
      if (!variable_points.count(o.point_id)) continue;
      const auto err = map->ReprojectionError(map->point(o.point_id), o.element);
      if (!err || *err > options.outlier_threshold_px) {
        map->DeleteObservation(o.element);
        ++s.observations_removed;
      }
    }
    BundleAdjustmentConfig next = config;
    for (point3D_t id : variable_points) {
      if (map->point(id).track.size() < 2) {
        map->DeletePoint(id);
        next.variable_points.erase(id);
        next.constant_points.erase(id);
        ++s.points_dropped;
      }
    }
    LOG(INFO) << "BA outliers: removed " << s.observations_removed << " observations (> "
              << options.outlier_threshold_px << " px), dropped " << s.points_dropped
              << " points";
    const bool resolve = s.observations_removed > 0 && options.resolve_after_outlier_removal;
    s.success = RunPass(options, next, resolve, /*first_pass=*/false, map, &s, &observations,
                        &variable_points, cpu_start);
    if (!resolve) s.success = true;  // the first solve's result stands
  }
  if (s.success) map->UpdateReprojectionErrors();
  s.time_s = total.ElapsedSeconds();
  LOG(INFO) << s.BriefReport();
  return s;
}

}  // namespace amloc
