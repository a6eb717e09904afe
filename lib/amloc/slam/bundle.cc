#include "amloc/slam/bundle.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <vector>

#include <Eigen/Eigenvalues>

#include "amloc/ba/bundle_adjustment.h"
#include "amloc/ba/motion_only.h"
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

double ReprojectionChi2(const Rigid3d& cam_from_world, const Eigen::Vector3d& point,
                        const Eigen::Vector2d& normalized, double sigma_px, double focal) {
  const Eigen::Vector3d p = cam_from_world * point;
  if (p.z() <= 1e-9) return std::numeric_limits<double>::infinity();
  const double s = focal / sigma_px;
  return s * s * (p.hnormalized() - normalized).squaredNorm();
}

PoseRefineResult RefinePose(const Rigid3d& initial, const std::vector<PoseObservation>& obs,
                            double focal, const PoseRefineOptions& o,
                            const std::optional<MotionOnlyPosePrior>& prior) {
  THROW_CHECK_MSG(o.Check().empty(), o.Check());
  // ba's motion-only BA on a PINHOLE camera (f, f, 0, 0): observing f * n
  // with W = I / sigma gives exactly the residual (f / sigma) (pi - n).
  const Camera camera = Camera::Pinhole(1, 1, 1, focal, focal, 0.0, 0.0);
  std::vector<MotionOnlyObservation> mo(obs.size());
  for (size_t i = 0; i < obs.size(); ++i) {
    mo[i].point_in_world = obs[i].point_in_world;
    mo[i].observed = focal * obs[i].normalized;
    mo[i].sqrt_information = Eigen::Matrix2d::Identity() / obs[i].sigma_px;
  }
  MotionOnlyOptions mopt;
  mopt.loss = BaLoss::kHuber;
  mopt.loss_scale = std::sqrt(o.huber_chi2);
  mopt.max_iterations = o.max_iterations;
  mopt.rounds = o.rounds;
  mopt.outlier_chi2 = o.outlier_chi2;
  mopt.prior = prior;
  PoseRefineResult result;
  result.cam_from_world = Rigid3d(initial.rotation.normalized(), initial.translation);
  const MotionOnlySummary s = MotionOnlyBundleAdjust(camera, mo, mopt, &result.cam_from_world);
  result.inlier = s.inlier;
  result.num_inliers = s.num_inliers;
  result.has_covariance = PoseCovariance(result.cam_from_world, obs, &result.inlier, focal,
                                         &result.covariance, &result.variance_factor);
  return result;
}

bool PoseCovariance(const Rigid3d& cam_from_world, const std::vector<PoseObservation>& obs,
                    const std::vector<char>* use, double focal,
                    Eigen::Matrix<double, 6, 6>* covariance, double* variance_factor) {
  THROW_CHECK(use == nullptr || use->size() == obs.size());
  // X_c = R_cw (X - c) with R_cw = R_wc^T; R_wc <- Exp(dtheta) R_wc gives
  // dX_c/dtheta = R_cw [X - c]x, and dX_c/dc = -R_cw.
  const Eigen::Matrix3d r_cw = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d c = cam_from_world.CentreOfCamFromWorld();
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Zero();
  std::vector<double> chi2;  // every observation in front, used or not
  int n = 0;
  for (size_t i = 0; i < obs.size(); ++i) {
    const Eigen::Vector3d d = obs[i].point_in_world - c;
    const Eigen::Vector3d x = r_cw * d;
    if (!(x.z() > 1e-9)) continue;
    const double s = focal / obs[i].sigma_px;
    chi2.push_back(s * s * (x.hnormalized() - obs[i].normalized).squaredNorm());
    if (use && !(*use)[i]) continue;
    Eigen::Matrix<double, 2, 3> proj;
    proj << 1.0 / x.z(), 0.0, -x.x() / (x.z() * x.z()),  //
        0.0, 1.0 / x.z(), -x.y() / (x.z() * x.z());
    Eigen::Matrix3d skew;
    skew << 0.0, -d.z(), d.y(),  //
        d.z(), 0.0, -d.x(),      //
        -d.y(), d.x(), 0.0;
    Eigen::Matrix<double, 2, 6> j;
    j.leftCols<3>() = s * proj * r_cw * skew;
    j.rightCols<3>() = -s * proj * r_cw;
    info += j.transpose() * j;
    ++n;
  }
  if (n < 4) return false;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(info);
  if (eig.info() != Eigen::Success) return false;
  const double lmax = eig.eigenvalues()(5);
  if (!(lmax > 0) || !(eig.eigenvalues()(0) > 1e-12 * lmax)) return false;
  // The residuals' scale: median chi2 over that of chi2 with 2 dof (2 ln 2).
  std::nth_element(chi2.begin(), chi2.begin() + chi2.size() / 2, chi2.end());
  const double factor = std::max(1.0, chi2[chi2.size() / 2] / (2.0 * std::log(2.0)));
  *covariance = factor * eig.eigenvectors() * eig.eigenvalues().cwiseInverse().asDiagonal() *
                eig.eigenvectors().transpose();
  *variance_factor = factor;
  return true;
}

