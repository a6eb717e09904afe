// Bundle adjustment on synthetic rooms: recovery to noise-derived
// tolerances, exact problem sizes, the gauge, local windows, robust loss with
// gross outliers, covariances against an independent dense (J^T J)^-1, rank
// deficiency, failure handling.
#include "amloc/ba/bundle_adjustment.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

// A perturbed room whose first two keyframes carry their true poses, so that
// the default gauge (first keyframe + baseline) coincides with the truth's.
SynthScene MakeScene(double pixel_noise, int64_t landmarks = 4000, int keyframes = 6,
                     uint64_t seed = 3) {
  SynthOptions o;
  o.seed = seed;
  o.num_landmarks = landmarks;
  o.num_keyframes = keyframes;
  o.pixel_noise = pixel_noise;
  o.point_noise = 0.1;
  o.pose_noise_translation = 0.1;
  o.pose_noise_rotation = 0.02;
  SynthScene s = SynthesizeRoom(o);
  auto it = s.truth.keyframes().begin();
  for (int i = 0; i < 2; ++i, ++it) s.map.keyframe(it->first).cam_from_world = it->second.cam_from_world;
  return s;
}

TEST(BundleAdjustment, RecoversPosesAndPointsToNoiseLevel) {
  const double sigma = 0.5;  // px
  SynthScene s = MakeScene(sigma);
  BundleAdjustmentOptions options;
  options.covariance = BaCovariance::kAll;
  const BundleAdjustmentSummary sum =
      BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
  ASSERT_TRUE(sum.success) << sum.message;
  EXPECT_EQ(sum.termination, "CONVERGENCE");
  EXPECT_LT(sum.final_cost, sum.initial_cost);
  ASSERT_EQ(sum.covariance_status, CovarianceStatus::kOk);
  // At the least-squares optimum E[sum |r|^2] = sigma^2 (2 N - p), p the
  // effective parameters: RMSE = sigma sqrt((2N - p) / N).
  const double n = sum.num_residual_blocks;
  const double expected = sigma * std::sqrt((2 * n - sum.num_effective_parameters) / n);
  EXPECT_NEAR(sum.final_rmse_px, expected, 0.05 * expected) << sum.BriefReport();
  // The errors against the truth (same gauge: the first keyframe and the
  // baseline are exact) follow the BA's own covariance scaled by sigma^2:
  // marginally e^T (sigma^2 C)^-1 e ~ chi^2(3) per point. The points share
  // one realisation of the pose and scale errors (the short first baseline
  // makes the scale the largest shared term), so an average over the points
  // of one scene is not the ensemble mean 3; the tails still bound it: the
  // 99th percentile stays below chi^2(3)'s 99.9% quantile 16.27.
  std::vector<double> nees;
  for (const auto& [id, p] : s.map.points()) {
    const Eigen::Vector3d e = p.xyz - s.truth.point(id).xyz;
    ASSERT_TRUE(p.covariance.has_value());
    nees.push_back(e.dot((sigma * sigma * *p.covariance).inverse() * e));
  }
  std::sort(nees.begin(), nees.end());
  EXPECT_LT(nees[nees.size() * 99 / 100], 16.27);
  EXPECT_GT(nees[nees.size() / 2], 0.1);  // not absurdly over-confident
  // Keyframes after the two gauge ones: 6-dof NEES below chi^2(6) 99.9% = 22.5.
  int k = 0;
  for (const auto& [id, kf] : s.map.keyframes()) {
    if (k++ < 2) continue;
    const Keyframe& truth = s.truth.keyframe(id);
    const Eigen::AngleAxisd d(kf.cam_from_world.rotation * truth.cam_from_world.rotation.inverse());
    Eigen::Matrix<double, 6, 1> e;
    e << d.angle() * d.axis(), kf.cam_from_world.translation - truth.cam_from_world.translation;
    ASSERT_TRUE(kf.pose_covariance.has_value());
    EXPECT_LT(e.dot((sigma * sigma * *kf.pose_covariance).inverse() * e), 22.5) << "keyframe " << id;
  }
}

