// FixFilter: the covariance propagation and the Kalman update against hand
// derivations, and the velocity it keeps from noisy fixes against the
// difference of two fixes (what the flight loop did before).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "amloc/online/fix_filter.h"

namespace amloc::online {
namespace {

TEST(FixFilter, CovarianceGrowsAsTheClosedForm) {
  FixFilterOptions o;
  o.accel_noise_density = 0.0;
  o.accel_bias_sigma = 0.0;
  o.initial_velocity_sigma = 0.1;
  FixFilter f(o);
  f.Start(2.0, 0.02);
  // Without acceleration error: p = p0 + v tau, so
  // var p = 0.02^2 + 0.1^2 tau^2, cov = 0.1^2 tau, var v = 0.1^2.
  const Eigen::Matrix2d p = f.CovarianceAt(5.0);
  EXPECT_NEAR(p(0, 0), 0.0004 + 0.01 * 9.0, 1e-12);
  EXPECT_NEAR(p(0, 1), 0.01 * 3.0, 1e-12);
  EXPECT_NEAR(p(1, 1), 0.01, 1e-12);
  EXPECT_NEAR(f.PositionSigmaAt(5.0), std::sqrt(0.0904), 1e-12);
  // Before the start: the covariance at the start.
  EXPECT_NEAR(f.CovarianceAt(1.0)(0, 0), 0.0004, 1e-12);

  // White acceleration noise q only (zero initial state is not allowed, so
  // take the difference): var p grows by q^2 tau^3 / 3, var v by q^2 tau.
  FixFilterOptions w = o;
  w.accel_noise_density = 0.05;
  FixFilter g(w);
  g.Start(2.0, 0.02);
  const Eigen::Matrix2d d = g.CovarianceAt(5.0) - p;
  EXPECT_NEAR(d(0, 0), 0.0025 * 27.0 / 3.0, 1e-12);
  EXPECT_NEAR(d(0, 1), 0.0025 * 9.0 / 2.0, 1e-12);
  EXPECT_NEAR(d(1, 1), 0.0025 * 3.0, 1e-12);
  // A bias b of sigma 0.03: displacement b tau^2 / 2, velocity b tau.
  FixFilterOptions b = o;
  b.accel_bias_sigma = 0.03;
  FixFilter h(b);
  h.Start(2.0, 0.02);
  const Eigen::Matrix2d e = h.CovarianceAt(5.0) - p;
  EXPECT_NEAR(e(0, 0), 0.0009 * 81.0 / 4.0, 1e-12);
  EXPECT_NEAR(e(1, 1), 0.0009 * 9.0, 1e-12);
}

TEST(FixFilter, UpdateUsesTheKalmanGain) {
  FixFilterOptions o;
  o.accel_noise_density = 0.0;
  o.accel_bias_sigma = 0.0;
  o.initial_velocity_sigma = 0.1;
  FixFilter f(o);
  f.Start(0.0, 0.02);
  // At tau = 1 s: P = [0.0004 + 0.01, 0.01; 0.01, 0.01] = [0.0104, 0.01; ...].
  // A fix of sigma 0.1: S = 0.0104 + 0.01 = 0.0204, K = (0.0104, 0.01) / S.
  Eigen::Vector3d p(1.0, 2.0, 3.0), v(0.5, 0.0, 0.0);
  const Eigen::Vector3d fix(1.2, 2.0, 2.9);
  f.Update(1.0, 0.1, fix, &p, &v);
  const double k0 = 0.0104 / 0.0204, k1 = 0.01 / 0.0204;
  EXPECT_NEAR(p.x(), 1.0 + k0 * 0.2, 1e-12);
  EXPECT_NEAR(p.y(), 2.0, 1e-12);
  EXPECT_NEAR(p.z(), 3.0 - k0 * 0.1, 1e-12);
  EXPECT_NEAR(v.x(), 0.5 + k1 * 0.2, 1e-12);
  EXPECT_NEAR(v.z(), -k1 * 0.1, 1e-12);
  // Posterior: (I - K H) P; var p = P00 (1 - k0) = P00 r^2 / S.
  EXPECT_NEAR(f.CovarianceAt(1.0)(0, 0), 0.0104 * 0.01 / 0.0204, 1e-12);
  EXPECT_NEAR(f.CovarianceAt(1.0)(1, 1), 0.01 - k1 * 0.01, 1e-12);
  EXPECT_DOUBLE_EQ(f.time(), 1.0);
}

// A vehicle at constant velocity 0.3 m/s, a fix every 0.1 s with 2 cm of
// Gaussian noise per axis, a perfect IMU (the dead reckoning carries the
// state exactly between fixes). The velocity taken from two fixes 0.4 s
// apart has a standard deviation of sqrt(2) 0.02 / 0.4 = 0.071 m/s per axis;
// the filter's must be well below it.
TEST(FixFilter, VelocityFromNoisyFixesStaysNearTheTruth) {
  FixFilter f;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.02);
  const Eigen::Vector3d v_true(0.3, -0.1, 0.0);
  Eigen::Vector3d p(0, 0, 1), v(0, 0, 0);
  f.Start(0.0, 0.02);
  double se_filter = 0.0, se_two = 0.0;
  int n = 0;
  std::vector<Eigen::Vector3d> fixes;
  for (int k = 1; k <= 600; ++k) {
    const double t = 0.1 * k;
    p += v * 0.1;  // dead reckoning over 0.1 s (zero acceleration)
    const Eigen::Vector3d fix =
        Eigen::Vector3d(0, 0, 1) + v_true * t + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    fixes.push_back(fix);
    f.Update(t, 0.02, fix, &p, &v);
    if (k > 100) {
      se_filter += (v - v_true).squaredNorm();
      const Eigen::Vector3d v_two = (fix - fixes[fixes.size() - 5]) / 0.4;
      se_two += (v_two - v_true).squaredNorm();
      ++n;
    }
  }
  const double rms_filter = std::sqrt(se_filter / (3 * n));
  const double rms_two = std::sqrt(se_two / (3 * n));
  EXPECT_NEAR(rms_two, std::sqrt(2.0) * 0.02 / 0.4, 0.01);
  EXPECT_LT(rms_filter, 0.5 * rms_two);
}

TEST(FixFilter, BadOptionsAndCallsThrow) {
  FixFilterOptions o;
  o.initial_velocity_sigma = 0.0;
  EXPECT_NE(o.Check().find("initial_velocity_sigma"), std::string::npos);
  EXPECT_ANY_THROW(FixFilter{o});
  FixFilter f;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
  EXPECT_ANY_THROW(f.Update(1.0, 0.02, p, &p, &v));
  f.Start(0.0, 0.02);
  EXPECT_ANY_THROW(f.Update(1.0, 0.0, p, &p, &v));
}

}  // namespace
}  // namespace amloc::online
