// The flight loop's initialisation through the MAVLink link against the fake
// autopilot on 127.0.0.1 (a real, non-dry take-off, arm and sideways
// manoeuvre over UDP): the metric baseline must be the translation the fake
// flew. MAVLink carries no camera, so the test link adds feature-level
// frames (sim::FeatureSimulator in the "stairs" world) rendered at the fake
// autopilot's true pose at the moment of the poll; everything else (commands,
// telemetry, odometry, IMU) is the MavlinkLink's.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "amloc/online/fake_autopilot.h"
#include "amloc/online/flight_loop.h"
#include "amloc/online/mavlink_frames.h"
#include "amloc/online/mavlink_link.h"
#include "amloc/sim/features.h"
#include "amloc/sim/render.h"
#include "amloc/sim/vehicle.h"
#include "amloc/sim/world.h"
#include "common/flight_test_util.h"
#include "common/test_util.h"

namespace amloc::online {
namespace {

// The fake's NED pose -> the simulator world: the fake starts at NED 0 with
// heading yaw0; the sim world is its take-off frame (TakeoffFrame at the
// NED origin, x along yaw0, z up) shifted so that the hover point
// (takeoff altitude above the start) is the world's start position.
class MavlinkWithSimCamera : public DroneLink {
 public:
  MavlinkWithSimCamera(const MavlinkLinkOptions& options, const FakeAutopilot& fake,
                       const sim::World& world, double yaw0_ned, Eigen::Vector3d camera_offset)
      : mav_(options),
        fake_(fake),
        world_(world),
        features_(world),
        camera_(sim::ArDroneFrontCamera()),
        cam_from_body_(sim::ForwardCamFromBody(camera_offset)) {
    frame_.yaw0_ned = yaw0_ned;
    offset_ = world.start_position - Eigen::Vector3d(0, 0, options.takeoff_altitude_m);
    feature_options_.seed = 11;
  }

  std::string Name() const override { return mav_.Name(); }
  std::string Describe() const override { return mav_.Describe() + " + sim camera"; }
  Camera camera() const override { return camera_; }
  bool Connect(std::string* e) override { return mav_.Connect(e); }
  bool Takeoff(std::string* e) override { return mav_.Takeoff(e); }
  bool Land(std::string* e) override { return mav_.Land(e); }
  void EmergencyStop() override { mav_.EmergencyStop(); }
  void set_dry_run(bool d) override {
    DroneLink::set_dry_run(d);
    mav_.set_dry_run(d);
  }
  bool SendVelocity(const VelocityCommand& c) override { return mav_.SendVelocity(c); }
  void Advance(double dt) override { mav_.Advance(dt); }
  double Now() const override { return mav_.Now(); }
  std::vector<LinkImu> PollImu() override { return mav_.PollImu(); }
  bool HasOdometry() const override { return mav_.HasOdometry(); }
  std::vector<LinkOdometry> PollOdometry() override { return mav_.PollOdometry(); }
  LinkState State() const override {
    LinkState s = mav_.State();
    const FakeAutopilotStatus f = fake_.status();
    s.has_truth = true;
    s.true_position = offset_ + frame_.WorldFromNed(f.position_ned);
    s.true_yaw = frame_.WorldYawFromNedYaw(f.yaw_ned);
    return s;
  }
  // One frame per poll, at the fake's pose now.
  std::vector<LinkFrame> PollFrames() override {
    const FakeAutopilotStatus f = fake_.status();
    LinkFrame l;
    l.index = next_index_++;
    l.capture_time = l.arrival_time = mav_.Now();
    const Eigen::Vector3d p = offset_ + frame_.WorldFromNed(f.position_ned);
    const double yaw = frame_.WorldYawFromNedYaw(f.yaw_ned);
    l.true_cam_from_world = (sim::WorldFromBody(p, yaw) * cam_from_body_.Inverse()).Inverse();
    l.has_truth = true;
    const sim::FeatureFrame ff =
        features_.Observe(camera_, l.true_cam_from_world, l.index, feature_options_);
    for (const auto& sf : ff.features)
      l.features.push_back(LinkFeature{sf.landmark_id, sf.xy, sf.level});
    return {l};
  }