BundleSummary SolveBundle(BundleProblem* bp, const BundleOptions& o) {
  THROW_CHECK_MSG(o.Check().empty(), o.Check());
  THROW_CHECK_EQ(bp->camera_fixed.size(), bp->cams_from_world.size());
  BundleSummary out;
  Timer timer;
  if (bp->observations.empty()) return out;
  // The problem as a Map for lib/amloc/ba: one PINHOLE camera (f, f, 0, 0),
  // so that a feature at f * normalized has the pixel residual
  // f * (pi(R X + t) - normalized); keyframe i + 1 = camera i, point j + 1 =
  // point j, one feature per observation. The distinct sigmas become
  // pyramid "levels" with BundleAdjustmentOptions::level_sigma_px, which
  // whitens each residual by its sigma.
  const size_t nc = bp->cams_from_world.size();
  Map map;
  map.AddCamera(Camera::Pinhole(1, 1, 1, bp->focal, bp->focal, 0.0, 0.0));
  BundleAdjustmentOptions ba;
  std::map<double, uint8_t> level_of_sigma;
  std::vector<std::vector<int>> obs_of_cam(nc);
  for (size_t k = 0; k < bp->observations.size(); ++k) {
    const BundleObservation& ob = bp->observations[k];
    THROW_CHECK(ob.camera >= 0 && static_cast<size_t>(ob.camera) < nc);
    THROW_CHECK(ob.point >= 0 && static_cast<size_t>(ob.point) < bp->points.size());
    obs_of_cam[ob.camera].push_back(static_cast<int>(k));
    if (!level_of_sigma.count(ob.sigma_px)) {
      THROW_CHECK_MSG(level_of_sigma.size() < 256, "more than 256 distinct sigmas");
      level_of_sigma[ob.sigma_px] = static_cast<uint8_t>(level_of_sigma.size());
      ba.level_sigma_px.push_back(ob.sigma_px);
    }
  }
  for (size_t i = 0; i < nc; ++i) {
    Keyframe kf;
    kf.id = static_cast<keyframe_t>(i + 1);
    kf.camera_id = 1;
    kf.cam_from_world = Rigid3d(bp->cams_from_world[i].rotation.normalized(),
                                bp->cams_from_world[i].translation);
    for (int k : obs_of_cam[i]) {
      Feature f;
      f.xy = bp->focal * bp->observations[k].normalized;
      f.level = level_of_sigma.at(bp->observations[k].sigma_px);
      kf.features.push_back(f);
    }
    map.AddKeyframe(std::move(kf));
  }
  for (size_t j = 0; j < bp->points.size(); ++j) {
    Point3D p;
    p.id = static_cast<point3D_t>(j + 1);
    p.xyz = bp->points[j];
    map.AddPoint(std::move(p));
  }
  std::vector<int> used(nc, 0);
  for (const BundleCentrePrior& prior : bp->centre_priors) {
    THROW_CHECK(prior.camera >= 0 && static_cast<size_t>(prior.camera) < nc);
    THROW_CHECK(prior.relative_to >= -1 && prior.relative_to < static_cast<int>(nc));
    used[prior.camera] = 1;
    if (prior.relative_to >= 0) used[prior.relative_to] = 1;
  }
  for (size_t i = 0; i < nc; ++i) {
    for (size_t n = 0; n < obs_of_cam[i].size(); ++n) {
      const BundleObservation& ob = bp->observations[obs_of_cam[i][n]];
      map.AddObservation(static_cast<point3D_t>(ob.point + 1),
                         {static_cast<keyframe_t>(i + 1), static_cast<feature_t>(n)});
      used[i] = 1;
    }
  }
  // Free cameras and all points vary; fixed cameras are constant; with no
  // fixed camera among the used ones, the first used one is.
  BundleAdjustmentConfig config;
  bool any_fixed = false;
  for (size_t i = 0; i < nc; ++i) any_fixed |= used[i] && bp->camera_fixed[i];
  for (size_t i = 0; i < nc; ++i) {
    if (!used[i]) continue;
    const keyframe_t id = static_cast<keyframe_t>(i + 1);
    if (bp->camera_fixed[i] || !any_fixed) {
      config.constant_keyframes.insert(id);
      any_fixed = true;
    } else {
      config.variable_keyframes.insert(id);
    }
  }
  for (size_t j = 0; j < bp->points.size(); ++j) {
    if (!map.point(static_cast<point3D_t>(j + 1)).track.empty()) {
      config.variable_points.insert(static_cast<point3D_t>(j + 1));
    }
  }
  for (const BundleCentrePrior& prior : bp->centre_priors) {
    CentrePrior c;
    c.keyframe = static_cast<keyframe_t>(prior.camera + 1);
    if (prior.relative_to >= 0) c.relative_to = static_cast<keyframe_t>(prior.relative_to + 1);
    c.value = prior.value;
    c.sqrt_information = prior.sqrt_information;
    config.centre_priors.push_back(c);
  }
  ba.loss = BaLoss::kHuber;
  ba.loss_scale_px = std::sqrt(o.huber_chi2);
  ba.gauge = BaGauge::kNone;  // the constant cameras hold the gauge
  ba.linear_solver = BaLinearSolver::kSparseSchur;
  ba.max_iterations = o.max_iterations;
  ba.num_threads = o.num_threads;
  // Ceres' default tolerances (what this solver used before it moved to ba).
  ba.function_tolerance = 1e-6;
  ba.gradient_tolerance = 1e-10;
  ba.parameter_tolerance = 1e-8;
  const BundleAdjustmentSummary s = BundleAdjust(ba, config, &map);
  out.usable = s.success;
  out.centre_priors = s.num_centre_priors;
  out.iterations = s.iterations;
  out.initial_cost = s.initial_cost;
  out.final_cost = s.final_cost;
  if (out.usable) {
    for (size_t i = 0; i < nc; ++i) {
      bp->cams_from_world[i] = map.keyframe(static_cast<keyframe_t>(i + 1)).cam_from_world;
    }
    for (size_t j = 0; j < bp->points.size(); ++j) {
      bp->points[j] = map.point(static_cast<point3D_t>(j + 1)).xyz;
    }
  }
  out.seconds = timer.ElapsedSeconds();
  return out;
}

}  // namespace amloc::slam
