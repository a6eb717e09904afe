#include "amloc/criteria/motion_only.h"

#include <cmath>
#include <memory>
#include <sstream>

#include <ceres/ceres.h>
#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "amloc/ba/motion_only.h"
#include "amloc/core/check.h"
#include "amloc/core/logging.h"
#include "amloc/criteria/camera_model_t.h"

namespace amloc {
namespace {

// q <- Exp(delta) * q on unit quaternions stored (x, y, z, w) (Eigen order).
// Written here (rather than using Ceres' EigenQuaternionManifold) so the
// perturbation side and storage order are visible next to fisher.h's.
class LeftQuaternionManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 4; }
  int TangentSize() const override { return 3; }

  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    const Eigen::Map<const Eigen::Quaterniond> q(x);
    const Eigen::Map<const Eigen::Vector3d> d(delta);
    const double angle = d.norm();
    Eigen::Quaterniond dq = Eigen::Quaterniond::Identity();
    if (angle > 0) dq = Eigen::Quaterniond(Eigen::AngleAxisd(angle, d / angle));
    Eigen::Map<Eigen::Quaterniond> out(x_plus_delta);
    out = (dq * q).normalized();
    return true;
  }

  // d Plus(x, delta) / d delta at delta = 0, 4x3 row-major. With
  // Exp(delta) ~ (w = 1, v = delta / 2):  d v / d delta = (w_q I - [v_q]_x) / 2,
  // d w / d delta = -v_q^T / 2.
  bool PlusJacobian(const double* x, double* jacobian) const override {
    const double qx = x[0], qy = x[1], qz = x[2], qw = x[3];
    Eigen::Map<Eigen::Matrix<double, 4, 3, Eigen::RowMajor>> J(jacobian);
    J << qw, qz, -qy,  //
        -qz, qw, qx,   //
        qy, -qx, qw,   //
        -qx, -qy, -qz;
    J *= 0.5;
    return true;
  }

  // Log(y * x^-1).
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    const Eigen::Map<const Eigen::Quaterniond> qy(y), qx(x);
    const Eigen::AngleAxisd aa(qy * qx.conjugate());
    double angle = aa.angle();
    Eigen::Vector3d axis = aa.axis();
    if (angle > M_PI) {
      angle = 2 * M_PI - angle;
      axis = -axis;
    }
    Eigen::Map<Eigen::Vector3d> out(y_minus_x);
    out = angle * axis;
    return true;
  }

  // d Minus(y, x) / d y at y = x, 3x4 row-major: the left inverse of
  // PlusJacobian (its columns are orthogonal with norm 1/2), 4 J^T.
  bool MinusJacobian(const double* x, double* jacobian) const override {
    double plus[12];
    PlusJacobian(x, plus);
    const Eigen::Map<const Eigen::Matrix<double, 4, 3, Eigen::RowMajor>> P(plus);
    Eigen::Map<Eigen::Matrix<double, 3, 4, Eigen::RowMajor>> J(jacobian);
    J = 4.0 * P.transpose();
    return true;
  }
};

// Whitened reprojection residual, autodiff in (q, c).
struct ReprojectionCost {
  ReprojectionCost(const Camera& camera, const PoseObservation& obs)
      : model(camera.model), params(camera.params), point(obs.point_in_world),
        pixel(obs.pixel) {
    // information = L L^T; r = L^T e gives r^T r = e^T information e.
    const Eigen::LLT<Eigen::Matrix2d> llt(obs.information);
    sqrt_information = Eigen::Matrix2d(llt.matrixL()).transpose();
  }

  template <typename T>
  bool operator()(const T* q_ptr, const T* c_ptr, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_ptr);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> c(c_ptr);
    const Eigen::Matrix<T, 3, 1> diff = point.cast<T>() - c;
    const Eigen::Matrix<T, 3, 1> p = q.conjugate() * diff;  // R^T (X - c)
    const T u = p.x() / p.z(), v = p.y() / p.z();
    T px, py;
    criteria_internal::ImgFromCamT(model, params.data(), u, v, &px, &py);
    const Eigen::Matrix<T, 2, 1> e(px - T(pixel.x()), py - T(pixel.y()));
    const Eigen::Matrix<T, 2, 1> r = sqrt_information.cast<T>() * e;
    residual[0] = r(0);
    residual[1] = r(1);
    return true;
  }

  CameraModelId model;
  std::vector<double> params;
  Eigen::Vector3d point;
  Eigen::Vector2d pixel;
  Eigen::Matrix2d sqrt_information;
};

struct PoseBlocks {
  double q[4];  // x, y, z, w
  double c[3];
};

PoseBlocks BlocksFromPose(const Rigid3d& world_from_cam) {
  PoseBlocks b;
  const Eigen::Quaterniond q = world_from_cam.rotation.normalized();
  b.q[0] = q.x();
  b.q[1] = q.y();
  b.q[2] = q.z();
  b.q[3] = q.w();
  for (int i = 0; i < 3; ++i) b.c[i] = world_from_cam.translation(i);
  return b;
}

ceres::LossFunction* MakeLoss(MotionOnlyRefineOptions::Loss loss, double scale) {
  switch (loss) {
    case MotionOnlyRefineOptions::Loss::kNone: return nullptr;
    case MotionOnlyRefineOptions::Loss::kHuber: return new ceres::HuberLoss(scale);
    case MotionOnlyRefineOptions::Loss::kCauchy: return new ceres::CauchyLoss(scale);
  }
  return nullptr;
}

void BuildProblem(const Camera& camera, const std::vector<PoseObservation>& observations,
                  MotionOnlyRefineOptions::Loss loss, double scale, PoseBlocks* blocks,
                  ceres::Problem* problem) {
  for (const PoseObservation& obs : observations) {
    auto* cost = new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3>(
        new ReprojectionCost(camera, obs));
    problem->AddResidualBlock(cost, MakeLoss(loss, scale), blocks->q, blocks->c);
  }
  problem->SetManifold(blocks->q, new LeftQuaternionManifold);
}

}  // namespace

