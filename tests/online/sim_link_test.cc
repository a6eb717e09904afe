#include <gtest/gtest.h>

#include <cmath>

#include "amloc/online/sim_link.h"
#include "amloc/sim/world.h"

namespace amloc::online {
namespace {

SimLinkOptions QuietOptions() {
  SimLinkOptions o = DefaultSimLinkOptions(3, /*feature_frames=*/true, /*render_images=*/false);
  o.drone.imu = sim::ImuOptions::Perfect();
  return o;
}

// Sends `c` every 0.1 s for `seconds`.
void Fly(SimDroneLink* link, const VelocityCommand& c, double seconds) {
  for (int i = 0; i < static_cast<int>(std::lround(seconds / 0.1)); ++i) {
    ASSERT_TRUE(link->SendVelocity(c));
    link->Advance(0.1);
  }
}

TEST(SimDroneLink, ForwardVelocityMovesAlongTheHeading) {
  const sim::World world = sim::LoadWorld("lab");
  SimDroneLink link(world, QuietOptions());
  std::string err;
  ASSERT_TRUE(link.Connect(&err));
  ASSERT_TRUE(link.Takeoff(&err));
  VelocityCommand c;
  c.velocity = Eigen::Vector3d(0.3, 0, 0);
  Fly(&link, c, 2.0);
  const LinkState s = link.State();
  ASSERT_TRUE(s.has_truth);
  // 0.3 m/s for 2 s along +x (the lab's start faces +x).
  EXPECT_NEAR(s.true_position.x() - world.start_position.x(), 0.6, 0.02);
  EXPECT_NEAR(s.true_position.y() - world.start_position.y(), 0.0, 1e-6);
  EXPECT_NEAR(s.true_position.z(), world.start_position.z(), 1e-6);
}

TEST(SimDroneLink, BodyFrameCommandsFollowTheYaw) {
  const sim::World world = sim::LoadWorld("lab");
  SimDroneLink link(world, QuietOptions());
  std::string err;
  ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err));
  VelocityCommand turn;
  turn.yaw_rate = 0.4;
  Fly(&link, turn, 2.0);  // turn to ~0.8 rad (minus the lag's start-up)
  const double yaw = link.State().true_yaw;
  EXPECT_NEAR(yaw, 0.8, 0.05);
  // Now "left" in the body frame is (-sin yaw, cos yaw) in the world.
  const Eigen::Vector3d p0 = link.State().true_position;
  VelocityCommand left;
  left.velocity = Eigen::Vector3d(0, 0.25, 0);
  Fly(&link, left, 2.0);
  const Eigen::Vector3d d = link.State().true_position - p0;
  EXPECT_NEAR(d.x(), -0.5 * std::sin(yaw), 0.03);
  EXPECT_NEAR(d.y(), 0.5 * std::cos(yaw), 0.03);
}

// A steady wind w with zero velocity commands: the onboard hold point keeps
// the vehicle at the lag's steady offset w tau (1 - exp(-t / tau)), as the
// lag of a fixed setpoint does (sim/vehicle.h); without it the vehicle
// drifts with the wind, w t.
TEST(SimDroneLink, OnboardHoldKeepsTheVehicleNearItsHoldPointInWind) {
  const sim::World world = sim::LoadWorld("lab");
  for (const bool hold : {true, false}) {
    SimLinkOptions o = QuietOptions();
    o.drone.vehicle.mean_wind = Eigen::Vector3d(0.3, 0, 0);
    o.onboard_hold = hold;
    SimDroneLink link(world, o);
    std::string err;
    ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err));
    Fly(&link, VelocityCommand(), 5.0);
    const double tau = o.drone.vehicle.position_time_constant;
    const double drift = link.State().true_position.x() - world.start_position.x();
    if (hold)
      EXPECT_NEAR(drift, 0.3 * tau * (1 - std::exp(-5.0 / tau)), 0.01);
    else
      EXPECT_NEAR(drift, 0.3 * 5.0, 0.01);
  }
}

TEST(SimDroneLink, StaleCommandBecomesHover) {
  const sim::World world = sim::LoadWorld("lab");
  SimDroneLink link(world, QuietOptions());
  std::string err;
  ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err));
  VelocityCommand c;
  c.velocity = Eigen::Vector3d(0.4, 0, 0);
  ASSERT_TRUE(link.SendVelocity(c));
  link.Advance(5.0);
  // Moves for the 0.5 s command timeout (0.2 m), then decays toward the
  // last setpoint (0.4 m/s * tau 0.8 s further at most).
  const double dx = link.State().true_position.x() - world.start_position.x();
  EXPECT_GT(dx, 0.19);
  EXPECT_LT(dx, 0.2 + 0.4 * 0.8 + 0.01);
  const double x5 = link.State().true_position.x();
  link.Advance(2.0);
  EXPECT_NEAR(link.State().true_position.x(), x5, 1e-3);
}

