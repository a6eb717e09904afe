#include "amloc/ba/motion_only.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>

#include <ceres/ceres.h>

#include "amloc/ba/reprojection.h"
#include "amloc/core/check.h"

namespace amloc {

std::string MotionOnlyOptions::Check() const {
  if (!(loss_scale > 0) || !std::isfinite(loss_scale)) return "loss_scale must be > 0";
  if (max_iterations < 1 || rounds < 1) return "max_iterations and rounds must be >= 1";
  if (!(function_tolerance >= 0) || !(gradient_tolerance >= 0) || !(parameter_tolerance >= 0)) {
    return "tolerances must be >= 0";
  }
  if (!std::isfinite(outlier_chi2)) return "outlier_chi2 must be finite";
  if (min_observations < 3) return "min_observations must be >= 3";
  if (prior) {
    for (double v : {prior->sigma_tilt_rad, prior->sigma_yaw_rad, prior->sigma_centre_m})
      if (!(v > 0) || !std::isfinite(v)) return "prior sigmas must be > 0 and finite";
    if (!prior->cam_from_world.translation.allFinite() ||
        !prior->cam_from_world.rotation.coeffs().allFinite())
      return "prior pose must be finite";
  }
  return "";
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

// W (pi(R X + t) - x) with the point and the intrinsics constant: the
// analytic residual of reprojection.h, pose block only.
class PoseOnlyCost final : public ceres::SizedCostFunction<2, 7> {
 public:
  // `params` (the camera's) must outlive the cost function.
  PoseOnlyCost(CameraModelId model, const double* params, const MotionOnlyObservation& o)
      : model_(model), params_(params), o_(o) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    double r[2];
    Eigen::Matrix<double, 2, 7, Eigen::RowMajor> J;
    const bool want_j = jacobians != nullptr && jacobians[0] != nullptr;
    if (!EvaluateReprojection(model_, parameters[0], o_.point_in_world.data(), params_,
                              o_.observed, r, want_j ? J.data() : nullptr)) {
      return false;
    }
    Eigen::Map<Eigen::Vector2d> res(residuals);
    res = o_.sqrt_information * Eigen::Vector2d(r[0], r[1]);
    if (want_j) {
      Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> d_res_d_pose(jacobians[0]);
      d_res_d_pose = o_.sqrt_information * J;
    }
    return true;
  }

 private:
  CameraModelId model_;
  const double* params_;
  const MotionOnlyObservation& o_;
};

// The pose prior's six residuals (header), autodiff on the 7-vector block.
struct PosePriorCost {
  PosePriorCost(const MotionOnlyPosePrior& p)
      : q_wc_prior(p.cam_from_world.rotation.normalized().conjugate()),
        c_prior(p.cam_from_world.CentreOfCamFromWorld()),
        inv_rot(1.0 / p.sigma_tilt_rad, 1.0 / p.sigma_tilt_rad, 1.0 / p.sigma_yaw_rad),
        inv_centre(1.0 / p.sigma_centre_m) {}

  template <typename T>
  bool operator()(const T* pose, T* residuals) const {
    const Eigen::Quaternion<T> q_cw(pose[3], pose[0], pose[1], pose[2]);
    const Eigen::Quaternion<T> q_wc = q_cw.conjugate();
    const Eigen::Quaternion<T> q_e = q_wc * q_wc_prior.conjugate().cast<T>();
    const T sign = q_e.w() < T(0) ? T(-1) : T(1);
    const Eigen::Matrix<T, 3, 1> t(pose[4], pose[5], pose[6]);
    const Eigen::Matrix<T, 3, 1> c = -(q_wc * t);
    for (int k = 0; k < 3; ++k) {
      residuals[k] = T(2) * sign * q_e.vec()[k] * T(inv_rot[k]);
      residuals[3 + k] = (c[k] - T(c_prior[k])) * T(inv_centre);
    }
    return true;
  }

  Eigen::Quaterniond q_wc_prior;
  Eigen::Vector3d c_prior;
  Eigen::Vector3d inv_rot;
  double inv_centre;
};

}  // namespace