std::vector<PoseObservation> VisibleObservations(const Map& map, const Camera& camera,
                                                 const Rigid3d& world_from_cam,
                                                 const FisherOptions& options,
                                                 const PointWeightFn& weight) {
  std::vector<PoseObservation> out;
  const double sigma2 = options.pixel_sigma * options.pixel_sigma;
  const Eigen::Matrix3d R = world_from_cam.rotation.toRotationMatrix();
  Matrix23d Jp;
  for (const auto& [id, point] : map.points()) {
    if (options.max_depth > 0 &&
        R.col(2).dot(point.xyz - world_from_cam.translation) > options.max_depth)
      continue;
    const auto pixel = ProjectWithJacobians(camera, world_from_cam, point.xyz, nullptr, &Jp,
                                            options.min_depth);
    if (!pixel || !camera.InImage(*pixel)) continue;
    const double w = weight ? weight(point) : 1.0;
    if (!(w > 0)) continue;
    Eigen::Matrix2d sigma_f = sigma2 * Eigen::Matrix2d::Identity();
    if (options.use_point_covariance && point.covariance)
      sigma_f += Jp * (*point.covariance) * Jp.transpose();
    out.push_back({point.xyz, *pixel, w * sigma_f.inverse()});
  }
  return out;
}

std::optional<Matrix6d> MotionOnlyCovariance(const Camera& camera,
                                             const Rigid3d& world_from_cam,
                                             const std::vector<PoseObservation>& observations,
                                             const MotionOnlyCovarianceOptions& options) {
  // Fewer than 6 residuals: rank < 6 for sure. (Ceres' DENSE_SVD sees only
  // min(rows, cols) singular values and would not notice.)
  if (2 * observations.size() < 6) return std::nullopt;
  PoseBlocks blocks = BlocksFromPose(world_from_cam);
  ceres::Problem problem;
  BuildProblem(camera, observations, MotionOnlyRefineOptions::Loss::kNone, 0.0, &blocks,
               &problem);
  ceres::Covariance::Options copts;
  copts.algorithm_type = options.dense_svd ? ceres::DENSE_SVD : ceres::SPARSE_QR;
  copts.min_reciprocal_condition_number = options.min_reciprocal_condition_number;
  copts.num_threads = options.num_threads;
  copts.null_space_rank = 0;
  ceres::Covariance covariance(copts);
  const std::vector<std::pair<const double*, const double*>> pairs = {
      {blocks.q, blocks.q}, {blocks.q, blocks.c}, {blocks.c, blocks.c}};
  if (!covariance.Compute(pairs, &problem)) return std::nullopt;
  const std::vector<const double*> order = {blocks.q, blocks.c};
  Eigen::Matrix<double, 6, 6, Eigen::RowMajor> cov;
  if (!covariance.GetCovarianceMatrixInTangentSpace(order, cov.data())) return std::nullopt;
  return Matrix6d(cov);
}

std::string MotionOnlyRefineOptions::Check() const {
  std::ostringstream s;
  if (loss != Loss::kNone && !(loss_scale > 0)) s << "loss_scale must be > 0; ";
  if (max_iterations < 1) s << "max_iterations must be >= 1; ";
  return s.str();
}

MotionOnlyRefineSummary RefinePoseMotionOnly(const Camera& camera,
                                             const std::vector<PoseObservation>& observations,
                                             const MotionOnlyRefineOptions& options,
                                             Rigid3d* world_from_cam) {
  THROW_CHECK(world_from_cam != nullptr);
  const std::string problems = options.Check();
  THROW_CHECK_MSG(problems.empty(), problems);
  MotionOnlyRefineSummary summary;
  if (observations.empty()) return summary;
  // The project's one motion-only refinement (ba/motion_only.h), on
  // cam_from_world; the whitening W = L^T of information = L L^T is the one
  // of the covariance problem above.
  std::vector<MotionOnlyObservation> mo(observations.size());
  for (size_t i = 0; i < observations.size(); ++i) {
    mo[i].point_in_world = observations[i].point_in_world;
    mo[i].observed = observations[i].pixel;
    const Eigen::LLT<Eigen::Matrix2d> llt(observations[i].information);
    mo[i].sqrt_information = Eigen::Matrix2d(llt.matrixL()).transpose();
  }
  MotionOnlyOptions mopt;
  switch (options.loss) {
    case MotionOnlyRefineOptions::Loss::kNone: mopt.loss = BaLoss::kTrivial; break;
    case MotionOnlyRefineOptions::Loss::kHuber: mopt.loss = BaLoss::kHuber; break;
    case MotionOnlyRefineOptions::Loss::kCauchy: mopt.loss = BaLoss::kCauchy; break;
  }
  if (options.loss != MotionOnlyRefineOptions::Loss::kNone) mopt.loss_scale = options.loss_scale;
  mopt.max_iterations = options.max_iterations;
  mopt.function_tolerance = options.function_tolerance;
  mopt.gradient_tolerance = options.gradient_tolerance;
  mopt.parameter_tolerance = options.parameter_tolerance;
  Rigid3d cam_from_world = world_from_cam->Inverse();
  const MotionOnlySummary s = MotionOnlyBundleAdjust(camera, mo, mopt, &cam_from_world);
  summary.converged = s.usable;
  summary.iterations = s.iterations;
  summary.initial_cost = s.initial_cost;
  summary.final_cost = s.final_cost;
  if (s.usable) *world_from_cam = cam_from_world.Inverse();
  return summary;
}

}  // namespace amloc