TEST(SimDroneLink, CommandsAreClampedToTheVehicleLimits) {
  const sim::World world = sim::LoadWorld("lab");
  SimDroneLink link(world, QuietOptions());
  std::string err;
  ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err));
  VelocityCommand c;
  c.velocity = Eigen::Vector3d(5.0, 0, 0);  // the vehicle's limit is 1 m/s
  Fly(&link, c, 1.0);
  EXPECT_NEAR(link.State().true_position.x() - world.start_position.x(), 1.0, 0.02);
  EXPECT_NE(link.State().status.find("clamped"), std::string::npos);
}

TEST(SimDroneLink, FramesCarryTruthAndLandmarkIds) {
  const sim::World world = sim::LoadWorld("lab");
  SimDroneLink link(world, QuietOptions());
  std::string err;
  ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err));
  link.Advance(1.0);
  const auto frames = link.PollFrames();
  // 10 fps: frames 0 (t = 0) .. 10 (t = 1 s).
  ASSERT_EQ(frames.size(), 11u);
  const sim::FeatureSimulator fs(world);
  for (size_t i = 0; i < frames.size(); ++i) {
    const LinkFrame& f = frames[i];
    EXPECT_EQ(f.index, i);
    EXPECT_TRUE(f.has_truth);
    EXPECT_TRUE(f.gray.empty());
    ASSERT_GT(f.features.size(), 20u);
    // Each feature is its landmark's projection (0.5 px noise).
    for (const auto& lf : f.features) {
      const auto& lm = fs.landmarks()[lf.landmark_id];
      ASSERT_EQ(lm.id, lf.landmark_id);
      const auto px = link.camera().Project(f.true_cam_from_world * lm.position);
      ASSERT_TRUE(px.has_value());
      EXPECT_LT((*px - lf.xy).norm(), 3.0);
    }
  }
  EXPECT_FALSE(link.PollImu().empty());
}

TEST(SimDroneLink, RenderedFramesAreGreyImages) {
  const sim::World world = sim::LoadWorld("lab");
  SimLinkOptions o = DefaultSimLinkOptions(1, false, true);
  SimDroneLink link(world, o);
  std::string err;
  ASSERT_TRUE(link.Connect(&err));
  link.Advance(0.1);
  const auto frames = link.PollFrames();
  ASSERT_FALSE(frames.empty());
  EXPECT_EQ(frames[0].gray.type(), CV_8UC1);
  EXPECT_EQ(frames[0].gray.cols, link.camera().width);
  EXPECT_EQ(frames[0].gray.rows, link.camera().height);
  EXPECT_TRUE(frames[0].features.empty());
}

TEST(SimDroneLink, LagLosesCommandsAndData) {
  const sim::World world = sim::LoadWorld("lab");
  SimLinkOptions o = QuietOptions();
  o.drone.faults.lag_rate_per_min = 6.0;
  o.drone.faults.lag_min_s = 3.0;
  o.drone.faults.lag_max_s = 3.0;
  o.drone.faults.horizon_s = 300.0;
  SimDroneLink link(world, o);
  std::string err;
  ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err));
  const sim::FaultSchedule schedule(o.drone.faults);
  ASSERT_FALSE(schedule.events().empty());
  const sim::FaultEvent& lag = schedule.events().front();
  ASSERT_EQ(lag.kind, sim::FaultKind::kLag);
  link.Advance(std::ceil((lag.start + 0.5) / 0.005) * 0.005);
  link.PollFrames();
  link.PollImu();
  EXPECT_FALSE(link.State().connected);
  EXPECT_FALSE(link.SendVelocity(VelocityCommand()));
  link.Advance(1.0);
  EXPECT_TRUE(link.PollFrames().empty());
  EXPECT_TRUE(link.PollImu().empty());
  link.Advance(lag.end - link.Now() + 0.5);
  EXPECT_TRUE(link.State().connected);
  EXPECT_TRUE(link.SendVelocity(VelocityCommand()));
}

TEST(SimDroneLink, LandDescendsAndStops) {
  const sim::World world = sim::LoadWorld("lab");
  SimDroneLink link(world, QuietOptions());
  std::string err;
  ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err));
  ASSERT_TRUE(link.State().flying);
  ASSERT_TRUE(link.Land(&err));
  link.Advance(6.0);
  EXPECT_FALSE(link.State().flying);
  EXPECT_LT(link.State().true_position.z(), 0.2);
}

// The stairs world's upper level is a box 1.5 m high (x 6.0-9.49): a
// vehicle above it lands on it, 0.1 m above its top, not through it at
// 0.1 m above the lower floor.
TEST(SimDroneLink, LandStopsOnTheSurfaceUnderTheBody) {
  sim::World world = sim::LoadWorld("stairs");
  world.start_position = Eigen::Vector3d(7.5, 0.0, 2.7);
  SimDroneLink link(world, QuietOptions());
  std::string err;
  ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err));
  ASSERT_TRUE(link.Land(&err));
  link.Advance(10.0);
  EXPECT_FALSE(link.State().flying);
  EXPECT_NEAR(link.State().true_position.z(), 1.5 + 0.1, 0.03);
}

}  // namespace
}  // namespace amloc::online
