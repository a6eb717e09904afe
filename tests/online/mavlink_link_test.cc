// MavlinkLink against the fake autopilot (PX4 and ArduPilot flavours) on
// 127.0.0.1 with ephemeral ports.
#include "amloc/online/mavlink_link.h"

#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <thread>

#include "amloc/core/error.h"
#include "amloc/online/fake_autopilot.h"

namespace amloc::online {
namespace {

using namespace mavlink;  // NOLINT

bool WaitFor(const std::function<bool()>& cond, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (cond()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return cond();
}

struct Rig {
  explicit Rig(FakeAutopilotOptions f = {}, bool dry_run = false) : fake(Fake(f)) {
    std::string error;
    EXPECT_TRUE(fake.Start(&error)) << error;
    MavlinkLinkOptions o;
    o.autopilot_host = "127.0.0.1";
    o.autopilot_port = fake.port();
    o.local_port = 0;
    o.heartbeat_rate_hz = 5.0;
    o.ack_timeout_s = 0.3;
    o.command_attempts = 5;
    o.connect_timeout_s = 3.0;
    o.link_timeout_s = 0.6;
    o.failsafe_land_after_s = 1.0;
    o.pre_stream_s = 0.3;
    o.takeoff_altitude_m = 0.6;
    o.takeoff_timeout_s = 5.0;
    link = std::make_unique<MavlinkLink>(o);
    link->set_dry_run(dry_run);
  }
  static FakeAutopilotOptions Fake(FakeAutopilotOptions f) {
    f.heartbeat_hz = 5.0;  // 1 Hz on the real thing; 5 Hz keeps the tests short
    f.climb_speed_mps = 2.0;
    f.land_speed_mps = 2.0;
    return f;
  }
  FakeAutopilot fake;
  std::unique_ptr<MavlinkLink> link;
};

void FlyForwardAndCheck(Rig& rig, double yaw0_ned) {
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  const LinkState s = rig.link->State();
  EXPECT_TRUE(s.flying);
  EXPECT_GT(s.position.z(), 0.5);  // world z up
  const Eigen::Vector3d start = rig.fake.status().position_ned;
  // 0.5 m/s forward in the body (FLU) for about 1 s: in NED the vehicle
  // moves along its heading yaw0 (cos, sin), not up or down.
  VelocityCommand forward;
  forward.velocity.x() = 0.5;
  for (int i = 0; i < 10; ++i) {
    EXPECT_TRUE(rig.link->SendVelocity(forward));
    rig.link->Advance(0.1);
  }
  const Eigen::Vector3d moved = rig.fake.status().position_ned - start;
  EXPECT_GT(moved.norm(), 0.3);
  EXPECT_LT(moved.norm(), 0.9);
  EXPECT_NEAR(moved.normalized().x(), std::cos(yaw0_ned), 0.05);
  EXPECT_NEAR(moved.normalized().y(), std::sin(yaw0_ned), 0.05);
  // (ArduPilot may still finish its take-off climb: the link returns at
  // 90 % of the altitude.)
  EXPECT_NEAR(moved.z(), 0.0, 0.1);
  // The link's world frame is the take-off frame: the move is along +x.
  ASSERT_TRUE(WaitFor([&] { return rig.link->State().position.x() > 0.3; }, 1.0));
  EXPECT_NEAR(rig.link->State().position.y(), 0.0, 0.05);
  // Up is up: +0.5 m/s vz raises world z and lowers NED z.
  VelocityCommand up;
  up.velocity.z() = 0.5;
  const double z0 = rig.fake.status().position_ned.z();
  for (int i = 0; i < 4; ++i) {
    rig.link->SendVelocity(up);
    rig.link->Advance(0.1);
  }
  EXPECT_LT(rig.fake.status().position_ned.z(), z0 - 0.05);
  ASSERT_TRUE(rig.link->Land(&error)) << error;
  ASSERT_TRUE(WaitFor([&] { return !rig.link->State().flying; }, 5.0));
  EXPECT_FALSE(rig.fake.status().armed);
}

TEST(MavlinkLink, Px4OffboardTakeoffFlyLand) {
  FakeAutopilotOptions f;
  f.yaw0_ned = 0.6;
  Rig rig(f);
  FlyForwardAndCheck(rig, 0.6);
  EXPECT_EQ(rig.link->flavour(), AutopilotFlavour::kPx4);
  const FakeAutopilotStatus st = rig.fake.status();
  EXPECT_EQ(st.commands.count(kMavCmdDoSetMode), 1u);
  EXPECT_GE(st.commands.at(kMavCmdComponentArmDisarm), 1u);
  EXPECT_EQ(st.commands.count(kMavCmdNavTakeoff), 0u);  // PX4 climbs in OFFBOARD
  EXPECT_GT(st.setpoints, 0u);
  EXPECT_GE(st.commands.at(kMavCmdNavLand), 1u);
  EXPECT_GT(st.gcs_heartbeats, 0u);
}

TEST(MavlinkLink, ArduPilotGuidedTakeoffFlyLand) {
  FakeAutopilotOptions f;
  f.px4 = false;
  f.yaw0_ned = -2.0;
  Rig rig(f);
  FlyForwardAndCheck(rig, -2.0);
  EXPECT_EQ(rig.link->flavour(), AutopilotFlavour::kArduPilot);
  EXPECT_GE(rig.fake.status().commands.at(kMavCmdNavTakeoff), 1u);
}

TEST(MavlinkLink, StreamsSetpointsAtTheConfiguredRate) {
  Rig rig;
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  // No SendVelocity at all for 1.5 s: the I/O thread keeps the 20 Hz stream
  // (PX4 would leave OFFBOARD below 2 Hz) and the fake stays in OFFBOARD.
  const uint64_t before = rig.fake.status().setpoints;
  rig.link->Advance(1.5);
  const uint64_t streamed = rig.fake.status().setpoints - before;
  EXPECT_GE(streamed, 15u);  // >= 10 Hz over 1.5 s
  EXPECT_EQ(rig.fake.status().mode, "OFFBOARD");
  EXPECT_EQ(rig.fake.status().offboard_losses, 0u);
  EXPECT_NE(rig.link->State().status.find("hover"), std::string::npos);  // velocity watchdog
}

TEST(MavlinkLink, Px4RefusesOffboardWithoutSetpointsAndTheLinkSaysSo) {
  Rig rig;
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  // DO_SET_MODE OFFBOARD straight away, with no setpoint stream: denied.
  EXPECT_FALSE(rig.link->Command(kMavCmdDoSetMode, {1, 6, 0, 0, 0, 0, 0}, &error));
  EXPECT_NE(error.find("DENIED"), std::string::npos) << error;
}

TEST(MavlinkLink, ToleratesPacketLoss) {
  FakeAutopilotOptions f;
  f.drop_fraction = 0.2;
  f.seed = 3;
  Rig rig(f);
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;  // ACKs retried
  EXPECT_TRUE(rig.link->State().flying);
  ASSERT_TRUE(rig.link->Land(&error)) << error;
}

TEST(MavlinkLink, DetectsSilenceAndLandsAsFailSafe) {
  Rig rig;
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  VelocityCommand forward;
  forward.velocity.x() = 0.4;
  rig.link->SendVelocity(forward);
  rig.fake.set_silent(true);
  // link_timeout_s = 0.6 with 5 Hz heartbeats.
  ASSERT_TRUE(WaitFor([&] { return !rig.link->State().connected; }, 1.5));
  EXPECT_NE(rig.link->State().status.find("link lost"), std::string::npos);
  EXPECT_FALSE(rig.link->SendVelocity(forward));
  // Hover is streamed (the fake, still hearing us, stops), then NAV_LAND.
  ASSERT_TRUE(WaitFor([&] { return rig.fake.status().commands.count(kMavCmdNavLand) > 0; }, 3.0));
  EXPECT_EQ(rig.fake.status().mode, "LAND");
  EXPECT_NE(rig.link->State().status.find("fail-safe landing"), std::string::npos);
  rig.fake.set_silent(false);
  ASSERT_TRUE(WaitFor([&] { return rig.link->State().connected; }, 2.0));
}

TEST(FakeAutopilot, Px4LeavesOffboardWhenSetpointsStop) {
  Rig rig;
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  EXPECT_EQ(rig.fake.status().mode, "OFFBOARD");
  // The flight loop process dies: the stream stops. The fake (as PX4)
  // switches to HOLD.
  rig.link.reset();
  ASSERT_TRUE(WaitFor([&] { return rig.fake.status().mode == "HOLD"; }, 2.0));
  EXPECT_EQ(rig.fake.status().offboard_losses, 1u);
}

TEST(MavlinkLink, RawCommandLongIsAcknowledged) {
  Rig rig;
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  // DO_SET_MODE to PX4 AUTO.LOITER (main 4, sub 3): accepted, the fake holds.
  ASSERT_TRUE(rig.link->Command(kMavCmdDoSetMode, {1, 4, 3, 0, 0, 0, 0}, &error)) << error;
  EXPECT_EQ(rig.fake.status().mode, "HOLD");
  // The next heartbeat shows the mode: the link says it lost OFFBOARD and
  // refuses velocity commands.
  ASSERT_TRUE(WaitFor(
      [&] {
        return rig.link->State().status.find("left OFFBOARD (now AUTO.LOITER)") !=
               std::string::npos;
      },
      2.0))
      << rig.link->State().status;
  VelocityCommand forward;
  forward.velocity.x() = 0.5;
  EXPECT_FALSE(rig.link->SendVelocity(forward));
  // An unknown command: the ACK says UNSUPPORTED and the error names it.
  EXPECT_FALSE(rig.link->Command(31000, {0, 0, 0, 0, 0, 0, 0}, &error));
  EXPECT_NE(error.find("UNSUPPORTED"), std::string::npos) << error;
}

TEST(MavlinkLink, SendsVisionPoseInNed) {
  FakeAutopilotOptions f;
  f.yaw0_ned = M_PI / 2;  // take-off facing east
  Rig rig(f);
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  ASSERT_TRUE(WaitFor([&] { return rig.link->State().has_position; }, 2.0));
  // 1 m forward (east), 2 m left (north), 3 m up, turned 0.5 rad CCW.
  Rigid3d world_from_body(Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ())),
                          Eigen::Vector3d(1, 2, 3));
  rig.link->SendVisionPose(1.0, world_from_body);
  ASSERT_TRUE(WaitFor([&] { return rig.fake.status().vision_estimates > 0; }, 2.0));
  const std::vector<float> v = rig.fake.status().last_vision;
  ASSERT_EQ(v.size(), 6u);
  EXPECT_NEAR(v[0], 2.0, 1e-5);             // north
  EXPECT_NEAR(v[1], 1.0, 1e-5);             // east
  EXPECT_NEAR(v[2], -3.0, 1e-5);            // down
  EXPECT_NEAR(v[5], M_PI / 2 - 0.5, 1e-5);  // NED yaw, clockwise
}

// LOCAL_POSITION_NED + ATTITUDE as odometry samples in the take-off frame
// (drone_link.h), HIGHRES_IMU as level FLU IMU samples.
TEST(MavlinkLink, StreamsOdometryAndImuInTheLinkFrames) {
  FakeAutopilotOptions f;
  f.yaw0_ned = 2.5;  // any heading: the take-off frame's x is along it
  f.imu_hz = 50.0;
  Rig rig(f);
  EXPECT_TRUE(rig.link->HasOdometry());
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  // Hover for a moment (after the climb has stopped): the IMU measures +g
  // up (FLU), no rotation.
  rig.link->Advance(0.3);
  rig.link->PollImu();
  rig.link->Advance(0.3);
  const std::vector<LinkImu> hover = rig.link->PollImu();
  ASSERT_GE(hover.size(), 5u);
  for (const LinkImu& m : hover) {
    EXPECT_NEAR(m.accel.z(), 9.80665, 1e-3);
    EXPECT_NEAR(m.accel.head<2>().norm(), 0.0, 1e-3);
    EXPECT_NEAR(m.gyro.norm(), 0.0, 1e-6);
    EXPECT_GT(m.dt, 0.0);
  }
  rig.link->PollOdometry();
  const Eigen::Vector3d start_ned = rig.fake.status().position_ned;
  // 0.5 m/s to the left (body +y) for about 1 s.
  VelocityCommand left;
  left.velocity.y() = 0.5;
  for (int i = 0; i < 10; ++i) {
    EXPECT_TRUE(rig.link->SendVelocity(left));
    rig.link->Advance(0.1);
  }
  VelocityCommand stop;
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(rig.link->SendVelocity(stop));
    rig.link->Advance(0.1);
  }
  const Eigen::Vector3d moved_ned = rig.fake.status().position_ned - start_ned;
  const std::vector<LinkOdometry> odo = rig.link->PollOdometry();
  const std::vector<LinkImu> imu = rig.link->PollImu();
  ASSERT_GE(odo.size(), 20u);
  for (size_t i = 1; i < odo.size(); ++i) EXPECT_GE(odo[i].time, odo[i - 1].time);
  // In the take-off frame left is +y whatever the heading: no x, no z, the
  // same distance the fake flew (its telemetry is 1/30 s behind at most).
  const Eigen::Vector3d d = odo.back().position - odo.front().position;
  EXPECT_GT(moved_ned.norm(), 0.3);
  EXPECT_NEAR(d.y(), moved_ned.norm(), 0.03) << d.transpose();
  EXPECT_NEAR(d.x(), 0.0, 0.01);
  EXPECT_NEAR(d.z(), 0.0, 0.01);
  for (const LinkOdometry& o : odo) EXPECT_NEAR(o.yaw, 0.0, 1e-5);
  double max_vy = 0.0;
  for (const LinkOdometry& o : odo) max_vy = std::max(max_vy, o.velocity.y());
  EXPECT_NEAR(max_vy, 0.5, 1e-5);
  // The IMU's horizontal specific force, integrated, is the velocity change:
  // up to 0.5 m/s to the left, back to 0 at the stop (level vehicle, heading
  // constant: body y is world y).
  double vy = 0.0, peak = 0.0;
  for (const LinkImu& m : imu) {
    vy += m.accel.y() * m.dt;
    peak = std::max(peak, vy);
  }
  EXPECT_NEAR(peak, 0.5, 0.01);
  EXPECT_NEAR(vy, 0.0, 0.01);
  ASSERT_TRUE(rig.link->Land(&error)) << error;
}