TEST(BundleAdjustment, ExactProblemSizes) {
  SynthScene s = MakeScene(0.3, 2000, 5);
  const int K = static_cast<int>(s.map.keyframes().size());
  const int P = static_cast<int>(s.map.points().size());
  const int N = static_cast<int>(s.map.NumObservations());
  BundleAdjustmentOptions options;
  options.max_iterations = 3;
  const auto sum = BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
  ASSERT_TRUE(sum.success);
  EXPECT_EQ(sum.num_residual_blocks, N);
  EXPECT_EQ(sum.num_residuals, 2 * N);
  // Variable blocks: K-1 poses (first fixed) + P points; intrinsics constant.
  EXPECT_EQ(sum.num_parameter_blocks, K - 1 + P);
  EXPECT_EQ(sum.num_parameters, 7 * (K - 1) + 3 * P);
  // Tangent: 6 per free pose, 5 for the baseline-constrained second one.
  EXPECT_EQ(sum.num_effective_parameters, 6 * (K - 2) + 5 + 3 * P);
  EXPECT_EQ(sum.num_variable_keyframes, K - 1);
  EXPECT_EQ(sum.num_constant_keyframes, 1);
  EXPECT_EQ(sum.num_variable_points, P);
  EXPECT_LE(sum.iterations, 3);
}

TEST(BundleAdjustment, FirstAndBaselineGaugeHoldsExactly) {
  SynthScene s = MakeScene(0.5);
  // Perturb the second keyframe so the solve has to move it.
  auto it = s.map.mutable_keyframes().begin();
  const keyframe_t first = it->first;
  const keyframe_t second = (++it)->first;
  s.map.keyframe(second).cam_from_world.translation += Eigen::Vector3d(0.05, -0.03, 0.02);
  const Rigid3d first_before = s.map.keyframe(first).cam_from_world;
  const double baseline =
      (s.map.keyframe(second).Centre() - s.map.keyframe(first).Centre()).norm();
  const auto sum = BundleAdjust(BundleAdjustmentOptions(), BundleAdjustmentConfig::Global(s.map), &s.map);
  ASSERT_TRUE(sum.success);
  EXPECT_EQ(s.map.keyframe(first).cam_from_world.translation, first_before.translation);
  EXPECT_NEAR(RotationAngleBetween(s.map.keyframe(first).cam_from_world.rotation,
                                   first_before.rotation), 0.0, 1e-12);
  EXPECT_NEAR((s.map.keyframe(second).Centre() - s.map.keyframe(first).Centre()).norm(), baseline,
              1e-9);
}

TEST(BundleAdjustment, AutodiffGivesTheSameSolution) {
  SynthScene a = MakeScene(0.5, 2000, 5);
  SynthScene b = MakeScene(0.5, 2000, 5);
  BundleAdjustmentOptions options;
  options.function_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  options.max_iterations = 50;
  const auto sa = BundleAdjust(options, BundleAdjustmentConfig::Global(a.map), &a.map);
  options.analytic_jacobians = false;
  const auto sb = BundleAdjust(options, BundleAdjustmentConfig::Global(b.map), &b.map);
  ASSERT_TRUE(sa.success && sb.success);
  EXPECT_NEAR(sa.final_cost, sb.final_cost, 1e-9 * sa.final_cost);
  for (const auto& [id, p] : a.map.points()) {
    EXPECT_LT((p.xyz - b.map.point(id).xyz).norm(), 1e-6);
  }
}

