#include "amloc/slam/bundle.h"

#include <cmath>
#include <limits>

#include <ceres/ceres.h>

#include "amloc/core/check.h"
#include "amloc/core/timer.h"

namespace amloc::slam {

std::string PoseRefineOptions::Check() const {
  if (rounds < 1 || max_iterations < 1) return "rounds and max_iterations must be >= 1";
  if (!(huber_chi2 > 0) || !(outlier_chi2 > 0)) return "chi2 thresholds must be > 0";
  return "";
}

std::string BundleOptions::Check() const {
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (!(huber_chi2 > 0)) return "huber_chi2 must be > 0";
  if (num_threads < 1) return "num_threads must be >= 1";
  return "";
}

namespace {

struct ReprojectionCost {
  ReprojectionCost(const Eigen::Vector2d& n, double scale) : n_(n), scale_(scale) {}
  template <typename T>
  bool operator()(const T* q, const T* t, const T* x, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rot(q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> trans(t);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> point(x);
    const Eigen::Matrix<T, 3, 1> p = rot * point + trans;
    // Points behind the camera get a large but finite residual.
    if (p.z() <= T(1e-9)) {
      residual[0] = T(scale_) * T(10);
      residual[1] = T(scale_) * T(10);
      return true;
    }
    residual[0] = T(scale_) * (p.x() / p.z() - T(n_.x()));
    residual[1] = T(scale_) * (p.y() / p.z() - T(n_.y()));
    return true;
  }
  Eigen::Vector2d n_;
  double scale_;
};

// Pose-only variant: the point is a constant.
struct PoseOnlyCost {
  PoseOnlyCost(const Eigen::Vector3d& X, const Eigen::Vector2d& n, double scale)
      : X_(X), inner_(n, scale) {}
  template <typename T>
  bool operator()(const T* q, const T* t, T* residual) const {
    const T x[3] = {T(X_.x()), T(X_.y()), T(X_.z())};
    return inner_(q, t, x, residual);
  }
  Eigen::Vector3d X_;
  ReprojectionCost inner_;
};

}  // namespace

double ReprojectionChi2(const Rigid3d& cam_from_world, const Eigen::Vector3d& point,
                        const Eigen::Vector2d& normalized, double sigma_px, double focal) {
  const Eigen::Vector3d p = cam_from_world * point;
  if (p.z() <= 1e-9) return std::numeric_limits<double>::infinity();
  const double s = focal / sigma_px;
  return s * s * (p.hnormalized() - normalized).squaredNorm();
}

PoseRefineResult RefinePose(const Rigid3d& initial, const std::vector<PoseObservation>& obs,
                            double focal, const PoseRefineOptions& o) {
  THROW_CHECK_MSG(o.Check().empty(), o.Check());
  PoseRefineResult result;
  result.cam_from_world = initial;
  result.inlier.assign(obs.size(), 1);
  if (obs.size() < 3) {
    std::fill(result.inlier.begin(), result.inlier.end(), 0);
    return result;
  }
  Eigen::Quaterniond q = initial.rotation.normalized();
  Eigen::Vector3d t = initial.translation;
  for (int round = 0; round < o.rounds; ++round) {
    ceres::Problem::Options po;
    po.manifold_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    int used = 0;
    for (size_t i = 0; i < obs.size(); ++i) {
      if (!result.inlier[i]) continue;
      auto* cost = new ceres::AutoDiffCostFunction<PoseOnlyCost, 2, 4, 3>(
          new PoseOnlyCost(obs[i].point_in_world, obs[i].normalized, focal / obs[i].sigma_px));
      problem.AddResidualBlock(cost, new ceres::HuberLoss(std::sqrt(o.huber_chi2)),
                               q.coeffs().data(), t.data());
      ++used;
    }
    if (used < 3) break;
    problem.SetManifold(q.coeffs().data(), new ceres::EigenQuaternionManifold);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = o.max_iterations;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    q.normalize();
    const Rigid3d pose(q, t);
    for (size_t i = 0; i < obs.size(); ++i) {
      result.inlier[i] = ReprojectionChi2(pose, obs[i].point_in_world, obs[i].normalized,
                                          obs[i].sigma_px, focal) < o.outlier_chi2;
    }
  }
  result.cam_from_world = Rigid3d(q.normalized(), t);
  result.num_inliers = static_cast<int>(std::count(result.inlier.begin(), result.inlier.end(), 1));
  return result;
}

BundleSummary SolveBundle(BundleProblem* bp, const BundleOptions& o) {
  THROW_CHECK_MSG(o.Check().empty(), o.Check());
  THROW_CHECK_EQ(bp->camera_fixed.size(), bp->cams_from_world.size());
  BundleSummary out;
  Timer timer;
  if (bp->observations.empty()) return out;
  const size_t nc = bp->cams_from_world.size();
  std::vector<Eigen::Vector4d> qs(nc);
  std::vector<Eigen::Vector3d> ts(nc);
  for (size_t i = 0; i < nc; ++i) {
    qs[i] = bp->cams_from_world[i].rotation.normalized().coeffs();
    ts[i] = bp->cams_from_world[i].translation;
  }
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  std::vector<char> cam_used(nc, 0);
  for (const auto& ob : bp->observations) {
    auto* cost = new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 3>(
        new ReprojectionCost(ob.normalized, bp->focal / ob.sigma_px));
    problem.AddResidualBlock(cost, new ceres::HuberLoss(std::sqrt(o.huber_chi2)),
                             qs[ob.camera].data(), ts[ob.camera].data(),
                             bp->points[ob.point].data());
    cam_used[ob.camera] = 1;
  }
  bool any_fixed = false;
  for (size_t i = 0; i < nc; ++i) any_fixed |= cam_used[i] && bp->camera_fixed[i];
  for (size_t i = 0; i < nc; ++i) {
    if (!cam_used[i]) continue;
    problem.SetManifold(qs[i].data(), new ceres::EigenQuaternionManifold);
    if (bp->camera_fixed[i] || (!any_fixed)) {
      problem.SetParameterBlockConstant(qs[i].data());
      problem.SetParameterBlockConstant(ts[i].data());
      any_fixed = true;  // only the first camera when none was fixed
    }
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_SCHUR;
  so.max_num_iterations = o.max_iterations;
  so.num_threads = o.num_threads;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  out.usable = summary.IsSolutionUsable();
  out.iterations = static_cast<int>(summary.iterations.size());
  out.initial_cost = summary.initial_cost;
  out.final_cost = summary.final_cost;
  if (out.usable) {
    for (size_t i = 0; i < nc; ++i) {
      bp->cams_from_world[i] = Rigid3d(Eigen::Quaterniond(qs[i]).normalized(), ts[i]);
    }
  }
  out.seconds = timer.ElapsedSeconds();
  return out;
}

}  // namespace amloc::slam
