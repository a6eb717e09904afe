// Motion-only BA (ba/motion_only.h) and the per-level whitening of the
// keyframe BA (BundleAdjustmentOptions::level_sigma_px).
#include "amloc/ba/motion_only.h"

#include <cmath>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "amloc/ba/bundle_adjustment.h"
#include "amloc/core/rng.h"
#include "amloc/map/synthetic.h"

namespace amloc {
namespace {

Camera DistortedCamera() {
  Camera c;
  c.id = 1;
  c.model = CameraModelId::kOpenCV;
  c.width = 640;
  c.height = 480;
  c.params = {500, 505, 320, 240, -0.2, 0.05, 0.001, -0.002};
  return c;
}

// Points in front of a camera at the origin looking along +z, observed
// exactly by `truth` (cam_from_world).
std::vector<MotionOnlyObservation> ExactObservations(const Camera& cam, const Rigid3d& truth,
                                                     int n, uint64_t seed) {
  Rng rng(seed);
  std::vector<MotionOnlyObservation> obs;
  while (static_cast<int>(obs.size()) < n) {
    const Eigen::Vector3d in_cam(rng.Uniform(-2, 2), rng.Uniform(-1.5, 1.5), rng.Uniform(2, 6));
    const auto px = cam.Project(in_cam);
    if (!px || !cam.InImage(*px)) continue;
    MotionOnlyObservation o;
    o.point_in_world = truth.Inverse() * in_cam;
    o.observed = *px;
    obs.push_back(o);
  }
  return obs;
}

Rigid3d Truth() {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                 Eigen::Vector3d(0.3, -0.2, 0.5));
}

Rigid3d Perturbed(const Rigid3d& t) {
  const Eigen::Quaterniond dq(Eigen::AngleAxisd(0.03, Eigen::Vector3d(1, -1, 0.5).normalized()));
  return Rigid3d((dq * t.rotation).normalized(), t.translation + Eigen::Vector3d(0.05, -0.04, 0.06));
}

TEST(MotionOnlyBundleAdjust, RecoversTheTruthWithDistortion) {
  const Camera cam = DistortedCamera();
  const Rigid3d truth = Truth();
  const auto obs = ExactObservations(cam, truth, 60, 4);
  Rigid3d pose = Perturbed(truth);
  MotionOnlyOptions o;
  o.loss = BaLoss::kTrivial;
  o.max_iterations = 50;
  o.function_tolerance = 1e-14;
  o.gradient_tolerance = 1e-14;
  o.parameter_tolerance = 1e-14;
  const MotionOnlySummary s = MotionOnlyBundleAdjust(cam, obs, o, &pose);
  ASSERT_TRUE(s.usable);
  EXPECT_EQ(s.num_inliers, 60);
  EXPECT_LT(s.final_cost, 1e-16);
  EXPECT_LT((pose.translation - truth.translation).norm(), 1e-8);
  EXPECT_LT(pose.rotation.angularDistance(truth.rotation), 1e-9);
}

TEST(MotionOnlyBundleAdjust, InitialCostIsHalfTheWhitenedSquaredErrors) {
  const Camera cam = DistortedCamera();
  const Rigid3d truth = Truth();
  auto obs = ExactObservations(cam, truth, 20, 5);
  Eigen::Matrix2d W;
  W << 2.0, 0.5, 0.0, 0.7;
  for (auto& o : obs) o.sqrt_information = W;
  const Rigid3d start = Perturbed(truth);
  // Independent: Camera::Project of the start pose.
  double expected = 0;
  for (const auto& o : obs) {
    const Eigen::Vector2d r = *cam.Project(start * o.point_in_world) - o.observed;
    expected += 0.5 * (W * r).squaredNorm();
    EXPECT_NEAR(MotionOnlySquaredError(cam, start, o), (W * r).squaredNorm(),
                1e-9 * (W * r).squaredNorm());
  }
  Rigid3d pose = start;
  MotionOnlyOptions opt;
  opt.loss = BaLoss::kTrivial;
  const MotionOnlySummary s = MotionOnlyBundleAdjust(cam, obs, opt, &pose);
  ASSERT_TRUE(s.usable);
  EXPECT_NEAR(s.initial_cost, expected, 1e-9 * expected);
  EXPECT_LT(s.final_cost, 1e-6 * s.initial_cost);
}

// The pose prior's cost at the start, where the image fits exactly: a
// rotation of the prior by an angle a about the world's z axis (yaw) costs
// 1/2 (2 sin(a/2) / sigma_yaw)^2, about the world's x axis (tilt) the same
// with sigma_tilt, and a centre offset d costs 1/2 |d|^2 / sigma_centre^2.
TEST(MotionOnlyBundleAdjust, PosePriorCostsTheWhitenedRotationAndCentreErrors) {
  const Camera cam = DistortedCamera();
  const Rigid3d truth = Truth();
  const auto obs = ExactObservations(cam, truth, 20, 6);
  const double a = 0.04;
  const Eigen::Vector3d d(0.03, -0.02, 0.01);
  for (const Eigen::Vector3d axis : {Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX()}) {
    // world_from_cam of the prior: rotated by a about the world axis, moved by d.
    const Rigid3d wc = truth.Inverse();
    const Rigid3d prior_wc(Eigen::Quaterniond(Eigen::AngleAxisd(a, axis)) * wc.rotation,
                           wc.translation + d);
    MotionOnlyOptions opt;
    opt.loss = BaLoss::kTrivial;
    opt.prior = MotionOnlyPosePrior{prior_wc.Inverse(), 0.02, 0.005, 0.1};
    Rigid3d pose = truth;
    const MotionOnlySummary s = MotionOnlyBundleAdjust(cam, obs, opt, &pose);
    ASSERT_TRUE(s.usable);
    const double sigma = axis.z() == 1.0 ? 0.005 : 0.02;
    const double expected = 0.5 * std::pow(2 * std::sin(a / 2) / sigma, 2) +
                            0.5 * d.squaredNorm() / (0.1 * 0.1);
    EXPECT_NEAR(s.initial_cost, expected, 1e-9 * expected) << axis.transpose();
  }
}

// A tight prior holds the pose at the prior against the image; a loose one
// leaves the image's pose (nearly) where it was.
TEST(MotionOnlyBundleAdjust, TightPriorHoldsTheLooseOneYields) {
  const Camera cam = DistortedCamera();
  const Rigid3d truth = Truth();
  const auto obs = ExactObservations(cam, truth, 40, 7);
  const Rigid3d prior = Perturbed(truth);
  auto solve = [&](double scale) {
    MotionOnlyOptions opt;
    opt.loss = BaLoss::kTrivial;
    opt.max_iterations = 50;
    opt.prior = MotionOnlyPosePrior{prior, 1e-6 * scale, 1e-6 * scale, 1e-6 * scale};
    Rigid3d pose = prior;
    EXPECT_TRUE(MotionOnlyBundleAdjust(cam, obs, opt, &pose).usable);
    return pose;
  };
  const Rigid3d tight = solve(1.0), loose = solve(1e7);
  EXPECT_LT((tight.CentreOfCamFromWorld() - prior.CentreOfCamFromWorld()).norm(), 1e-3);
  EXPECT_LT(tight.rotation.angularDistance(prior.rotation), 1e-3);
  EXPECT_LT((loose.CentreOfCamFromWorld() - truth.CentreOfCamFromWorld()).norm(), 1e-3);
  EXPECT_LT(loose.rotation.angularDistance(truth.rotation), 1e-3);
}

TEST(MotionOnlyBundleAdjust, PriorWithANonPositiveSigmaIsRejected) {
  MotionOnlyOptions opt;
  opt.prior = MotionOnlyPosePrior{};
  EXPECT_EQ(opt.Check(), "");
  opt.prior->sigma_yaw_rad = 0.0;
  EXPECT_NE(opt.Check(), "");
}

TEST(MotionOnlyBundleAdjust, RoundsFlagExactlyTheGrossOutliers) {
  const Camera cam = DistortedCamera();
  const Rigid3d truth = Truth();
  auto obs = ExactObservations(cam, truth, 100, 6);
  Rng rng(7);
  std::vector<char> is_outlier(obs.size(), 0);
  for (size_t i = 0; i < obs.size(); i += 10) {  // 10 %: 25-40 px off
    const double a = rng.Uniform(0, 2 * M_PI), d = rng.Uniform(25, 40);
    obs[i].observed += d * Eigen::Vector2d(std::cos(a), std::sin(a));
    is_outlier[i] = 1;
  }
  Rigid3d pose = Perturbed(truth);
  MotionOnlyOptions o;
  o.loss_scale = std::sqrt(5.991);
  o.rounds = 3;
  o.outlier_chi2 = 5.991;
  const MotionOnlySummary s = MotionOnlyBundleAdjust(cam, obs, o, &pose);
  ASSERT_TRUE(s.usable);
  EXPECT_EQ(s.rounds_solved, 3);
  for (size_t i = 0; i < obs.size(); ++i) EXPECT_EQ(s.inlier[i], !is_outlier[i]) << i;
  EXPECT_EQ(s.num_inliers, 90);
  // The last round sees inliers only: exact up to the solver's tolerance.
  EXPECT_LT((pose.translation - truth.translation).norm(), 1e-4);
}

TEST(MotionOnlyBundleAdjust, TooFewObservationsLeaveThePose) {
  const Camera cam = DistortedCamera();
  const Rigid3d truth = Truth();
  const auto obs = ExactObservations(cam, truth, 2, 8);
  const Rigid3d start = Perturbed(truth);
  Rigid3d pose = start;
  MotionOnlyOptions o;
  o.rounds = 2;
  o.outlier_chi2 = 5.991;
  const MotionOnlySummary s = MotionOnlyBundleAdjust(cam, obs, o, &pose);
  EXPECT_FALSE(s.usable);
  EXPECT_EQ(s.rounds_solved, 0);
  EXPECT_EQ(s.num_inliers, 0);
  EXPECT_EQ(pose.translation, start.translation);
  EXPECT_EQ(pose.rotation.coeffs(), start.rotation.coeffs());
  MotionOnlyOptions bad;
  bad.loss_scale = 0;
  EXPECT_FALSE(bad.Check().empty());
}

TEST(BundleAdjustment, LevelSigmaWhitensEachObservationByItsLevel) {
  SynthOptions so;
  so.seed = 9;
  so.num_landmarks = 400;
  so.num_keyframes = 4;
  so.pixel_noise = 1.0;
  SynthScene scene = SynthesizeRoom(so);
  // Give features levels 0..3 in turn.
  for (auto& [id, kf] : scene.map.mutable_keyframes()) {
    for (size_t i = 0; i < kf.features.size(); ++i) kf.features[i].level = static_cast<uint8_t>(i % 4);
  }
  const std::vector<double> sigma = {1.0, 1.2, 1.44, 1.728};
  // Independent: 1/2 sum over observations of |r / sigma_l|^2 at the start.
  double expected = 0;
  for (const auto& [pid, p] : scene.map.points()) {
    for (const auto& te : p.track) {
      const Keyframe& kf = scene.map.keyframe(te.keyframe_id);
      const Camera& cam = scene.map.camera(kf.camera_id);
      const auto px = cam.Project(kf.cam_from_world * p.xyz);
      ASSERT_TRUE(px.has_value());
      const Feature& f = kf.features[te.feature_idx];
      expected += 0.5 * ((*px - f.xy) / sigma[f.level]).squaredNorm();
    }
  }
  BundleAdjustmentOptions o;
  o.level_sigma_px = sigma;
  o.max_iterations = 1;
  Map copy = scene.map;
  const BundleAdjustmentSummary s = BundleAdjust(o, BundleAdjustmentConfig::Global(copy), &copy);
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_EQ(s.observations_skipped, 0);
  EXPECT_NEAR(s.initial_cost, expected, 1e-9 * expected);
  o.level_sigma_px = {1.0, 0.0};
  EXPECT_FALSE(o.Check().empty());
}

}  // namespace
}  // namespace amloc