TEST(BundleAdjustment, LocalWindowVariesOnlyTheWindow) {
  SynthScene s = MakeScene(0.5, 4000, 6);
  const Map before = s.map;
  const int window = 2;
  const auto config = BundleAdjustmentConfig::LocalWindow(s.map, window);
  // Independently: the last two keyframes, their points, and the keyframes
  // that also observe those points.
  std::set<keyframe_t> win, observers;
  for (auto it = before.keyframes().rbegin(); win.size() < 2; ++it) win.insert(it->first);
  std::set<point3D_t> pts;
  for (keyframe_t k : win) {
    for (const Feature& f : before.keyframe(k).features) {
      if (f.IsMapped()) pts.insert(f.point3D_id);
    }
  }
  for (point3D_t p : pts) {
    for (const TrackElement& e : before.point(p).track) {
      if (!win.count(e.keyframe_id)) observers.insert(e.keyframe_id);
    }
  }
  EXPECT_EQ(config.variable_keyframes, win);
  EXPECT_EQ(config.variable_points, pts);
  const auto sum = BundleAdjust(BundleAdjustmentOptions(), config, &s.map);
  ASSERT_TRUE(sum.success) << sum.message;
  EXPECT_EQ(sum.num_variable_keyframes, 2);
  EXPECT_EQ(sum.num_constant_keyframes, static_cast<int>(observers.size()));
  EXPECT_EQ(sum.num_variable_points, static_cast<int>(pts.size()));
  int moved_window = 0;
  for (const auto& [id, kf] : s.map.keyframes()) {
    const Rigid3d& b = before.keyframe(id).cam_from_world;
    const bool same = kf.cam_from_world.translation == b.translation &&
                      kf.cam_from_world.rotation.coeffs() == b.rotation.coeffs();
    if (win.count(id)) {
      moved_window += same ? 0 : 1;
    } else {
      EXPECT_TRUE(same) << "keyframe " << id << " outside the window moved";
    }
  }
  EXPECT_EQ(moved_window, 2);
  for (const auto& [id, p] : s.map.points()) {
    if (!pts.count(id)) {
      EXPECT_EQ(p.xyz, before.point(id).xyz) << "point " << id;
    }
  }
  EXPECT_LT(sum.final_cost, sum.initial_cost);
}

TEST(BundleAdjustment, GrossOutliersAreFoundWithRobustLoss) {
  SynthScene s = MakeScene(0.5, 4000, 6, 5);
  // Corrupt 10% of the observations by 30 px. An outlier is identifiable
  // only where the other views pin the point down: at most one corrupted
  // observation per point, on points seen >= 3 times (with two views the error
  // is shared between them), and across the epipolar lines: the keyframes
  // translate sideways (image x), so a horizontal shift is indistinguishable
  // from a depth change of the point; the shift is vertical (+-30 px).
  Rng rng(42);
  const size_t num_bad = s.map.NumObservations() / 10;
  std::vector<point3D_t> candidates;
  for (const auto& [id, p] : s.map.points()) {
    if (p.track.size() >= 3) candidates.push_back(id);
  }
  std::shuffle(candidates.begin(), candidates.end(), rng.engine());
  ASSERT_GE(candidates.size(), num_bad);
  std::set<std::pair<keyframe_t, feature_t>> bad;
  for (size_t i = 0; i < num_bad; ++i) {
    const auto& track = s.map.point(candidates[i]).track;
    const TrackElement e = track[rng.UniformInt(0, track.size() - 1)];
    s.map.keyframe(e.keyframe_id).features[e.feature_idx].xy +=
        Eigen::Vector2d(0, rng.Bernoulli(0.5) ? 30.0 : -30.0);
    bad.insert({e.keyframe_id, e.feature_idx});
  }
  BundleAdjustmentOptions options;
  options.loss = BaLoss::kHuber;
  options.loss_scale_px = 1.0;
  options.outlier_threshold_px = 5.0;  // 10 sigma: no inlier is above it
  const auto sum = BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
  ASSERT_TRUE(sum.success) << sum.message;
  EXPECT_EQ(sum.observations_removed, static_cast<int>(num_bad));
  EXPECT_EQ(sum.points_dropped, 0);  // every corrupted point keeps >= 2 views
  // Every corrupted observation is gone from the tracks; every point keeps two.
  for (const auto& [id, p] : s.map.points()) {
    EXPECT_GE(p.track.size(), 2u);
    for (const TrackElement& e : p.track) {
      EXPECT_EQ(bad.count({e.keyframe_id, e.feature_idx}), 0u);
    }
  }
  // After the re-solve without outliers the RMSE is at the noise level
  // (sigma sqrt((2N - p)/N) < sigma sqrt(2) = 0.71 px).
  EXPECT_LT(sum.final_rmse_px, 0.71);
}