// SET_MESSAGE_INTERVAL after the first HEARTBEAT: a fake that streams
// telemetry at 4 Hz and no IMU is asked for 30 Hz and 50 Hz.
TEST(MavlinkLink, AsksTheAutopilotForItsStreams) {
  FakeAutopilotOptions f;
  f.telemetry_hz = 4.0;
  f.imu_hz = 0.0;
  Rig rig(f);
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  ASSERT_TRUE(WaitFor(
      [&] { return rig.fake.status().commands.count(kMavCmdSetMessageInterval) > 0; }, 1.0));
  rig.link->Advance(0.3);  // the requests act
  rig.link->PollOdometry();
  rig.link->PollImu();
  rig.link->Advance(1.0);
  // 30 and 50 expected in the second; 4 and 0 without the requests.
  EXPECT_GT(rig.link->PollOdometry().size(), 15u);
  EXPECT_GT(rig.link->PollImu().size(), 25u);
  EXPECT_EQ(rig.fake.status().commands.at(kMavCmdSetMessageInterval), 3u);
  // Not asked (rates 0): the fake keeps its own.
  FakeAutopilotOptions g;
  g.telemetry_hz = 4.0;
  g.imu_hz = 0.0;
  FakeAutopilot fake(Rig::Fake(g));
  ASSERT_TRUE(fake.Start(&error)) << error;
  MavlinkLinkOptions o;
  o.autopilot_port = fake.port();
  o.local_port = 0;
  o.connect_timeout_s = 3.0;
  o.telemetry_request_hz = 0.0;
  o.imu_request_hz = 0.0;
  MavlinkLink link(o);
  ASSERT_TRUE(link.Connect(&error)) << error;
  link.Advance(0.3);
  link.PollOdometry();
  link.Advance(1.0);
  EXPECT_LT(link.PollOdometry().size(), 8u);
  EXPECT_TRUE(link.PollImu().empty());
  EXPECT_EQ(fake.status().commands.count(kMavCmdSetMessageInterval), 0u);
}

