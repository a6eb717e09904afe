// FixFilter: the covariance propagation and the Kalman update against hand
// derivations (without and with the bias state), the velocity it keeps from
// noisy fixes against the difference of two fixes (what the flight loop did
// before), and the accelerometer bias it estimates from a simulated IMU.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "amloc/online/fix_filter.h"
#include "amloc/sim/vehicle.h"

namespace amloc::online {
namespace {

// No bias state, no acceleration error, a velocity sigma of 0.1 m/s at the
// start: the covariance grows only by the initial velocity's uncertainty.
FixFilterOptions NoiseFreeOptions() {
  FixFilterOptions o;
  o.estimate_accel_bias = false;
  o.accel_noise_density = 0.0;
  o.accel_bias_sigma = 0.0;
  o.initial_velocity_sigma = 0.1;
  return o;
}

TEST(FixFilter, CovarianceGrowsAsTheClosedForm) {
  const FixFilterOptions o = NoiseFreeOptions();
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
  const FixFilterOptions o = NoiseFreeOptions();
  FixFilter f(o);
  f.Start(0.0, 0.02);
  // At tau = 1 s: P = [0.0004 + 0.01, 0.01; 0.01, 0.01] = [0.0104, 0.01; ...].
  // A fix of sigma 0.1: S = 0.0104 + 0.01 = 0.0204, K = (0.0104, 0.01) / S.
  Eigen::Vector3d p(1.0, 2.0, 3.0), v(0.5, 0.0, 0.0);
  const Eigen::Vector3d fix(1.2, 2.0, 2.9);
  f.Update(1.0, 0.1, fix, 0.3, &p, &v);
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
  // The dead reckoning below does not apply a bias estimate.
  FixFilterOptions o;
  o.estimate_accel_bias = false;
  FixFilter f(o);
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
    f.Update(t, 0.02, fix, 0.0, &p, &v);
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

// The bias state by hand: P0 = diag(0.02^2, 0.1^2, 0.03^2), tau = 2 s,
// F = [1, 2, -2; 0, 1, -2; 0, 0, 1] without white noise and walk:
// P00 = 0.0004 + 4 0.01 + 4 0.0009 = 0.044, P01 = 2 0.01 + 4 0.0009,
// P02 = -2 0.0009, P11 = 0.01 + 4 0.0009, P12 = -2 0.0009, P22 = 0.0009.
// The walk w alone adds w^2 (tau^5/20, tau^4/8, -tau^3/6; tau^3/3,
// -tau^2/2; tau). The update's bias correction K2 (z - p) is turned into
// the body frame by the yaw: at yaw = pi/2 a world x correction is body -y.
TEST(FixFilter, BiasStateFollowsTheClosedForm) {
  FixFilterOptions o;
  o.accel_noise_density = 0.0;
  o.accel_bias_random_walk = 0.0;
  o.accel_bias_sigma = 0.03;
  o.initial_velocity_sigma = 0.1;
  FixFilter f(o);
  f.Start(1.0, 0.02);
  const Eigen::Matrix3d p = f.FullCovarianceAt(3.0);
  EXPECT_NEAR(p(0, 0), 0.0004 + 0.04 + 0.0036, 1e-12);
  EXPECT_NEAR(p(0, 1), 0.02 + 0.0036, 1e-12);
  EXPECT_NEAR(p(0, 2), -0.0018, 1e-12);
  EXPECT_NEAR(p(1, 1), 0.01 + 0.0036, 1e-12);
  EXPECT_NEAR(p(1, 2), -0.0018, 1e-12);
  EXPECT_NEAR(p(2, 2), 0.0009, 1e-12);
  EXPECT_NEAR(p(2, 0), p(0, 2), 1e-15);

  FixFilterOptions w = o;
  w.accel_bias_random_walk = 0.005;
  FixFilter g(w);
  g.Start(1.0, 0.02);
  const Eigen::Matrix3d d = g.FullCovarianceAt(3.0) - p;
  const double w2 = 0.005 * 0.005;
  EXPECT_NEAR(d(0, 0), w2 * 32.0 / 20.0, 1e-15);
  EXPECT_NEAR(d(0, 1), w2 * 16.0 / 8.0, 1e-15);
  EXPECT_NEAR(d(0, 2), -w2 * 8.0 / 6.0, 1e-15);
  EXPECT_NEAR(d(1, 1), w2 * 8.0 / 3.0, 1e-15);
  EXPECT_NEAR(d(1, 2), -w2 * 4.0 / 2.0, 1e-15);
  EXPECT_NEAR(d(2, 2), w2 * 2.0, 1e-15);

  // A fix 0.1 m ahead in world x, sigma 0.05, at yaw pi/2: S = 0.0465,
  // K = (0.044, 0.0236, -0.0018) / S; the bias correction K2 0.1 < 0 in
  // world x is body -y, so the body-frame bias's y is -K2 0.1 > 0.
  Eigen::Vector3d pos(0, 0, 1), vel(0, 0, 0);
  f.Update(3.0, 0.05, Eigen::Vector3d(0.1, 0, 1), M_PI / 2, &pos, &vel);
  const double k2 = -0.0018 / 0.0465;
  EXPECT_NEAR(f.accel_bias().x(), 0.0, 1e-12);
  EXPECT_NEAR(f.accel_bias().y(), -k2 * 0.1, 1e-12);
  EXPECT_NEAR(f.accel_bias().z(), 0.0, 1e-12);
  EXPECT_NEAR(pos.x(), 0.044 / 0.0465 * 0.1, 1e-12);
  EXPECT_NEAR(vel.x(), 0.0236 / 0.0465 * 0.1, 1e-12);
}

// A vehicle flying a circle (radius 1 m, 0.2 rad/s, yaw along the tangent,
// so the body-frame bias turns in the world) with the simulator's IMU
// (noise 0.02 m/s^2/sqrt(Hz), bias walk 0.002) and an accelerometer bias
// of (0.04, -0.03, 0.05) m/s^2; a fix every 0.1 s (2 cm noise) for 60 s,
// then 5 s of dead reckoning alone. The unestimated bias moves the dead
// reckoning b t^2 / 2 = 0.4-0.6 m per axis in those 5 s.
struct CircleRun {
  Eigen::Vector3d bias_estimate;
  Eigen::Vector3d true_bias;  // the IMU's at the end (it walks)
  double final_error_m = 0.0;
};

CircleRun FlyCircle(const FixFilterOptions& options) {
  const double radius = 1.0, omega = 0.2, dt = 0.005;
  auto truth = [&](double t, Eigen::Vector3d* p, Eigen::Vector3d* v, Eigen::Vector3d* a,
                   double* yaw) {
    const double c = std::cos(omega * t), s = std::sin(omega * t);
    *p = Eigen::Vector3d(radius * c, radius * s, 1.2);
    *v = Eigen::Vector3d(-radius * omega * s, radius * omega * c, 0.0);
    *a = Eigen::Vector3d(-radius * omega * omega * c, -radius * omega * omega * s, 0.0);
    *yaw = sim::WrapAngle(omega * t + M_PI / 2);
  };
  sim::ImuOptions io;
  io.initial_accel_bias = Eigen::Vector3d(0.04, -0.03, 0.05);
  io.seed = 11;
  sim::Imu imu(io);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.02);
  FixFilter f(options);
  Eigen::Vector3d p, v, a;
  double yaw;
  truth(0.0, &p, &v, &a, &yaw);
  sim::DeadReckoning dr(p, v, yaw);
  f.Start(0.0, 0.02);
  const int steps = static_cast<int>(65.0 / dt + 0.5), fix_every = static_cast<int>(0.1 / dt + 0.5);
  for (int k = 0; k < steps; ++k) {
    const double t0 = k * dt;
    truth(t0, &p, &v, &a, &yaw);
    // The simulator's discretisation: the step's world acceleration and the
    // yaw at its start (sim/vehicle.h).
    Eigen::Vector3d p1, v1, a1;
    double yaw1;
    truth(t0 + dt, &p1, &v1, &a1, &yaw1);
    sim::ImuSample m = imu.Measure(a, yaw, omega, t0 + dt, dt);
    m.accel -= f.accel_bias();
    dr.Integrate(m);
    if ((k + 1) % fix_every == 0 && t0 + dt <= 60.0 + 1e-9) {
      Eigen::Vector3d fp = dr.position(), fv = dr.velocity();
      const Eigen::Vector3d fix = p1 + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      f.Update(t0 + dt, 0.02, fix, yaw1, &fp, &fv);
      dr.Reset(fp, fv, yaw1);
    }
  }
  truth(steps * dt, &p, &v, &a, &yaw);
  return CircleRun{f.accel_bias(), imu.accel_bias(), (dr.position() - p).norm()};
}

TEST(FixFilter, BiasEstimateKeepsTheDeadReckoningNearTheTruth) {
  FixFilterOptions off;
  off.estimate_accel_bias = false;
  const CircleRun without = FlyCircle(off);
  const CircleRun with = FlyCircle(FixFilterOptions());
  EXPECT_GT(without.final_error_m, 0.6);
  EXPECT_LT(with.final_error_m, 0.4 * without.final_error_m);
  EXPECT_EQ(without.bias_estimate, Eigen::Vector3d::Zero());
  // Against the IMU's bias at the end (it walked 0.002 sqrt(65) = 0.016
  // m/s^2 per axis from the initial one). The accelerometer's white noise
  // (0.02 m/s^2/sqrt(Hz)) bounds how well the bias can be known, about
  // 0.01-0.015 m/s^2 here; no estimate (zero) would be 0.04-0.06 off.
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(with.bias_estimate(i), with.true_bias(i), 0.025) << i;
  EXPECT_LT((with.bias_estimate - with.true_bias).norm(), 0.5 * with.true_bias.norm());
  // The clamp.
  FixFilterOptions small;
  small.max_accel_bias = 0.01;
  EXPECT_NEAR(FlyCircle(small).bias_estimate.norm(), 0.01, 1e-12);
}

TEST(FixFilter, BadOptionsAndCallsThrow) {
  FixFilterOptions o;
  o.initial_velocity_sigma = 0.0;
  EXPECT_NE(o.Check().find("initial_velocity_sigma"), std::string::npos);
  EXPECT_ANY_THROW(FixFilter{o});
  FixFilter f;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
  EXPECT_ANY_THROW(f.Update(1.0, 0.02, p, 0.0, &p, &v));
  f.Start(0.0, 0.02);
  EXPECT_ANY_THROW(f.Update(1.0, 0.0, p, 0.0, &p, &v));
  FixFilterOptions m;
  m.max_accel_bias = 0.0;
  EXPECT_NE(m.Check().find("max_accel_bias"), std::string::npos);
}

TEST(FixFilter, NavdataVelocityAndAltitudeUpdateTheirAxisAlone) {
  const FixFilterOptions o = NoiseFreeOptions();
  FixFilter f(o);
  f.Start(0.0, 0.02);
  // At tau = 1 s every axis has P = [0.0104, 0.01; 0.01, 0.01] (as above).
  // A velocity of axis 0 with sigma 0.1: S = P11 + 0.01 = 0.02,
  // K = P(:, 1) / S = (0.5, 0.5).
  Eigen::Vector3d p(1.0, 2.0, 3.0), v(0.5, 0.0, 0.0);
  f.UpdateVelocity(1.0, 0, 0.1, 0.7, 0.0, &p, &v);
  EXPECT_NEAR(p.x(), 1.0 + 0.5 * 0.2, 1e-12);
  EXPECT_NEAR(v.x(), 0.5 + 0.5 * 0.2, 1e-12);
  EXPECT_EQ(p.y(), 2.0);
  EXPECT_EQ(p.z(), 3.0);
  EXPECT_EQ(v.y(), 0.0);
  // Posterior of axis 0: (I - K [0 1]) P: P00 = 0.0104 - 0.5 * 0.01,
  // P11 = 0.01 - 0.5 * 0.01; the other axes keep theirs.
  EXPECT_NEAR(f.CovarianceAt(1.0, 0)(0, 0), 0.0104 - 0.005, 1e-12);
  EXPECT_NEAR(f.CovarianceAt(1.0, 0)(1, 1), 0.005, 1e-12);
  EXPECT_NEAR(f.CovarianceAt(1.0, 1)(0, 0), 0.0104, 1e-12);
  EXPECT_NEAR(f.CovarianceAt(1.0, 2)(1, 1), 0.01, 1e-12);
  // The worst axis (-1, PositionSigmaAt, VelocitySigmaAt) is now y, the
  // first of the equal.
  EXPECT_NEAR(f.PositionSigmaAt(1.0), std::sqrt(0.0104), 1e-12);
  EXPECT_NEAR(f.CovarianceAt(1.0)(0, 0), 0.0104, 1e-12);
  EXPECT_NEAR(f.VelocitySigmaAt(1.0), 0.1, 1e-12);
  // An altitude of axis 2 with sigma 0.1: S = 0.0104 + 0.01, K = (0.0104,
  // 0.01) / S, as a position fix of that axis alone.
  f.UpdatePosition(1.0, 2, 0.1, 2.9, 0.0, &p, &v);
  const double k0 = 0.0104 / 0.0204, k1 = 0.01 / 0.0204;
  EXPECT_NEAR(p.z(), 3.0 - k0 * 0.1, 1e-12);
  EXPECT_NEAR(v.z(), -k1 * 0.1, 1e-12);
  EXPECT_NEAR(f.CovarianceAt(1.0, 2)(0, 0), 0.0104 * 0.01 / 0.0204, 1e-12);
  EXPECT_NEAR(f.CovarianceAt(1.0, 1)(0, 0), 0.0104, 1e-12);
  // A later update propagates every axis to its time first.
  f.UpdatePosition(2.0, 2, 0.1, 2.9, 0.0, &p, &v);
  EXPECT_DOUBLE_EQ(f.time(), 2.0);
  // Axis 1 from t = 1 (P = [0.0104, 0.01; 0.01, 0.01]) to 2: P00 = 0.0104 +
  // 2 * 0.01 + 0.01.
  EXPECT_NEAR(f.CovarianceAt(2.0, 1)(0, 0), 0.0404, 1e-12);
}

TEST(FixFilter, NavdataVelocityCorrectsTheBiasOfItsAxisInTheBody) {
  // The dead reckoning integrates accel - b, so after propagation the
  // velocity-bias covariance is negative (v loses tau b) and the bias gain
  // of a velocity update P21 / S is negative: a measured velocity above the
  // integrated one along world x lowers the world-x bias. At yaw 90 deg
  // world x is body -y, so the body-frame estimate rises along y.
  FixFilter f{FixFilterOptions()};
  f.Start(0.0, 0.02);
  EXPECT_LT(f.FullCovarianceAt(2.0, 0)(1, 2), 0.0);
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
  f.UpdateVelocity(2.0, 0, 0.05, 0.2, M_PI / 2, &p, &v);
  EXPECT_NEAR(f.accel_bias().x(), 0.0, 1e-12);
  EXPECT_GT(f.accel_bias().y(), 1e-4);
  EXPECT_EQ(f.accel_bias().z(), 0.0);
  EXPECT_GT(v.x(), 0.0);
  EXPECT_LT(v.x(), 0.2);
}

}  // namespace
}  // namespace amloc::online