TEST(BundleAdjustment, PointsLeftWithOneObservationAreDropped) {
  // Start at the truth (pixel noise 0.3 px) and corrupt one observation of
  // five two-view points by 40 px; with no iterations the removal acts on the
  // initial errors: exactly those five observations exceed 5 px, and their
  // points keep one observation and are dropped.
  SynthScene s = MakeScene(0.3, 2000, 5, 6);
  s.map = s.truth;
  std::vector<point3D_t> two_view;
  for (const auto& [id, p] : s.map.points()) {
    if (p.track.size() == 2) two_view.push_back(id);
  }
  ASSERT_GE(two_view.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    const TrackElement e = s.map.point(two_view[i]).track[0];
    s.map.keyframe(e.keyframe_id).features[e.feature_idx].xy += Eigen::Vector2d(0, 40);
  }
  const size_t points_before = s.map.points().size();
  const size_t observations_before = s.map.NumObservations();
  BundleAdjustmentOptions options;
  options.max_iterations = 0;
  options.outlier_threshold_px = 5.0;
  const auto sum = BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
  ASSERT_TRUE(sum.success) << sum.message;
  EXPECT_EQ(sum.observations_removed, 5);
  EXPECT_EQ(sum.points_dropped, 5);
  EXPECT_EQ(s.map.points().size(), points_before - 5);
  // 5 outliers removed, and the 5 remaining single observations unlinked.
  EXPECT_EQ(s.map.NumObservations(), observations_before - 10);
  for (int i = 0; i < 5; ++i) EXPECT_FALSE(s.map.HasPoint(two_view[i]));
  s.map.Validate("after BA");
}

// Independent residuals: Camera::Project of the map's own model.
Eigen::VectorXd Residuals(const Map& map) {
  std::vector<double> r;
  for (const auto& [id, p] : map.points()) {
    for (const TrackElement& e : p.track) {
      const Keyframe& kf = map.keyframe(e.keyframe_id);
      const Eigen::Vector2d px = *map.camera(kf.camera_id).Project(kf.cam_from_world * p.xyz);
      const Eigen::Vector2d d = px - kf.features[e.feature_idx].xy;
      r.push_back(d.x());
      r.push_back(d.y());
    }
  }
  return Eigen::Map<Eigen::VectorXd>(r.data(), r.size());
}