 private:
  MavlinkLink mav_;
  const FakeAutopilot& fake_;
  const sim::World& world_;
  sim::FeatureSimulator features_;
  sim::FeatureOptions feature_options_;
  Camera camera_;
  Rigid3d cam_from_body_;
  TakeoffFrame frame_;
  Eigen::Vector3d offset_;
  uint64_t next_index_ = 0;
};

struct InitRun {
  FlightReport report;
  double est_baseline = 0.0, true_baseline = 0.0;
  bool ever_armed = false;
  Eigen::Vector3d moved_ned = Eigen::Vector3d::Zero();
};

// Takes off through the link (PX4 offboard or ArduPilot guided), flies the
// initialisation manoeuvre, stops once initialised and lands.
InitRun FlyInitialisation(const std::string& dead_reckoning, double yaw0_ned, bool px4 = true) {
  const sim::World world = sim::LoadWorld("stairs");
  FakeAutopilotOptions f;
  f.heartbeat_hz = 5.0;
  f.climb_speed_mps = 2.0;
  f.land_speed_mps = 2.0;
  f.yaw0_ned = yaw0_ned;
  f.px4 = px4;
  FakeAutopilot fake(f);
  std::string error;
  EXPECT_TRUE(fake.Start(&error)) << error;
  MavlinkLinkOptions m;
  m.autopilot_host = "127.0.0.1";
  m.autopilot_port = fake.port();
  m.local_port = 0;
  m.heartbeat_rate_hz = 5.0;
  m.ack_timeout_s = 0.3;
  m.command_attempts = 5;
  m.connect_timeout_s = 3.0;
  m.pre_stream_s = 0.3;
  m.takeoff_altitude_m = 1.0;
  m.takeoff_timeout_s = 5.0;
  FlightOptions o;
  o.start_position = world.start_position;
  o.start_yaw = 0.0;  // the sim world is the take-off frame: heading +x
  o.settle_s = 0.5;
  o.max_duration_s = 20.0;
  o.dead_reckoning = dead_reckoning;
  MavlinkWithSimCamera link(m, fake, world, yaw0_ned, o.camera_offset);
  testing::TempDir dir;
  o.output_dir = dir.path();
  FlightLoop loop(&link, o, &world);
  Eigen::Vector3d start_ned = Eigen::Vector3d::Zero();
  bool started = false;
  loop.on_tick = [&](const TickRecord& t) {
    if (t.phase == "init" && !started) {
      start_ned = fake.status().position_ned;
      started = true;
    }
    if (t.phase == "fly") loop.RequestStop();
  };
  InitRun run;
  run.report = loop.Run({Goal{1, world.start_position + Eigen::Vector3d(1, 0, 0), 0.0}});
  run.ever_armed = fake.status().ever_armed;
  run.moved_ned = fake.status().position_ned - start_ned;
  const auto kfs = testing::ReadKeyframesCsv(dir.File("keyframes.csv"));
  if (kfs.size() >= 2) {
    const auto& [e1, t1] = kfs.begin()->second;
    const auto& [e2, t2] = std::next(kfs.begin())->second;
    run.est_baseline = (e2 - e1).norm();
    run.true_baseline = (t2 - t1).norm();
  }
  return run;
}

TEST(MavlinkFlight, InitialisesWithTheAutopilotsMetricOdometry) {
  const InitRun run = FlyInitialisation("auto", 0.7);
  const FlightReport& r = run.report;
  EXPECT_TRUE(run.ever_armed);  // a real (fake) take-off, not a dry run
  EXPECT_EQ(r.dead_reckoning, "odometry");
  ASSERT_TRUE(r.initialised) << r.end_reason;
  EXPECT_TRUE(r.landed);
  RecordProperty("est_baseline_mm", static_cast<int>(std::lround(1000 * run.est_baseline)));
  RecordProperty("true_baseline_mm", static_cast<int>(std::lround(1000 * run.true_baseline)));
  // The fake flew sideways (left of heading 0.7 rad, clockwise from north:
  // NED direction (sin 0.7, -cos 0.7)), at least the least baseline.
  EXPECT_GT(run.true_baseline, 0.35);
  EXPECT_GT(
      run.moved_ned.head<2>().normalized().dot(Eigen::Vector2d(std::sin(0.7), -std::cos(0.7))),
      0.99)
      << run.moved_ned.transpose();
  // The map's scale: the two initialisation keyframes as far apart as the
  // fake's true camera centres (2 cm, 5 %: telemetry at 30 Hz against
  // frames polled at 10 Hz on the wall clock; a 10 % scale error fails).
  EXPECT_NEAR(run.est_baseline, run.true_baseline, 0.02);
  ASSERT_TRUE(r.init_baseline_m.has_value());
  EXPECT_NEAR(*r.init_baseline_m, run.true_baseline, 0.02);
}

TEST(MavlinkFlight, InitialisesOnArduPilotToo) {
  const InitRun run = FlyInitialisation("auto", -2.0, /*px4=*/false);
  const FlightReport& r = run.report;
  EXPECT_TRUE(run.ever_armed);
  EXPECT_EQ(r.dead_reckoning, "odometry");
  ASSERT_TRUE(r.initialised) << r.end_reason;
  EXPECT_TRUE(r.landed);
  EXPECT_GT(run.true_baseline, 0.35);
  EXPECT_GT(
      run.moved_ned.head<2>().normalized().dot(Eigen::Vector2d(std::sin(-2.0), -std::cos(-2.0))),
      0.99)
      << run.moved_ned.transpose();
  EXPECT_NEAR(run.est_baseline, run.true_baseline, 0.02);
}

TEST(MavlinkFlight, InitialisesOnHighresImuToo) {
  const InitRun run = FlyInitialisation("imu", 0.0);
  const FlightReport& r = run.report;
  EXPECT_EQ(r.dead_reckoning, "imu");
  ASSERT_TRUE(r.initialised) << r.end_reason;
  RecordProperty("est_baseline_mm", static_cast<int>(std::lround(1000 * run.est_baseline)));
  RecordProperty("true_baseline_mm", static_cast<int>(std::lround(1000 * run.true_baseline)));
  EXPECT_GT(run.true_baseline, 0.35);
  // Double integration of 50 Hz samples stamped at arrival: 3 cm.
  EXPECT_NEAR(run.est_baseline, run.true_baseline, 0.03);
}

}  // namespace
}  // namespace amloc::online
