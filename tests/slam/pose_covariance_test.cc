// The image-only covariance of the tracker's pose refinement
// (slam::PoseCovariance, PoseRefineResult::covariance) against the scatter
// of the refined poses over noisy trials: the honest fix sigma of the
// flight loop's orb back end (FlightOptions::fix_sigma_from_tracker).
#include <cmath>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "amloc/core/rng.h"
#include "amloc/slam/bundle.h"

namespace amloc::slam {
namespace {

constexpr double kFocal = 560.0;

// A wall 4 m ahead with some relief, seen by a camera at the origin looking
// along +z, tilted and shifted a little.
struct WallScene {
  std::vector<Eigen::Vector3d> points;
  Rigid3d truth;
};

WallScene MakeSetup(int n, uint64_t seed) {
  Rng rng(seed);
  WallScene s;
  for (int i = 0; i < n; ++i)
    s.points.emplace_back(rng.Uniform(-2.5, 2.5), rng.Uniform(-1.4, 1.4), 4.0 + rng.Uniform(-0.3, 0.3));
  s.truth = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d(0.2, 1, 0).normalized())),
                    Eigen::Vector3d(0.2, -0.1, 0.3));
  return s;
}

std::vector<PoseObservation> Observe(const WallScene& s, double noise_px, Rng* rng) {
  std::vector<PoseObservation> obs;
  for (const auto& x : s.points) {
    const Eigen::Vector2d n = (s.truth * x).hnormalized() + rng->NormalVector2(noise_px / kFocal);
    obs.push_back({x, n, 1.0});
  }
  return obs;
}

// Runs 400 refinements with pixel noise `noise_px` (the observations claim
// 1 px) and checks the variance factor (within 10 %) and the empirical
// variance of the camera centre along the predicted covariance's principal
// axes over the predicted (within [min_ratio, max_ratio]).
void CheckScatter(double noise_px, double expected_factor, double min_ratio, double max_ratio) {
  const WallScene s = MakeSetup(120, 3);
  Rng rng(11);
  const int trials = 400;
  std::vector<Eigen::Vector3d> centres;
  Eigen::Matrix3d predicted = Eigen::Matrix3d::Zero();
  double factor = 0.0;
  for (int k = 0; k < trials; ++k) {
    const auto obs = Observe(s, noise_px, &rng);
    const PoseRefineResult r = RefinePose(s.truth, obs, kFocal, PoseRefineOptions());
    ASSERT_TRUE(r.has_covariance);
    centres.push_back(r.cam_from_world.CentreOfCamFromWorld());
    predicted += r.covariance.bottomRightCorner<3, 3>() / trials;
    factor += r.variance_factor / trials;
  }
  EXPECT_NEAR(factor, expected_factor, 0.1 * expected_factor);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& c : centres) mean += c / trials;
  Eigen::Matrix3d empirical = Eigen::Matrix3d::Zero();
  for (const auto& c : centres) empirical += (c - mean) * (c - mean).transpose() / (trials - 1);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(predicted);
  // The worst direction is several times the best (sideways against depth
  // on a wall): the check has something to tell apart.
  EXPECT_GT(eig.eigenvalues()(2), 4.0 * eig.eigenvalues()(0));
  for (int a = 0; a < 3; ++a) {
    const Eigen::Vector3d u = eig.eigenvectors().col(a);
    const double var = u.dot(empirical * u);
    const double ratio = var / eig.eigenvalues()(a);
    EXPECT_GE(ratio, min_ratio) << "axis " << a << " noise " << noise_px;
    EXPECT_LE(ratio, max_ratio) << "axis " << a << " noise " << noise_px;
  }
}

TEST(PoseCovariance, MatchesTheScatterOfRefinedPosesAtTheClaimedNoise) {
  // 400 trials: a variance is known to sqrt(2 / 400) = 7 %; measured
  // 0.99-1.14.
  CheckScatter(1.0, 1.0, 0.8, 1.25);
}

TEST(PoseCovariance, ResidualsLargerThanClaimedScaleItUp) {
  // 1.5 px of noise on observations that claim 1 px: the median-based
  // variance factor finds 2.25 (measured 2.14). The scatter is still larger
  // than the prediction (measured 1.36-1.50 times): the outlier test at chi2
  // 5.99 leaves a quarter of the observations out, so the inliers' information
  // is smaller than the noise's scale alone says. Without the factor the
  // ratio would be about 3.2.
  CheckScatter(1.5, 2.25, 1.0, 1.7);
}

TEST(PoseCovariance, FewObservationsOrOneRayGiveNone) {
  const WallScene s = MakeSetup(3, 5);
  Rng rng(1);
  const auto obs = Observe(s, 0.0, &rng);
  Eigen::Matrix<double, 6, 6> cov;
  double factor = 0.0;
  EXPECT_FALSE(PoseCovariance(s.truth, obs, nullptr, kFocal, &cov, &factor));
  // Ten points on one ray through the camera centre: rank deficient.
  std::vector<PoseObservation> ray;
  const Eigen::Vector3d c = s.truth.CentreOfCamFromWorld();
  const Eigen::Vector3d d = s.truth.rotation.inverse() * Eigen::Vector3d(0.1, 0.05, 1.0);
  for (int i = 1; i <= 10; ++i) {
    const Eigen::Vector3d x = c + i * d;
    ray.push_back({x, (s.truth * x).hnormalized(), 1.0});
  }
  EXPECT_FALSE(PoseCovariance(s.truth, ray, nullptr, kFocal, &cov, &factor));
  // `use` leaves observations out: 120 points, 3 used.
  const WallScene big = MakeSetup(120, 5);
  const auto all = Observe(big, 0.5, &rng);
  std::vector<char> use(all.size(), 0);
  use[0] = use[1] = use[2] = 1;
  EXPECT_FALSE(PoseCovariance(big.truth, all, &use, kFocal, &cov, &factor));
  use.assign(all.size(), 1);
  EXPECT_TRUE(PoseCovariance(big.truth, all, &use, kFocal, &cov, &factor));
  EXPECT_TRUE(cov.allFinite());
}

}  // namespace
}  // namespace amloc::slam