TEST(BundleAdjustment, CovarianceEqualsDenseInverseOfJtJ) {
  SynthScene s = MakeScene(0.3, 1500, 4, 7);
  BundleAdjustmentOptions options;
  options.gauge = BaGauge::kFixTwoKeyframes;
  options.covariance = BaCovariance::kAll;
  options.linear_solver = BaLinearSolver::kDenseSchur;
  const auto sum = BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
  ASSERT_TRUE(sum.success);
  ASSERT_EQ(sum.covariance_status, CovarianceStatus::kOk) << sum.covariance_message;
  // Free keyframes: all but the two lowest ids. Their tangents are
  // R <- Exp(dtheta) R (full rotation vector, left), t <- t + dt; then every
  // point's xyz. J by central differences of Residuals (Camera::Project).
  std::vector<keyframe_t> free_kfs;
  for (const auto& [id, kf] : s.map.keyframes()) free_kfs.push_back(id);
  free_kfs.erase(free_kfs.begin(), free_kfs.begin() + 2);
  EXPECT_EQ(sum.num_pose_covariances, static_cast<int>(free_kfs.size()));
  std::vector<point3D_t> point_ids;
  for (const auto& [id, p] : s.map.points()) point_ids.push_back(id);
  const int nk = 6 * static_cast<int>(free_kfs.size());
  const int n = nk + 3 * static_cast<int>(point_ids.size());
  const Eigen::VectorXd r0 = Residuals(s.map);
  Eigen::MatrixXd J(r0.size(), n);
  const double h = 1e-6;
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd r[2];
    for (int sign = 0; sign < 2; ++sign) {
      Map m = s.map;  // small map: a copy per column is cheap
      const double step = sign == 0 ? h : -h;
      if (k < nk) {
        Rigid3d& t = m.keyframe(free_kfs[k / 6]).cam_from_world;
        const int j = k % 6;
        if (j < 3) {
          Eigen::Vector3d w = Eigen::Vector3d::Zero();
          w[j] = step;
          t.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(w.norm(), w.normalized())) * t.rotation;
        } else {
          t.translation[j - 3] += step;
        }
      } else {
        m.point(point_ids[(k - nk) / 3]).xyz[(k - nk) % 3] += step;
      }
      r[sign] = Residuals(m);
    }
    J.col(k) = (r[0] - r[1]) / (2 * h);
  }
  const Eigen::MatrixXd C = (J.transpose() * J).inverse();
  for (size_t i = 0; i < free_kfs.size(); ++i) {
    const Matrix6d Ci = C.block(6 * i, 6 * i, 6, 6);
    ASSERT_TRUE(s.map.keyframe(free_kfs[i]).pose_covariance.has_value());
    EXPECT_MATRIX_NEAR(*s.map.keyframe(free_kfs[i]).pose_covariance, Ci, 1e-6 * Ci.cwiseAbs().maxCoeff());
  }
  for (size_t i = 0; i < point_ids.size(); ++i) {
    const Eigen::Matrix3d Ci = C.block(nk + 3 * i, nk + 3 * i, 3, 3);
    ASSERT_TRUE(s.map.point(point_ids[i]).covariance.has_value());
    EXPECT_MATRIX_NEAR(*s.map.point(point_ids[i]).covariance, Ci, 1e-5 * Ci.cwiseAbs().maxCoeff());
  }
  // The fixed keyframes are exact in this gauge.
  EXPECT_EQ(*s.map.keyframes().begin()->second.pose_covariance, Matrix6d::Zero());
}

TEST(BundleAdjustment, BaselineGaugeCovarianceHasTheBaselineNullDirection) {
  SynthScene s = MakeScene(0.3, 2000, 4, 8);
  BundleAdjustmentOptions options;
  options.covariance = BaCovariance::kPoses;
  const auto sum = BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
  ASSERT_TRUE(sum.success);
  ASSERT_EQ(sum.covariance_status, CovarianceStatus::kOk) << sum.covariance_message;
  auto it = s.map.keyframes().begin();
  const Keyframe& k0 = it->second;
  const Keyframe& k1 = (++it)->second;
  ASSERT_TRUE(k1.pose_covariance.has_value());
  // The centre c = -R^T t cannot move along the baseline direction b: the
  // variance of b^T c is 0. With the covariance's tangent [dtheta, dt]
  // (R <- Exp(dtheta) R, t <- t + dt): c' = -R^T Exp(-dtheta) (t + dt), so
  // dc = -R^T [t]x dtheta - R^T dt.
  const Eigen::Matrix3d R = k1.cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d t = k1.cam_from_world.translation;
  Eigen::Matrix3d t_hat;
  t_hat << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Eigen::Matrix<double, 3, 6> dc;
  dc << -R.transpose() * t_hat, -R.transpose();
  const Eigen::Vector3d b = (k1.Centre() - k0.Centre()).normalized();
  const Eigen::Matrix3d centre_cov = dc * *k1.pose_covariance * dc.transpose();
  EXPECT_LT(std::abs(b.dot(centre_cov * b)), 1e-9 * centre_cov.trace());
  EXPECT_GT(centre_cov.trace(), 0.0);
}