namespace {
double SquaredError(const Camera& camera, const Pose7& pose, const MotionOnlyObservation& o) {
  double r[2];
  if (!EvaluateReprojection(camera.model, pose.data(), o.point_in_world.data(),
                            camera.params.data(), o.observed, r)) {
    return std::numeric_limits<double>::infinity();
  }
  return (o.sqrt_information * Eigen::Vector2d(r[0], r[1])).squaredNorm();
}
}  // namespace

double MotionOnlySquaredError(const Camera& camera, const Rigid3d& cam_from_world,
                              const MotionOnlyObservation& o) {
  return SquaredError(camera, ToPose7(cam_from_world), o);
}

MotionOnlySummary MotionOnlyBundleAdjust(const Camera& camera,
                                         const std::vector<MotionOnlyObservation>& observations,
                                         const MotionOnlyOptions& options,
                                         Rigid3d* cam_from_world) {
  THROW_CHECK(cam_from_world != nullptr);
  const std::string problems = options.Check();
  THROW_CHECK_MSG(problems.empty(), problems);
  THROW_CHECK_EQ(camera.params.size(), CameraModelNumParams(camera.model));
  const bool classify = options.outlier_chi2 > 0;
  MotionOnlySummary summary;
  summary.inlier.assign(observations.size(), 1);
  Pose7 pose = ToPose7(*cam_from_world);
  std::unique_ptr<ceres::Manifold> manifold = CreatePoseManifold();
  std::unique_ptr<ceres::LossFunction> loss;
  switch (options.loss) {
    case BaLoss::kTrivial: break;
    case BaLoss::kHuber: loss = std::make_unique<ceres::HuberLoss>(options.loss_scale); break;
    case BaLoss::kCauchy: loss = std::make_unique<ceres::CauchyLoss>(options.loss_scale); break;
  }
  const int rounds = classify ? options.rounds : 1;
  for (int round = 0; round < rounds; ++round) {
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    const Pose7 start = pose;
    int used = 0;
    for (size_t i = 0; i < observations.size(); ++i) {
      if (!summary.inlier[i]) continue;
      if (!std::isfinite(SquaredError(camera, start, observations[i]))) continue;
      problem.AddResidualBlock(
          new PoseOnlyCost(camera.model, camera.params.data(), observations[i]), loss.get(),
          pose.data());
      ++used;
    }
    if (used < options.min_observations) break;
    if (options.prior) {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PosePriorCost, 6, 7>(new PosePriorCost(*options.prior)),
          nullptr, pose.data());
    }
    problem.SetManifold(pose.data(), manifold.get());
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = options.max_iterations;
    so.function_tolerance = options.function_tolerance;
    so.gradient_tolerance = options.gradient_tolerance;
    so.parameter_tolerance = options.parameter_tolerance;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary cs;
    ceres::Solve(so, &problem, &cs);
    summary.usable = cs.IsSolutionUsable() && std::isfinite(cs.final_cost);
    if (summary.rounds_solved == 0) summary.initial_cost = cs.initial_cost;
    summary.final_cost = cs.final_cost;
    summary.iterations += static_cast<int>(cs.iterations.size());
    ++summary.rounds_solved;
    if (!summary.usable) {
      pose = start;
      break;
    }
    if (classify) {
      const Pose7 current = ToPose7(FromPose7(pose));  // normalised quaternion
      for (size_t i = 0; i < observations.size(); ++i) {
        summary.inlier[i] = SquaredError(camera, current, observations[i]) < options.outlier_chi2;
      }
    }
  }
  if (summary.usable) *cam_from_world = FromPose7(pose);
  if (!classify) {
    for (size_t i = 0; i < observations.size(); ++i) {
      summary.inlier[i] = std::isfinite(MotionOnlySquaredError(camera, *cam_from_world,
                                                               observations[i]));
    }
  }
  if (summary.rounds_solved == 0 && classify) {
    std::fill(summary.inlier.begin(), summary.inlier.end(), 0);
  }
  summary.num_inliers =
      static_cast<int>(std::count(summary.inlier.begin(), summary.inlier.end(), 1));
  return summary;
}

}  // namespace amloc