TEST(MavlinkLink, DryRunNeverArms) {
  Rig rig({}, /*dry_run=*/true);
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  EXPECT_TRUE(rig.link->Takeoff(&error));
  VelocityCommand forward;
  forward.velocity.x() = 0.5;
  EXPECT_TRUE(rig.link->SendVelocity(forward));
  EXPECT_TRUE(rig.link->Land(&error));
  rig.link->Advance(0.5);
  const FakeAutopilotStatus st = rig.fake.status();
  EXPECT_FALSE(st.ever_armed);
  EXPECT_TRUE(st.commands.empty());
  EXPECT_EQ(st.setpoints, 0u);
  EXPECT_GT(st.gcs_heartbeats, 0u);  // it did talk
  EXPECT_NE(rig.link->State().status.find("dry run"), std::string::npos);
}

TEST(MavlinkLink, NamesAutopilotModes) {
  EXPECT_EQ(AutopilotModeName(AutopilotFlavour::kPx4, 6u << 16), "OFFBOARD");
  EXPECT_EQ(AutopilotModeName(AutopilotFlavour::kPx4, (4u << 16) | (3u << 24)), "AUTO.LOITER");
  EXPECT_EQ(AutopilotModeName(AutopilotFlavour::kPx4, (4u << 16) | (6u << 24)), "AUTO.LAND");
  EXPECT_EQ(AutopilotModeName(AutopilotFlavour::kArduPilot, 4), "GUIDED");
  EXPECT_EQ(AutopilotModeName(AutopilotFlavour::kArduPilot, 9), "LAND");
}

TEST(MavlinkLink, SaysItHasNoCamera) {
  MavlinkLinkOptions o;
  MavlinkLink link(o);
  EXPECT_THROW(link.camera(), InputError);
  o.camera = Camera::Pinhole(1, 640, 480, 500, 500, 320, 240);
  EXPECT_EQ(MavlinkLink(o).camera().width, 640);
}

TEST(MavlinkLink, ConnectFailsWithoutAnAutopilot) {
  MavlinkLinkOptions o;
  o.local_port = 0;
  o.connect_timeout_s = 0.3;
  MavlinkLink link(o);
  std::string error;
  EXPECT_FALSE(link.Connect(&error));
  EXPECT_NE(error.find("no HEARTBEAT"), std::string::npos) << error;
}

}  // namespace
}  // namespace amloc::online
