// Dead reckoning on a link's own odometry: the propagator against hand
// computations, and the flight loop on a simulated link that has no IMU,
// only odometry (the simulator's true pose, as an autopilot's EKF would give
// it), so the initialisation's metric baseline comes from the odometry.
#include "amloc/online/link_odometry.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "amloc/core/error.h"
#include "amloc/online/flight_loop.h"
#include "amloc/online/sim_link.h"
#include "amloc/sim/world.h"
#include "common/flight_test_util.h"
#include "common/test_util.h"

namespace amloc::online {
namespace {

LinkOdometry Sample(double t, double x, double y, double z, double yaw,
                    Eigen::Vector3d v = Eigen::Vector3d::Zero(), double yaw_rate = 0.0) {
  LinkOdometry o;
  o.time = t;
  o.position = Eigen::Vector3d(x, y, z);
  o.yaw = yaw;
  o.velocity = v;
  o.yaw_rate = yaw_rate;
  return o;
}

TEST(OdometryPropagator, CarriesTheRelativeMotionOverToTheFix) {
  OdometryPropagator p;
  // Odometry world: the vehicle at (10, 0, 5) heading +x, then 1 m forward
  // and 0.5 m up, turned by +0.2 rad.
  p.Add(Sample(0.0, 10, 0, 5, 0.0));
  p.Add(Sample(1.0, 11, 0, 5.5, 0.2));
  // Flight world: the same body at (1, 2, 1) heading +y (yaw pi/2): forward
  // is +y there, so the body ends at (1, 3, 1.5) with yaw pi/2 + 0.2.
  p.Fix(0.0, Eigen::Vector3d(1, 2, 1), M_PI / 2);
  Eigen::Vector3d pos;
  double yaw;
  p.PoseAt(1.0, &pos, &yaw);
  EXPECT_NEAR((pos - Eigen::Vector3d(1, 3, 1.5)).norm(), 0.0, 1e-12) << pos.transpose();
  EXPECT_NEAR(yaw, M_PI / 2 + 0.2, 1e-12);
  // Half way: linear interpolation, (1, 2.5, 1.25), yaw pi/2 + 0.1.
  p.PoseAt(0.5, &pos, &yaw);
  EXPECT_NEAR((pos - Eigen::Vector3d(1, 2.5, 1.25)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(yaw, M_PI / 2 + 0.1, 1e-12);
}

TEST(OdometryPropagator, TheOdometryHeadingAtTheFixIsTakenOut) {
  OdometryPropagator p;
  // Odometry heading -pi/2 (facing -y) moves 2 m along -y: forward in the body.
  p.Add(Sample(0.0, 0, 0, 0, -M_PI / 2));
  p.Add(Sample(2.0, 0, -2, 0, -M_PI / 2));
  p.Fix(0.0, Eigen::Vector3d::Zero(), 0.0);  // flight heading +x
  Eigen::Vector3d pos;
  double yaw;
  p.PoseAt(2.0, &pos, &yaw);
  EXPECT_NEAR((pos - Eigen::Vector3d(2, 0, 0)).norm(), 0.0, 1e-12) << pos.transpose();
  EXPECT_NEAR(yaw, 0.0, 1e-12);
}

TEST(OdometryPropagator, InterpolatesYawOnTheShorterArc) {
  OdometryPropagator p;
  p.Add(Sample(0.0, 0, 0, 0, M_PI - 0.1));
  p.Add(Sample(1.0, 0, 0, 0, -M_PI + 0.1));  // +0.2 rad through pi
  const auto mid = p.At(0.5);
  ASSERT_TRUE(mid.has_value());
  EXPECT_NEAR(std::abs(mid->yaw), M_PI, 1e-12);
  p.Fix(0.0, Eigen::Vector3d::Zero(), 0.0);
  Eigen::Vector3d pos;
  double yaw;
  p.PoseAt(1.0, &pos, &yaw);
  EXPECT_NEAR(yaw, 0.2, 1e-12);
}

TEST(OdometryPropagator, ExtrapolatesAtMostTheLimitWithTheSampleRates) {
  OdometryPropagator p(5.0, 0.2);
  p.Add(Sample(1.0, 0, 0, 0, 0.0, Eigen::Vector3d(0.5, 0, 0), 0.1));
  // 0.1 s past the sample: 0.05 m, 0.01 rad further.
  auto o = p.At(1.1);
  ASSERT_TRUE(o.has_value());
  EXPECT_NEAR(o->position.x(), 0.05, 1e-12);
  EXPECT_NEAR(o->yaw, 0.01, 1e-12);
  // 1 s past: held at the 0.2 s limit.
  o = p.At(2.0);
  EXPECT_NEAR(o->position.x(), 0.1, 1e-12);
  // Before the first sample: backwards, also limited.
  o = p.At(0.0);
  EXPECT_NEAR(o->position.x(), -0.1, 1e-12);
}

TEST(OdometryPropagator, AFixBeforeAnySampleAnchorsOnTheFirst) {
  OdometryPropagator p;
  EXPECT_FALSE(p.At(0.0).has_value());
  p.Fix(0.0, Eigen::Vector3d(1, 1, 1), 0.3);
  Eigen::Vector3d pos;
  double yaw;
  p.PoseAt(0.5, &pos, &yaw);  // no odometry yet: the fix itself
  EXPECT_EQ(pos, Eigen::Vector3d(1, 1, 1));
  EXPECT_EQ(yaw, 0.3);
  p.Add(Sample(0.2, 5, 5, 5, 0.0));
  p.Add(Sample(0.4, 5.1, 5, 5, 0.0));
  p.PoseAt(0.4, &pos, &yaw);
  EXPECT_NEAR((pos - Eigen::Vector3d(1 + 0.1 * std::cos(0.3), 1 + 0.1 * std::sin(0.3), 1)).norm(),
              0.0, 1e-12);
}

TEST(OdometryPropagator, DropsNonFiniteAndOutOfOrderSamples) {
  OdometryPropagator p;
  p.Add(Sample(1.0, 0, 0, 0, 0.0));
  p.Add(Sample(0.5, 9, 9, 9, 0.0));  // older than the newest
  p.Add(Sample(2.0, std::nan(""), 0, 0, 0.0));
  EXPECT_EQ(p.latest_time(), 1.0);
  EXPECT_EQ(p.At(1.0)->position, Eigen::Vector3d::Zero());
  // History: samples older than history_s before the newest go (two kept).
  OdometryPropagator q(1.0, 0.0);
  for (int i = 0; i <= 30; ++i) q.Add(Sample(0.1 * i, 0.1 * i, 0, 0, 0.0));
  EXPECT_NEAR(q.At(0.0)->position.x(), 2.0, 0.11);  // the oldest kept is ~2.0 s
}

// SimDroneLink without IMU, with odometry: the true body pose at every
// vehicle step, in a world frame shifted and turned against the flight's
// (as an autopilot's local frame would be). Velocities by finite
// differences of the truth.
class OdometryOnlySimLink : public DroneLink {
 public:
  OdometryOnlySimLink(const sim::World& world, uint64_t seed)
      : sim_(world, DefaultSimLinkOptions(seed, true, false)) {}
  std::string Name() const override { return "sim-odometry"; }
  bool Simulated() const override { return true; }
  Camera camera() const override { return sim_.camera(); }
  bool Connect(std::string* e) override { return sim_.Connect(e); }
  bool Takeoff(std::string* e) override { return sim_.Takeoff(e); }
  bool Land(std::string* e) override { return sim_.Land(e); }
  void EmergencyStop() override { sim_.EmergencyStop(); }
  bool SendVelocity(const VelocityCommand& c) override { return sim_.SendVelocity(c); }
  void Advance(double dt) override {
    // In steps of 0.02 s (a 50 Hz odometry stream).
    const int n = static_cast<int>(std::lround(dt / 0.02));
    for (int i = 0; i < n; ++i) {
      sim_.Advance(0.02);
      const LinkState s = sim_.State();
      LinkOdometry o;
      o.time = sim_.Now();
      o.position = kOffset + Eigen::AngleAxisd(kTurn, Eigen::Vector3d::UnitZ()) * s.true_position;
      o.yaw = s.true_yaw + kTurn;
      if (have_last_) {
        o.velocity = (o.position - last_.position) / (o.time - last_.time);
        o.yaw_rate = std::remainder(o.yaw - last_.yaw, 2 * M_PI) / (o.time - last_.time);
      }
      last_ = o;
      have_last_ = true;
      odometry_.push_back(o);
    }
    sim_.PollImu();  // discarded: this link has no IMU
  }
  double Now() const override { return sim_.Now(); }
  std::vector<LinkFrame> PollFrames() override { return sim_.PollFrames(); }
  std::vector<LinkImu> PollImu() override { return {}; }
  bool HasOdometry() const override { return true; }
  std::vector<LinkOdometry> PollOdometry() override {
    std::vector<LinkOdometry> out;
    out.swap(odometry_);
    return out;
  }
  LinkState State() const override { return sim_.State(); }

 private:
  const Eigen::Vector3d kOffset = Eigen::Vector3d(100, -50, 3);
  const double kTurn = 2.0;
  SimDroneLink sim_;
  std::vector<LinkOdometry> odometry_;
  LinkOdometry last_;
  bool have_last_ = false;
};

TEST(FlightLoopOdometry, InitialisesAndFliesOnLinkOdometryWithoutImu) {
  const sim::World world = sim::LoadWorld("stairs");
  OdometryOnlySimLink link(world, 1);
  testing::TempDir dir;
  FlightOptions o;
  o.start_position = world.start_position;
  o.start_yaw = world.start_yaw;
  o.max_duration_s = 120;
  o.output_dir = dir.path();
  FlightLoop loop(&link, o, &world);
  const Goal goal{1, Eigen::Vector3d(1.2, 0.0, 1.2), 0.0};
  const FlightReport r = loop.Run({goal});
  EXPECT_EQ(r.dead_reckoning, "odometry");
  ASSERT_TRUE(r.initialised) << r.end_reason;
  EXPECT_TRUE(r.success) << r.end_reason;
  // The metric baseline: the two initialisation keyframes are as far apart
  // as the true camera centres of their frames (the odometry is the truth
  // here, so only the frame / odometry timing is left: 1 cm).
  const auto kfs = testing::ReadKeyframesCsv(dir.File("keyframes.csv"));
  ASSERT_GE(kfs.size(), 2u);
  const auto& [e1, t1] = kfs.begin()->second;
  const auto& [e2, t2] = std::next(kfs.begin())->second;
  const double est = (e2 - e1).norm(), truth = (t2 - t1).norm();
  EXPECT_GT(truth, o.localizer.init_min_baseline_m - 0.05);
  EXPECT_NEAR(est, truth, 0.01);
  ASSERT_TRUE(r.init_baseline_m.has_value());
  EXPECT_NEAR(*r.init_baseline_m, truth, 0.01);
  // The vehicle really is at the goal (truth of the last tick before landing).
  const auto it = std::find_if(loop.ticks().begin(), loop.ticks().end(),
                               [](const TickRecord& t) { return t.phase == "land"; });
  ASSERT_NE(it, loop.ticks().end());
  EXPECT_LT((it->true_position - goal.position).norm(), 0.4);
  ASSERT_TRUE(r.position_rmse_m.has_value());
  EXPECT_LT(*r.position_rmse_m, 0.15);
  const std::string report = testing::ReadFile(dir.File("report.json"));
  EXPECT_NE(report.find("\"dead_reckoning\": \"odometry\""), std::string::npos);
}

TEST(FlightLoopOdometry, OdometryOnALinkWithoutItIsAnError) {
  const sim::World world = sim::LoadWorld("lab");
  SimDroneLink link(world, DefaultSimLinkOptions(1, true, false));
  FlightOptions o;
  o.dead_reckoning = "odometry";
  FlightLoop loop(&link, o, &world);
  try {
    loop.Run({Goal{1, Eigen::Vector3d(0.3, 0, 1.2), 0.0}});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no odometry"), std::string::npos) << e.what();
  }
  FlightOptions bad;
  bad.dead_reckoning = "gps";
  EXPECT_NE(bad.Check().find("dead_reckoning"), std::string::npos);
  // The simulator has no odometry: auto means the IMU.
  FlightOptions a;
  a.max_duration_s = 3;
  FlightLoop auto_loop(&link, a, &world);
  EXPECT_EQ(auto_loop.Run({Goal{1, Eigen::Vector3d(0.3, 0, 1.2), 0.0}}).dead_reckoning, "imu");
}

}  // namespace
}  // namespace amloc::online
