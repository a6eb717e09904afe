// The simulated navdata (sim/navdata.h): body-frame velocity and height
// above the start against the truth, their noise and drift statistics, the
// rate and the link's losses in SimDrone, and its own random stream.
#include "amloc/sim/navdata.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/sim/drone.h"

namespace amloc::sim {
namespace {

VehicleState Moving(double t, double yaw) {
  VehicleState s;
  s.time = t;
  s.position = Eigen::Vector3d(1.0, 2.0, 2.0);
  s.velocity = Eigen::Vector3d(0.3, -0.2, 0.1);
  s.yaw = yaw;
  return s;
}

TEST(Navdata, NoiseFreeSamplesAreTheBodyVelocityAndTheHeightAboveTheStart) {
  NavdataOptions o;
  o.velocity_noise = o.velocity_bias_walk = o.altitude_noise = o.altitude_drift_walk = 0.0;
  NavdataSensor sensor(o, 1.2);
  // Yaw 90 deg: body = Rz(-90 deg) (0.3, -0.2) = [0 1; -1 0] (0.3, -0.2)
  // = (-0.2, -0.3); the vertical velocity is not measured.
  const NavdataSample a = sensor.Measure(Moving(1.0, M_PI / 2));
  EXPECT_NEAR(a.velocity.x(), -0.2, 1e-12);
  EXPECT_NEAR(a.velocity.y(), -0.3, 1e-12);
  EXPECT_NEAR(a.altitude, 0.8, 1e-12);
  EXPECT_DOUBLE_EQ(a.time, 1.0);
  const NavdataSample b = sensor.Measure(Moving(2.0, 0.0));
  EXPECT_NEAR(b.velocity.x(), 0.3, 1e-12);
  EXPECT_NEAR(b.velocity.y(), -0.2, 1e-12);
}

TEST(Navdata, NoiseAndDriftHaveTheirStandardDeviations) {
  // White noise alone: the sample standard deviation over 20,000 samples.
  NavdataOptions o;
  o.velocity_bias_walk = o.altitude_drift_walk = 0.0;
  o.velocity_noise = 0.05;
  o.altitude_noise = 0.08;
  NavdataSensor sensor(o, 0.0);
  const int n = 20000;
  double sv = 0, sh = 0, mv = 0;
  for (int i = 0; i < n; ++i) {
    VehicleState s;
    s.time = i / 15.0;
    const NavdataSample m = sensor.Measure(s);
    sv += m.velocity.squaredNorm() / 2;
    sh += m.altitude * m.altitude;
    mv += m.velocity.x();
  }
  EXPECT_NEAR(std::sqrt(sv / n), 0.05, 0.05 * 0.03);
  EXPECT_NEAR(std::sqrt(sh / n), 0.08, 0.08 * 0.03);
  EXPECT_NEAR(mv / n, 0.0, 0.002);
  // The drift walks alone: after 100 s their standard deviation is
  // walk * sqrt(100), over 400 independent sensors.
  NavdataOptions w;
  w.velocity_noise = w.altitude_noise = 0.0;
  w.velocity_bias_walk = 0.002;
  w.altitude_drift_walk = 0.003;
  double bv = 0, bh = 0;
  const int sensors = 400;
  for (int k = 0; k < sensors; ++k) {
    w.seed = 100 + k;
    NavdataSensor d(w, 0.0);
    VehicleState s;
    for (int i = 1; i <= 1500; ++i) {
      s.time = i / 15.0;
      d.Measure(s);
    }
    bv += d.velocity_bias().squaredNorm() / 2;
    bh += d.altitude_drift() * d.altitude_drift();
  }
  // 400 sensors: a standard deviation known to about 3.5 %.
  EXPECT_NEAR(std::sqrt(bv / sensors), 0.02, 0.02 * 0.12);
  EXPECT_NEAR(std::sqrt(bh / sensors), 0.03, 0.03 * 0.12);
}

TEST(Navdata, SimDroneSendsItAtItsRateLosesItInLagsAndKeepsTheOtherStreams) {
  World w;
  w.texel_size = 0.02;
  TextureSpec t;
  t.type = TextureType::kBlobs;
  t.density = 5;
  w.AddTexture("t", t);
  w.AddRoom("room", Eigen::Vector3d(-2, -2, 0), Eigen::Vector3d(4, 2, 3), 0, 0, 0);
  w.start_position = Eigen::Vector3d(0, 0, 1.2);
  SimDroneOptions o;
  o.render_images = false;
  o.feature_frames = true;
  SimDrone d(w, o);
  d.Advance(2.0);
  const auto nd = d.PollNavdata();
  ASSERT_EQ(nd.size(), 30u);  // 15 Hz: 1/15 .. 2.0
  EXPECT_NEAR(nd.front().time, 1.0 / 15.0, 0.005);
  EXPECT_NEAR(nd.back().time, 2.0, 1e-9);
  // Hovering at the start: velocity and altitude within their noise.
  for (const auto& s : nd) {
    EXPECT_LT(s.velocity.norm(), 0.25);
    EXPECT_LT(std::abs(s.altitude), 0.25);
  }
  EXPECT_TRUE(d.PollNavdata().empty());
  // Without navdata the IMU and the frames are the same (own stream).
  SimDroneOptions off = o;
  off.navdata.rate_hz = 0.0;
  SimDrone a(w, o), b(w, off);
  a.Advance(1.0);
  b.Advance(1.0);
  const auto ia = a.PollImu(), ib = b.PollImu();
  ASSERT_EQ(ia.size(), ib.size());
  for (size_t i = 0; i < ia.size(); ++i) EXPECT_EQ(ia[i].accel, ib[i].accel);
  EXPECT_TRUE(b.PollNavdata().empty());
  // A link lag loses the samples in it.
  SimDroneOptions lag = o;
  lag.faults.scripted.push_back(FaultEvent{FaultKind::kLag, 0.5, 1.5, Eigen::Vector3d::Zero()});
  SimDrone c(w, lag);
  c.Advance(2.0);
  const auto nc = c.PollNavdata();
  for (const auto& s : nc) EXPECT_FALSE(s.time > 0.5 && s.time < 1.5) << s.time;
  EXPECT_GT(c.stats().navdata_samples_lost, 10u);
  EXPECT_EQ(nc.size() + c.stats().navdata_samples_lost, 30u);
  // Bad options are one clear error.
  SimDroneOptions bad = o;
  bad.navdata.velocity_noise = -1.0;
  EXPECT_THROW(SimDrone(w, bad), std::exception);
}

}  // namespace
}  // namespace amloc::sim
