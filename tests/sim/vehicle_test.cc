#include "amloc/sim/vehicle.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "common/test_util.h"

namespace amloc::sim {
namespace {

VehicleOptions NoLimits() {
  VehicleOptions o;
  o.max_speed = 1e6;
  o.max_vertical_speed = 1e6;
  o.max_yaw_rate = 1e6;
  return o;
}

TEST(Frames, ForwardCameraLooksAlongBodyX) {
  const Rigid3d cam_from_body = ForwardCamFromBody();
  EXPECT_MATRIX_NEAR(cam_from_body.rotation * Eigen::Vector3d::UnitX(), Eigen::Vector3d(0, 0, 1), 1e-15);
  EXPECT_MATRIX_NEAR(cam_from_body.rotation * Eigen::Vector3d::UnitY(), Eigen::Vector3d(-1, 0, 0), 1e-15);
  EXPECT_MATRIX_NEAR(cam_from_body.rotation * Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0, -1, 0), 1e-15);
  // With an offset, the camera centre sits at the offset in the body frame.
  const Rigid3d c2 = ForwardCamFromBody(Eigen::Vector3d(0.2, 0, 0.05));
  EXPECT_MATRIX_NEAR(c2.CentreOfCamFromWorld(), Eigen::Vector3d(0.2, 0, 0.05), 1e-15);
  // Yaw 90 degrees: body x (and the optical axis) along world +y.
  const Rigid3d cam_from_world = cam_from_body * WorldFromBody(Eigen::Vector3d(1, 2, 3), M_PI / 2).Inverse();
  EXPECT_MATRIX_NEAR(cam_from_world * Eigen::Vector3d(1, 5, 3), Eigen::Vector3d(0, 0, 3), 1e-12);
  EXPECT_NEAR(WrapAngle(3 * M_PI), M_PI, 1e-12);
  EXPECT_NEAR(WrapAngle(-M_PI / 2 - 2 * M_PI), -M_PI / 2, 1e-12);
}

TEST(Vehicle, StepResponseIsTheFirstOrderLag) {
  VehicleOptions o = NoLimits();
  o.position_time_constant = 0.8;
  Vehicle v(o, Eigen::Vector3d(0, 0, 1), 0.0);
  const Eigen::Vector3d target(0.3, -0.2, 1.1);
  v.SetSetpoint(target, 0.0);
  for (int k = 1; k <= 800; ++k) {
    v.Step();
    const double t = k * o.dt;
    const Eigen::Vector3d expect = target + (Eigen::Vector3d(0, 0, 1) - target) * std::exp(-t / 0.8);
    ASSERT_NEAR(v.state().time, t, 1e-12);
    ASSERT_LE((v.state().position - expect).norm(), 1e-12) << t;
  }
}

TEST(Vehicle, SpeedAndYawRateLimits) {
  VehicleOptions o;
  o.max_speed = 0.5;
  o.max_vertical_speed = 0.2;
  o.max_yaw_rate = 0.4;
  Vehicle v(o, Eigen::Vector3d::Zero(), 0.0);
  v.SetSetpoint(Eigen::Vector3d(30, 40, 10), 3.0);
  v.AdvanceTo(2.0);
  // Saturated the whole time: 0.5 m/s along (3, 4)/5, 0.2 m/s up, 0.4 rad/s.
  EXPECT_MATRIX_NEAR(v.state().position, Eigen::Vector3d(0.6, 0.8, 0.4), 1e-9);
  EXPECT_NEAR(v.state().velocity.head<2>().norm(), 0.5, 1e-12);
  EXPECT_NEAR(v.state().yaw, 0.8, 1e-9);
  // Yaw takes the short way round: from 170 to -170 degrees via 180.
  Vehicle w(NoLimits(), Eigen::Vector3d::Zero(), 170 * M_PI / 180);
  w.SetSetpoint(Eigen::Vector3d::Zero(), -170 * M_PI / 180);
  w.Step();
  EXPECT_GT(w.state().yaw_rate, 0.0);
  w.AdvanceTo(10.0);
  EXPECT_NEAR(std::abs(w.state().yaw), 170 * M_PI / 180, 1e-6);
  EXPECT_LT(w.state().yaw, 0.0);
}

TEST(Vehicle, ConstantWindLeavesTheOffsetWindTimesTau) {
  VehicleOptions o = NoLimits();
  o.mean_wind = Eigen::Vector3d(0.2, 0, 0);
  o.position_time_constant = 0.5;
  Vehicle v(o, Eigen::Vector3d::Zero(), 0.0);
  v.AdvanceTo(20.0);
  // Discrete fixed point: delta = -x (1 - e^{-dt/tau}) and delta + w dt = 0.
  const double expect = 0.2 * o.dt / (1 - std::exp(-o.dt / 0.5));
  EXPECT_NEAR(v.state().position.x(), expect, 1e-9);
  EXPECT_NEAR(expect, 0.2 * 0.5, 1e-3);
}

TEST(Vehicle, GustsAreSeeded) {
  VehicleOptions o;
  o.wind_stddev = 0.3;
  o.seed = 4;
  Vehicle a(o, Eigen::Vector3d::Zero(), 0), b(o, Eigen::Vector3d::Zero(), 0);
  o.seed = 5;
  Vehicle c(o, Eigen::Vector3d::Zero(), 0);
  a.AdvanceTo(5);
  b.AdvanceTo(5);
  c.AdvanceTo(5);
  EXPECT_EQ(a.state().position, b.state().position);
  EXPECT_NE(a.state().position, c.state().position);
  EXPECT_GT(a.state().position.norm(), 1e-4);
}

TEST(Imu, PerfectSamplesReproduceTheVehicleByDeadReckoning) {
  VehicleOptions o;
  o.wind_stddev = 0.2;
  Vehicle v(o, Eigen::Vector3d(0, 0, 1.2), 0.3);
  Imu imu(ImuOptions::Perfect());
  DeadReckoning dr(v.state().position, Eigen::Vector3d::Zero(), v.state().yaw);
  const Eigen::Vector3d goals[] = {{1, 0, 1.2}, {1, 1, 1.5}, {0, 1, 1.0}};
  const double yaws[] = {1.0, -2.5, 3.0};
  for (int g = 0; g < 3; ++g) {
    v.SetSetpoint(goals[g], yaws[g]);
    for (int k = 0; k < 600; ++k) {
      v.Step();
      dr.Integrate(imu.Measure(v));
    }
  }
  EXPECT_MATRIX_NEAR(dr.position(), v.state().position, 1e-8);
  EXPECT_MATRIX_NEAR(dr.velocity(), v.state().velocity, 1e-8);
  EXPECT_NEAR(WrapAngle(dr.yaw() - v.state().yaw), 0.0, 1e-10);
  EXPECT_NEAR(dr.time(), 9.0, 1e-9);
}

TEST(Imu, ConstantAccelerationWhileTurning) {
  // World acceleration a constant while the body turns at omega: the body
  // frame specific force rotates, the integrated position follows
  // p0 + v0 t + a t^2 / 2 + a t dt / 2 (the symplectic Euler closed form).
  const Eigen::Vector3d a(0.3, -0.2, 0.1), p0(1, 2, 3), v0(0.5, 0, 0);
  const double omega = 0.7, dt = 0.01, yaw0 = 0.2;
  Imu imu(ImuOptions::Perfect());
  DeadReckoning dr(p0, v0, yaw0);
  const int n = 300;
  for (int k = 0; k < n; ++k) {
    const ImuSample s = imu.Measure(a, yaw0 + k * omega * dt, omega, (k + 1) * dt, dt);
    if (k == 0) {
      // At rest orientation yaw0: f = R^T (a + g e_z).
      const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      EXPECT_MATRIX_NEAR(s.accel, R.transpose() * (a + Eigen::Vector3d(0, 0, 9.81)), 1e-12);
      EXPECT_MATRIX_NEAR(s.gyro, Eigen::Vector3d(0, 0, omega), 0.0);
    }
    dr.Integrate(s);
  }
  const double t = n * dt;
  EXPECT_MATRIX_NEAR(dr.position(), p0 + v0 * t + 0.5 * a * t * t + 0.5 * a * t * dt, 1e-10);
  EXPECT_MATRIX_NEAR(dr.velocity(), v0 + a * t, 1e-10);
  EXPECT_NEAR(dr.yaw(), yaw0 + omega * t, 1e-10);
  // Within dt of the continuous answer.
  EXPECT_LT((dr.position() - (p0 + v0 * t + 0.5 * a * t * t)).norm(), a.norm() * t * dt);
}

TEST(Imu, NoiseAndBiasWalkHaveTheRequestedSpread) {
  ImuOptions o;
  o.accel_noise_density = 0.02;
  o.accel_bias_random_walk = 0.01;
  o.gyro_noise_density = 0;
  o.gyro_bias_random_walk = 0;
  const double dt = 0.01;
  const int runs = 400, steps = 100;
  double bias_var = 0, noise_var = 0;
  int noise_n = 0;
  for (int r = 0; r < runs; ++r) {
    o.seed = static_cast<uint64_t>(r + 1);
    Imu imu(o);
    for (int k = 0; k < steps; ++k) {
      const Eigen::Vector3d b = imu.accel_bias();
      const ImuSample s = imu.Measure(Eigen::Vector3d::Zero(), 0, 0, k * dt, dt);
      const Eigen::Vector3d e = s.accel - Eigen::Vector3d(0, 0, 9.81) - b;
      noise_var += e.squaredNorm() / 3;
      ++noise_n;
    }
    bias_var += imu.accel_bias().squaredNorm() / 3;
  }
  // White noise: density^2 / dt; bias after T = steps dt: rw^2 T.
  EXPECT_NEAR(noise_var / noise_n, 0.02 * 0.02 / dt, 0.05 * 0.02 * 0.02 / dt);
  EXPECT_NEAR(bias_var / runs, 0.01 * 0.01 * steps * dt, 0.15 * 0.01 * 0.01 * steps * dt);
  // Same seed, same samples.
  o.seed = 9;
  Imu i1(o), i2(o);
  EXPECT_EQ(i1.Measure(Eigen::Vector3d::Zero(), 0, 0, 0, dt).accel,
            i2.Measure(Eigen::Vector3d::Zero(), 0, 0, 0, dt).accel);
}

TEST(Vehicle, OptionsAreChecked) {
  VehicleOptions o;
  o.dt = 0;
  EXPECT_THROW(Vehicle(o, Eigen::Vector3d::Zero(), 0), InputError);
  ImuOptions i;
  i.gravity = -1;
  EXPECT_THROW(Imu{i}, InputError);
}

}  // namespace
}  // namespace amloc::sim