TEST(BundleAdjustment, RankDeficientCovarianceIsReportedNotCrashed) {
  SynthScene s = MakeScene(0.3, 2000, 3, 9);
  BundleAdjustmentOptions options;
  options.gauge = BaGauge::kNone;  // 7 free gauge dof
  options.covariance = BaCovariance::kAll;
  options.max_iterations = 5;
  const auto sum = BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
  EXPECT_TRUE(sum.success);
  EXPECT_EQ(sum.covariance_status, CovarianceStatus::kRankDeficient);
  EXPECT_FALSE(sum.covariance_message.empty());
  for (const auto& [id, p] : s.map.points()) EXPECT_FALSE(p.covariance.has_value());
}

TEST(BundleAdjustment, FailingSolveLeavesTheMapUntouched) {
  SynthScene s = MakeScene(0.3, 1000, 4);
  // A NaN measurement makes the initial residual evaluation fail.
  const TrackElement e = s.map.points().begin()->second.track.front();
  s.map.keyframe(e.keyframe_id).features[e.feature_idx].xy.x() = std::nan("");
  const Map before = s.map;
  const auto sum = BundleAdjust(BundleAdjustmentOptions(), BundleAdjustmentConfig::Global(s.map), &s.map);
  EXPECT_FALSE(sum.success);
  EXPECT_EQ(sum.termination, "FAILURE");
  for (const auto& [id, kf] : s.map.keyframes()) {
    EXPECT_EQ(kf.cam_from_world.translation, before.keyframe(id).cam_from_world.translation);
    EXPECT_EQ(kf.cam_from_world.rotation.coeffs(), before.keyframe(id).cam_from_world.rotation.coeffs());
  }
  for (const auto& [id, p] : s.map.points()) EXPECT_EQ(p.xyz, before.point(id).xyz);
}

TEST(BundleAdjustment, RefinesTheFocalLength) {
  // Keyframes of the room, each tilted (pitch, roll up to +-0.25 rad) and
  // its pixels re-rendered with 0.3 px noise: without tilt (yaw only, one
  // height) the focal length trades against the vertical scale of the scene.
  SynthScene s = MakeScene(0.3, 4000, 6, 11);
  Rng rng(5);
  for (auto& [id, kf] : s.truth.mutable_keyframes()) {
    const Eigen::Quaterniond tilt(Eigen::AngleAxisd(rng.Uniform(-0.25, 0.25), Eigen::Vector3d::UnitX()) *
                                  Eigen::AngleAxisd(rng.Uniform(-0.25, 0.25), Eigen::Vector3d::UnitZ()));
    kf.cam_from_world.rotation = tilt * kf.cam_from_world.rotation;
    kf.cam_from_world.translation = tilt * kf.cam_from_world.translation;
    Keyframe& est = s.map.keyframe(id);
    est.cam_from_world.rotation = tilt * est.cam_from_world.rotation;
    est.cam_from_world.translation = tilt * est.cam_from_world.translation;
    for (size_t i = 0; i < kf.features.size(); ++i) {
      if (!kf.features[i].IsMapped()) continue;
      const Eigen::Vector3d X = kf.cam_from_world * s.truth.point(kf.features[i].point3D_id).xyz;
      ASSERT_GT(X.z(), 0);
      const Eigen::Vector2d px =
          *s.truth.camera(kf.camera_id).Project(X) + rng.NormalVector2(0.3);
      kf.features[i].xy = px;
      est.features[i].xy = px;
    }
  }
  // With yaw-only keyframes at one height, fy of a PINHOLE camera is not
  // observable (a vertical stretch of the world about the camera plane with
  // fy / stretch gives the same pixels), so use one focal: SIMPLE_PINHOLE.
  Camera& cam = s.map.mutable_cameras().begin()->second;
  const double f_true = cam.params[0];
  const double cx = cam.params[2], cy = cam.params[3];
  cam.model = CameraModelId::kSimplePinhole;
  cam.params = {1.02 * f_true, cx, cy};
  BundleAdjustmentOptions options;
  options.refine_focal = true;
  const auto sum = BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
  ASSERT_TRUE(sum.success) << sum.BriefReport();
  EXPECT_LT(sum.final_rmse_px, 0.3) << sum.BriefReport();
  EXPECT_EQ(sum.num_variable_cameras, 1);
  // One more effective parameter than without refinement (the focal).
  EXPECT_EQ(sum.num_effective_parameters,
            6 * (static_cast<int>(s.map.keyframes().size()) - 2) + 5 +
                3 * static_cast<int>(s.map.points().size()) + 1);
  // The 2% (11 px) focal error is reduced at least four-fold (the focal is
  // weakly observable from six views along a 1.5 m line: measured 2 px);
  // the principal point is untouched.
  EXPECT_NEAR(cam.params[0], f_true, 0.005 * f_true);
  EXPECT_EQ(cam.params[1], cx);
  EXPECT_EQ(cam.params[2], cy);
}

// The scene scaled by `scale` about its first keyframe's centre: every
// reprojection stays as it was, so the images cannot tell the two apart.
void ScaleAboutFirst(Map* map, double scale) {
  const Eigen::Vector3d c0 = map->keyframes().begin()->second.Centre();
  for (auto& [id, kf] : map->mutable_keyframes()) {
    const Eigen::Vector3d c = c0 + scale * (kf.Centre() - c0);
    kf.cam_from_world.translation = -(kf.cam_from_world.rotation * c);
  }
  for (auto& [id, p] : map->mutable_points()) p.xyz = c0 + scale * (p.xyz - c0);
}

// No gauge fixing, every keyframe and point varies but the first keyframe:
// a monocular map's scale is then free.
BundleAdjustmentOptions NoGauge() {
  BundleAdjustmentOptions o;
  o.gauge = BaGauge::kNone;
  return o;
}
BundleAdjustmentConfig GlobalHoldingFirst(const Map& map) {
  BundleAdjustmentConfig c = BundleAdjustmentConfig::Global(map);
  c.constant_keyframes = {map.keyframes().begin()->first};
  return c;
}

double MaxCentreError(const Map& map, const Map& truth) {
  double worst = 0.0;
  for (const auto& [id, kf] : map.keyframes())
    worst = std::max(worst, (kf.Centre() - truth.keyframe(id).Centre()).norm());
  return worst;
}

// With only the first keyframe held and no gauge, a monocular map's scale
// is free; displacement priors between consecutive keyframes (an odometry)
// bring it back to the truth's, and a prior on a held keyframe alone is
// left out.
TEST(BundleAdjustment, RelativeCentrePriorsFixTheScale) {
  SynthScene s = MakeScene(0.0);
  ScaleAboutFirst(&s.map, 1.25);
  const BundleAdjustmentOptions options = NoGauge();
  const keyframe_t first = s.map.keyframes().begin()->first;
  BundleAdjustmentConfig config = GlobalHoldingFirst(s.map);

  Map plain = s.map;
  ASSERT_TRUE(BundleAdjust(options, config, &plain).success);
  EXPECT_GT(MaxCentreError(plain, s.truth), 0.1) << "the images alone fixed the scale";

  keyframe_t prev = kInvalidKeyframeId;
  for (const auto& [id, kf] : s.truth.keyframes()) {
    if (prev != kInvalidKeyframeId) {
      CentrePrior p;
      p.keyframe = id;
      p.relative_to = prev;
      p.value = kf.Centre() - s.truth.keyframe(prev).Centre();
      p.sqrt_information = Eigen::Matrix3d::Identity() / 0.01;
      config.centre_priors.push_back(p);
    }
    prev = id;
  }
  CentrePrior held;
  held.keyframe = first;
  held.value = s.truth.keyframe(first).Centre() + Eigen::Vector3d(1, 0, 0);
  config.centre_priors.push_back(held);
  const auto sum = BundleAdjust(options, config, &s.map);
  ASSERT_TRUE(sum.success) << sum.message;
  EXPECT_EQ(sum.num_centre_priors, static_cast<int>(s.truth.keyframes().size()) - 1);
  EXPECT_LT(MaxCentreError(s.map, s.truth), 1e-4);
  EXPECT_LT(sum.final_cost, 1e-8);
}

// One row (an altimeter along u) on one keyframe's centre fixes the one
// free direction as well, and the held-out keyframes of a prior enter.
TEST(BundleAdjustment, OneRowCentrePriorFixesOneDirection) {
  SynthScene s = MakeScene(0.0);
  ScaleAboutFirst(&s.map, 0.8);
  const BundleAdjustmentOptions options = NoGauge();
  const keyframe_t first = s.map.keyframes().begin()->first;
  const keyframe_t last = s.map.keyframes().rbegin()->first;
  BundleAdjustmentConfig config = GlobalHoldingFirst(s.map);
  const Eigen::Vector3d d = s.truth.keyframe(last).Centre() - s.truth.keyframe(first).Centre();
  ASSERT_GT(d.norm(), 0.5);
  const Eigen::Vector3d u = d.normalized();
  CentrePrior p;
  p.keyframe = last;
  p.value = u.dot(s.truth.keyframe(last).Centre()) * u;
  p.sqrt_information = Eigen::Matrix3d::Zero();
  p.sqrt_information.row(0) = u.transpose() / 0.01;
  config.centre_priors.push_back(p);
  const auto sum = BundleAdjust(options, config, &s.map);
  ASSERT_TRUE(sum.success) << sum.message;
  EXPECT_EQ(sum.num_centre_priors, 1);
  EXPECT_NEAR(u.dot(s.map.keyframe(last).Centre()), u.dot(s.truth.keyframe(last).Centre()), 1e-5);
  EXPECT_LT(MaxCentreError(s.map, s.truth), 1e-4);
}

TEST(BundleAdjustment, CentrePriorsRefuseIntrinsicsRefinementAndBadValues) {
  SynthScene s = MakeScene(0.0, 500, 4);
  BundleAdjustmentOptions options;
  BundleAdjustmentConfig config = BundleAdjustmentConfig::Global(s.map);
  CentrePrior p;
  p.keyframe = s.map.keyframes().rbegin()->first;
  config.centre_priors.push_back(p);
  options.refine_focal = true;
  const Map before = s.map;
  EXPECT_THROW(BundleAdjust(options, config, &s.map), InternalError);
  options.refine_focal = false;
  config.centre_priors[0].value.x() = std::nan("");
  EXPECT_THROW(BundleAdjust(options, config, &s.map), InternalError);
  config.centre_priors[0].value.x() = 0.0;
  config.centre_priors[0].relative_to = 999;
  EXPECT_THROW(BundleAdjust(options, config, &s.map), InternalError);
  EXPECT_EQ(MaxCentreError(s.map, before), 0.0);
}

TEST(BundleAdjustment, OptionsCheck) {
  BundleAdjustmentOptions o;
  EXPECT_EQ(o.Check(), "");
  o.num_threads = 0;
  EXPECT_NE(o.Check(), "");
  Map map;
  EXPECT_THROW(BundleAdjust(o, BundleAdjustmentConfig(), &map), InputError);
}

}  // namespace
}  // namespace amloc
