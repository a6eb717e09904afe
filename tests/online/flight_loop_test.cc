// The flight loop's state machine on in-process links: the simulator, and a
// scripted wrapper around it that blacks out the link or blanks the camera
// on given time windows.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "amloc/online/demo_flight.h"
#include "amloc/online/flight_loop.h"
#include "amloc/online/sim_link.h"
#include "amloc/sim/faults.h"
#include "amloc/sim/world.h"
#include "common/test_util.h"

namespace amloc::online {
namespace {

// SimDroneLink with scripted faults: during a blackout nothing arrives,
// commands and landing requests fail and State().connected is false; during a
// blank window frames arrive without features (a covered lens).
class ScriptedLink : public DroneLink {
 public:
  ScriptedLink(const sim::World& world, uint64_t seed,
               const std::vector<sim::FaultEvent>& scripted_faults = {},
               const Eigen::Vector3d& accel_bias = Eigen::Vector3d::Zero())
      : sim_(world, WithFaults(DefaultSimLinkOptions(seed, true, false), scripted_faults,
                               accel_bias)) {}
  double blackout_from = 1e30, blackout_to = 1e30;
  double blank_from = 1e30, blank_to = 1e30;
  bool Dark() const { return Now() >= blackout_from && Now() < blackout_to; }

  std::string Name() const override { return "scripted"; }
  bool Simulated() const override { return true; }
  Camera camera() const override { return sim_.camera(); }
  bool Connect(std::string* e) override { return sim_.Connect(e); }
  bool Takeoff(std::string* e) override { return !Dark() && sim_.Takeoff(e); }
  bool Land(std::string* e) override {
    if (Dark()) {
      if (e) *e = "no reply";
      return false;
    }
    return sim_.Land(e);
  }
  void EmergencyStop() override {
    ++emergency_stops;
    sim_.EmergencyStop();
  }
  bool SendVelocity(const VelocityCommand& c) override {
    last_command = c;
    VelocityCommand sent = c;
    // A vehicle that does not turn (a stuck yaw) from yaw_frozen_from on.
    if (Now() >= yaw_frozen_from) sent.yaw_rate = 0.0;
    return !Dark() && sim_.SendVelocity(sent);
  }
  double yaw_frozen_from = 1e30;
  void Advance(double dt) override { sim_.Advance(dt); }
  double Now() const override { return sim_.Now(); }
  // A frozen video feed: frames captured in [freeze_from, freeze_to) carry
  // the features of the last frame before it (the same image, new times).
  double freeze_from = 1e30, freeze_to = 1e30;
  // From blank_sector_from on, frames whose camera axis (true heading) lies
  // within blank_sector_half_width of blank_sector_yaw carry no features: a
  // view that loses tracking and keeps it lost (a barren wall).
  double blank_sector_from = 1e30, blank_sector_yaw = 0.0, blank_sector_half_width = 0.0;
  std::vector<LinkFrame> PollFrames() override {
    auto frames = sim_.PollFrames();
    if (Dark()) return {};
    for (auto& f : frames) {
      if (f.capture_time >= blank_from && f.capture_time < blank_to) f.features.clear();
      if (f.capture_time >= blank_sector_from && f.has_truth) {
        const Eigen::Vector3d axis =
            f.true_cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ();
        if (std::abs(sim::WrapAngle(std::atan2(axis.y(), axis.x()) - blank_sector_yaw)) <
            blank_sector_half_width)
          f.features.clear();
      }
      if (f.capture_time >= freeze_from && f.capture_time < freeze_to && frozen_)
        f.features = frozen_->features;
      else if (f.capture_time < freeze_from)
        frozen_ = f;
    }
    return frames;
  }
  std::vector<LinkImu> PollImu() override {
    auto imu = sim_.PollImu();
    if (Dark()) return {};
    return imu;
  }
  std::vector<LinkNavdata> PollNavdata() override {
    auto nd = sim_.PollNavdata();
    if (Dark()) return {};
    for (auto& n : nd) n.altitude += altitude_offset;
    return nd;
  }
  // A biased altimeter (m added to every navdata altitude).
  double altitude_offset = 0.0;
  LinkState State() const override {
    LinkState s = sim_.State();
    if (Dark()) s.connected = false;
    return s;
  }
  int emergency_stops = 0;
  VelocityCommand last_command;
  std::optional<LinkFrame> frozen_;

 private:
  static SimLinkOptions WithFaults(SimLinkOptions o, const std::vector<sim::FaultEvent>& events,
                                   const Eigen::Vector3d& accel_bias) {
    o.drone.faults.scripted = events;
    o.drone.imu.initial_accel_bias = accel_bias;
    return o;
  }
  SimDroneLink sim_;
};

FlightOptions Options(const sim::World& world, double max_duration) {
  FlightOptions o;
  o.start_position = world.start_position;
  o.start_yaw = world.start_yaw;
  o.max_duration_s = max_duration;
  return o;
}

std::vector<Goal> NearGoal() { return {Goal{1, Eigen::Vector3d(1.2, 0.0, 1.2), 0.0}}; }

// n goals alternating between 2.5 m ahead of lab's start and the start.
std::vector<Goal> BackAndForth(int n) {
  std::vector<Goal> goals;
  for (int i = 0; i < n; ++i)
    goals.push_back(Goal{i + 1, Eigen::Vector3d(i % 2 == 0 ? 2.5 : 0.0, 0.0, 1.2), 0.0});
  return goals;
}

// The time of the first event of `kind` (-1: none).
double FirstEventTime(const FlightReport& r, const std::string& kind) {
  for (const auto& e : r.events)
    if (e.kind == kind) return e.time;
  return -1.0;
}

std::vector<std::string> PhaseSequence(const FlightReport& r) {
  std::vector<std::string> out;
  for (const auto& e : r.events)
    if (e.kind == "phase") out.push_back(e.message.substr(0, e.message.find(':')));
  return out;
}

TEST(FlightOptions, SubcellsNarrowOnlyNeedsTheSubcellMasks) {
  FlightOptions o;
  EXPECT_EQ(o.Check(), "");
  o.subcells_narrow_only = true;
  EXPECT_EQ(o.Check(), "subcells_narrow_only needs occupancy.free_subcells");
  o.occupancy.free_subcells = true;
  EXPECT_EQ(o.Check(), "");
}

// The report's goal views on a hand-built world whose only landmarks are five
// marks on the wall x = 2.99 (tests/online/data/marks_world.yaml), at (y, z)
// = (0, 1.2), (-1, 1.2), (1, 1.5), (-2.3, 1.2), (0, 2.8). The AR.Drone camera (640 x 360, f = 560 px:
// half-angles atan(320/560) across, atan(180/560) up) sits 0.2 m ahead of
// the body: from the body at (0, 0, 1.2) facing +x it sees |y| < 1.59,
// |z - 1.2| < 0.90 at 2.79 m, three marks; facing -x, none; from (-3, 0,
// 1.2), at 5.79 m, |y| < 3.31 and |z - 1.2| < 1.86, all five. The flight
// itself cannot initialise there (three marks); the report still counts.
TEST(FlightLoop, ReportCountsTheWorldsLandmarksInEachGoalsView) {
  const sim::World world =
      sim::LoadWorld(std::string(AMLOC_SOURCE_DIR) + "/tests/online/data/marks_world.yaml");
  const std::vector<Goal> goals = {Goal{1, Eigen::Vector3d(0, 0, 1.2), 0.0},
                                   Goal{2, Eigen::Vector3d(0, 0, 1.2), M_PI},
                                   Goal{3, Eigen::Vector3d(-3, 0, 1.2), 0.0}};
  SimDroneLink link(world, DefaultSimLinkOptions(1, true, false));
  FlightOptions o = Options(world, 3);
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run(goals);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.goal_view_landmarks, (std::vector<int64_t>{3, 0, 5}));
  EXPECT_EQ(nlohmann::json::parse(FlightReportJson(r))["goal_view_landmarks"],
            nlohmann::json::array({3, 0, 5}));
  // Without the world (a real link), none.
  SimDroneLink blind(world, DefaultSimLinkOptions(1, true, false));
  FlightLoop without(&blind, o);
  EXPECT_TRUE(without.Run(goals).goal_view_landmarks.empty());
}

TEST(FlightLoop, StartUpReachesANearGoalAndLands) {
  const sim::World world = sim::LoadWorld("stairs");
  SimDroneLink link(world, DefaultSimLinkOptions(1, true, false));
  testing::TempDir dir;
  FlightOptions o = Options(world, 120);
  o.output_dir = dir.path();
  // Without the exploration memory this seed's flight (with the bias
  // estimate of session 9) goes back and forth between a goal-striving
  // target 0.75 m short of the goal and an exploration target that sees
  // nothing new, for the whole 120 s (docs/planning.md, "Flight extensions").
  o.exploration_memory = true;
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run(NearGoal());
  EXPECT_TRUE(r.success) << r.end_reason;
  EXPECT_EQ(r.goals_reached, 1u);
  EXPECT_TRUE(r.initialised);
  EXPECT_TRUE(r.landed);
  EXPECT_EQ(r.collisions, 0u);
  const std::vector<std::string> expected = {"settle", "init", "fly", "land"};
  EXPECT_EQ(PhaseSequence(r), expected);
  // The vehicle really is at the goal (truth of the last tick before landing).
  const auto it = std::find_if(loop.ticks().begin(), loop.ticks().end(),
                               [](const TickRecord& t) { return t.phase == "land"; });
  ASSERT_NE(it, loop.ticks().end());
  EXPECT_LT((it->true_position - NearGoal()[0].position).norm(), 0.4);
  // The report's true distance at the moment the goal was reached: the
  // truth of that tick.
  ASSERT_EQ(r.goal_true_errors_m.size(), 1u);
  ASSERT_EQ(r.goal_true_yaw_errors_rad.size(), 1u);
  double reached_at = -1.0;
  for (const auto& e : r.events)
    if (e.kind == "goal" && e.message.find("reached") != std::string::npos) reached_at = e.time;
  const auto at = std::find_if(loop.ticks().begin(), loop.ticks().end(),
                               [&](const TickRecord& t) { return std::abs(t.time - reached_at) < 1e-9; });
  ASSERT_NE(at, loop.ticks().end());
  EXPECT_NEAR(r.goal_true_errors_m[0], (at->true_position - NearGoal()[0].position).norm(), 1e-9);
  EXPECT_LT(r.goal_true_errors_m[0], 0.4);
  EXPECT_LT(r.goal_true_yaw_errors_rad[0], 0.3);
  // The initialisation manoeuvre is sideways (left, +y at yaw 0).
  const auto init = std::find_if(loop.ticks().begin(), loop.ticks().end(),
                                 [](const TickRecord& t) { return t.phase == "fly"; });
  ASSERT_NE(init, loop.ticks().end());
  EXPECT_GT(init->true_position.y() - world.start_position.y(), 0.3);
  EXPECT_LT(std::abs(init->true_position.x() - world.start_position.x()), 0.05);
  // Outputs.
  for (const char* f : {"report.json", "ticks.csv", "plans.csv", "map.amap", "octomap.bt",
                        "keyframes.csv", "map_points.csv", "scene.json"})
    EXPECT_TRUE(std::ifstream(dir.File(f)).good()) << f;
  const std::string report = testing::ReadFile(dir.File("report.json"));
  for (const char* k : {"\"success\"", "\"goals_reached\"", "\"collisions\"",
                        "\"localization_losses\"", "\"exploration_entries\"", "\"duration_s\"",
                        "\"map_wall_rms_m\""})
    EXPECT_NE(report.find(k), std::string::npos) << k;
  ASSERT_TRUE(r.map_wall_rms_m.has_value());
  EXPECT_LT(*r.map_wall_rms_m, 0.15);
  ASSERT_TRUE(r.position_rmse_m.has_value());
  EXPECT_LT(*r.position_rmse_m, 0.15);
}

// A covered lens when the initialisation manoeuvre begins (frames without
// features until 1.6 s; the manoeuvre starts at 1.1 s): a frame with fewer
// features than the initialisation must triangulate is not taken as the
// first keyframe, the loop waits for one that has them, and the map
// initialises (in session 9's batch random seed 55's first keyframe was an
// occluded frame and seed 23's had 14 features: no later frame could
// triangulate 15 points against them).
TEST(FlightLoop, CoveredLensAtTheStartDelaysTheFirstKeyframe) {
  const sim::World world = sim::LoadWorld("stairs");
  ScriptedLink link(world, 1);
  link.blank_from = 0.0;
  link.blank_to = 1.6;
  FlightOptions o = Options(world, 12);
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run(NearGoal());
  EXPECT_TRUE(r.initialised) << r.end_reason;
  const double waited = FirstEventTime(r, "init");
  ASSERT_GE(waited, 0.0);
  std::string first_init;
  double first_keyframe_time = -1.0;
  for (const auto& e : r.events)
    if (e.kind == "init") {
      if (first_init.empty()) first_init = e.message;
      if (e.message.rfind("first keyframe", 0) == 0 && first_keyframe_time < 0)
        first_keyframe_time = e.time;
    }
  EXPECT_NE(first_init.find("0 features: waiting"), std::string::npos) << first_init;
  EXPECT_GE(first_keyframe_time, 1.6);
  EXPECT_LT(first_keyframe_time, 2.0);
}

TEST(FlightLoop, ASeedReproducesTheFlight) {
  const sim::World world = sim::LoadWorld("stairs");
  std::string csv[2];
  for (int k = 0; k < 2; ++k) {
    SimDroneLink link(world, DefaultSimLinkOptions(7, true, false));
    testing::TempDir dir;
    FlightOptions o = Options(world, 20);
    o.output_dir = dir.path();
    FlightLoop loop(&link, o, &world);
    loop.Run(NearGoal());
    csv[k] = testing::ReadFile(dir.File("ticks.csv"));
  }
  EXPECT_GT(csv[0].size(), 1000u);
  EXPECT_EQ(csv[0], csv[1]);
  // Another seed flies differently (sensor noise).
  SimDroneLink link(world, DefaultSimLinkOptions(8, true, false));
  testing::TempDir dir;
  FlightOptions o = Options(world, 20);
  o.output_dir = dir.path();
  FlightLoop loop(&link, o, &world);
  loop.Run(NearGoal());
  EXPECT_NE(testing::ReadFile(dir.File("ticks.csv")), csv[0]);
}

TEST(FlightLoop, FixSigmaFromTheTrackerAddsItsCovarianceToTheFloor) {
  // Without the option every fix has the state's sigma (0.02 m good, 0.1 m
  // poor); with it, sqrt(floor^2 + lambda_max) of the tracker's image-only
  // covariance: above the floor, by millimetres (tens to hundreds of points
  // at 1 px).
  const sim::World world = sim::LoadWorld("stairs");
  std::vector<double> sigmas[2];
  for (int k = 0; k < 2; ++k) {
    SimDroneLink link(world, DefaultSimLinkOptions(7, true, false));
    FlightOptions o = Options(world, 20);
    o.fix_sigma_from_tracker = k == 1;
    FlightLoop loop(&link, o, &world);
    loop.Run(NearGoal());
    for (const auto& t : loop.ticks())
      if (std::isfinite(t.fix_sigma)) sigmas[k].push_back(t.fix_sigma);
  }
  ASSERT_GT(sigmas[0].size(), 50u);
  ASSERT_GT(sigmas[1].size(), 50u);
  for (double s : sigmas[0]) EXPECT_TRUE(s == 0.02 || s == 0.1) << s;
  // The tracker's part, sqrt(s^2 - floor^2): measured 1.4-2.3 mm here.
  int tracked = 0;
  for (double s : sigmas[1]) {
    const double floor = s < 0.1 ? 0.02 : 0.1;
    const double own = std::sqrt(std::max(0.0, s * s - floor * floor));
    EXPECT_GT(own, 0.0005) << s;
    EXPECT_LT(own, 0.05) << s;
    if (floor == 0.02) ++tracked;
  }
  EXPECT_GT(tracked, static_cast<int>(sigmas[1].size()) / 2);
}

TEST(FlightLoop, ShortLinkSilenceHoldsThenResumes) {
  const sim::World world = sim::LoadWorld("stairs");
  ScriptedLink link(world, 2);
  link.blackout_from = 6.0;
  link.blackout_to = 9.0;
  FlightOptions o = Options(world, 120);
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run(NearGoal());
  EXPECT_EQ(r.link_silences, 1);
  EXPECT_NEAR(r.link_silence_s, 3.0, 0.7);
  int hold = 0;
  for (const auto& t : loop.ticks()) {
    if (t.time > 6.8 && t.time < 8.9) {
      EXPECT_EQ(t.link, "down");
      EXPECT_EQ(t.command.velocity.norm(), 0.0) << t.time;
      EXPECT_EQ(t.command.yaw_rate, 0.0);
      if (t.mode == "hold") ++hold;
    }
  }
  EXPECT_GT(hold, 10);
  EXPECT_TRUE(r.success) << r.end_reason;
}

TEST(FlightLoop, LongLinkSilenceLandsAndReportsIt) {
  const sim::World world = sim::LoadWorld("stairs");
  ScriptedLink link(world, 2);
  link.blackout_from = 6.0;
  link.blackout_to = 20.0;
  FlightOptions o = Options(world, 120);
  o.silence_land_s = 5.0;
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run(NearGoal());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.end_reason, "link silent too long");
  // Landing is refused while the link is down: the loop keeps asking, then
  // lands once the link is back (before another silence_land_s passed it
  // would have stopped the motors).
  bool land_phase = false;
  for (const auto& e : r.events) land_phase = land_phase || e.message.rfind("land: link silent", 0) == 0;
  EXPECT_TRUE(land_phase);
  const auto first_land = std::find_if(loop.ticks().begin(), loop.ticks().end(),
                                       [](const TickRecord& t) { return t.phase == "land"; });
  ASSERT_NE(first_land, loop.ticks().end());
  EXPECT_NEAR(first_land->time, 6.0 + 0.5 + 5.0, 0.5);
  EXPECT_EQ(link.emergency_stops, 1);  // the 2nd silence_land_s ran out at 16.5 s < 20 s
}

TEST(FlightLoop, LostTrackingStartsRecoveryAndRelocalises) {
  const sim::World world = sim::LoadWorld("stairs");
  ScriptedLink link(world, 4);
  link.blank_from = 8.0;
  link.blank_to = 11.0;
  FlightOptions o = Options(world, 120);
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run(NearGoal());
  EXPECT_GE(r.localization_losses, 1);
  EXPECT_GE(r.recoveries, 1);
  EXPECT_GE(r.recoveries_successful, 1);
  EXPECT_GE(r.relocalisations, 1);
  bool recover = false;
  for (const auto& t : loop.ticks()) {
    if (t.time > 8.5 && t.time < 10.9) {
      EXPECT_EQ(t.tracking, "lost") << t.time;
      recover = recover || t.mode == "recover" || t.mode == "recover_hold";
    }
  }
  EXPECT_TRUE(recover);
  const auto seq = PhaseSequence(r);
  EXPECT_NE(std::find(seq.begin(), seq.end(), "recover"), seq.end());
  EXPECT_TRUE(r.success) << r.end_reason;
}

// The lost window of the test above: the path toward the recovery keyframe
// is checked with the vehicle's ball (0.3 m + the 0.10 m margin) grown by
// 2 sigma of the dead-reckoned position at the path's end (fix_filter: at
// least 2 x 0.02 m, the fix's own sigma). Near the start, beyond the initial
// free cuboid, such a ball touches unknown cells: the vehicle stops and holds
// with zero velocity (it coasts a few centimetres on its position lag)
// instead of flying on dead reckoning. With recovery_sigma_factor 0 the ball
// is the plain one.
TEST(FlightLoop, RecoveryChecksItsPathWithTheGrownBallAndHolds) {
  const sim::World world = sim::LoadWorld("stairs");
  auto fly = [&](double factor, double* moved) {
    ScriptedLink link(world, 4);
    link.blank_from = 8.0;
    link.blank_to = 11.0;
    FlightOptions o = Options(world, 60);
    o.recovery_sigma_factor = factor;
    o.recovery_retreat = false;  // the hold itself (the retreat: the test below)
    FlightLoop loop(&link, o, &world);
    const FlightReport r = loop.Run(NearGoal());
    // The true path length while recovering.
    *moved = 0.0;
    const TickRecord* last = nullptr;
    for (const auto& t : loop.ticks()) {
      if (t.phase == "recover" && last) *moved += (t.true_position - last->true_position).norm();
      last = &t;
    }
    // The ball radius of the first "holding" event (-1: none).
    for (const auto& e : r.events) {
      const auto k = e.message.find("ball ");
      if (e.kind == "recovery" && k != std::string::npos &&
          e.message.find("holding with zero velocity") != std::string::npos)
        return std::stod(e.message.substr(k + 5));
    }
    return -1.0;
  };
  const FlightOptions defaults;
  const double ball = defaults.occupancy.vehicle_radius + defaults.collision_margin_m;
  ASSERT_NEAR(ball, 0.40, 1e-12);
  double moved_grown = 0.0, moved_plain = 0.0;
  const double ball_grown = fly(2.0, &moved_grown);
  const double ball_plain = fly(0.0, &moved_plain);
  // (The event prints the ball with 2 decimals.)
  EXPECT_GE(ball_grown, ball + 2 * 0.02 - 0.005);
  EXPECT_LT(moved_grown, 0.2);
  // The plain ball: either the path is free (no hold, -1) or the hold
  // names the vehicle's ball with the margin, 0.40 m.
  EXPECT_TRUE(ball_plain == -1.0 || std::abs(ball_plain - ball) < 0.005) << ball_plain;
}

// A flight on stairs (seed 4) toward the near goal whose camera sees nothing
// from 8 to 11 s (lost, holding without the retreat), with one scripted gust
// of 0.8 m/s across the frame from gust_start to gust_end, and the given
// lost-hold damping: the largest horizontal distance the vehicle moved from
// where the hold started, over the hold; *hold_start = that tick's time.
struct LostHold {
  double gust_start = 1e9, gust_end = 2e9;
  double damping = 0.0;
  double washout_s = FlightOptions().hold_damping_washout_s;
  bool from_zero = false;
  double sigmas = 0.0;
  // An accelerometer bias (body, m/s^2) the fix filter does not estimate.
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();
  double blank_to = 11.0;
};
double LostHoldDrift(const LostHold& h, double* hold_start) {
  const sim::World world = sim::LoadWorld("stairs");
  sim::FaultEvent gust;
  gust.kind = sim::FaultKind::kGust;
  gust.start = h.gust_start;
  gust.end = h.gust_end;
  gust.wind_peak = Eigen::Vector3d(0.0, 0.8, 0.0);
  ScriptedLink link(world, 4, {gust}, h.bias);
  link.blank_from = 8.0;
  link.blank_to = h.blank_to;
  FlightOptions o = Options(world, 30);
  o.recovery_retreat = false;
  o.hold_damping = h.damping;
  o.hold_damping_washout_s = h.washout_s;
  o.hold_damping_from_zero = h.from_zero;
  o.hold_damping_sigmas = h.sigmas;
  if (h.bias.squaredNorm() > 0) o.dead_reckoning_filter.estimate_accel_bias = false;
  FlightLoop loop(&link, o, &world);
  loop.Run(NearGoal());
  const TickRecord* first = nullptr;
  double worst = 0.0;
  for (const auto& t : loop.ticks()) {
    if (t.mode != "recover_hold") continue;
    if (!first) first = &t;
    worst = std::max(worst, (t.true_position - first->true_position).head<2>().norm());
  }
  *hold_start = first ? first->time : -1.0;
  return worst;
}

double LostHoldDrift(double gust_start, double gust_end, double damping, double washout_s,
                     bool from_zero, double* hold_start) {
  LostHold h;
  h.gust_start = gust_start;
  h.gust_end = gust_end;
  h.damping = damping;
  h.washout_s = washout_s;
  h.from_zero = from_zero;
  return LostHoldDrift(h, hold_start);
}

// The hold of the test above (no retreat) with a gust of 0.8 m/s across
// the stairs' frame while the vehicle holds, lost: the simulated vehicle's
// own hold lets the wind push it off (sim_link.h, up to w tau); the gust
// damping (opt-in, gain 1) cancels the dead-reckoned disturbance beyond its
// wash-out and keeps the vehicle nearer to where it stopped.
TEST(FlightLoop, LostHoldDampsAGust) {
  // The gust from 8.8 to 10.8 s, after the hold began; the default wash-out.
  const double washout = FlightOptions().hold_damping_washout_s;
  double start_damped = -1.0, start_free = -1.0;
  const double damped = LostHoldDrift(8.8, 10.8, 1.0, washout, false, &start_damped);
  const double free = LostHoldDrift(8.8, 10.8, 0.0, washout, false, &start_free);
  // Both held before the gust came (the same flight up to the loss).
  ASSERT_GE(start_damped, 8.0 - 1e-9);
  ASSERT_LT(start_damped, 8.8);
  EXPECT_NEAR(start_free, start_damped, 1e-9);
  EXPECT_GT(free, 0.2);
  EXPECT_LT(damped, 0.5 * free) << damped << " vs " << free;
}

// Gust damping in flight (FlightOptions::flight_damping): a gust of 0.8 m/s
// across the stairs' frame (+y) for 2 s while the vehicle flies toward the
// near goal. The simulated vehicle's own hold lets the wind push it off by
// up to w tau (sim_link.h) before the position loop answers; the damping
// cancels the dead-reckoned disturbance at once. The measure: the largest
// horizontal distance of the true position from the straight segment the
// loop flies (from where the vehicle was when the tick's target was set to
// that target), from the gust's start until 3 s after its end.
double FlightGustDeviation(double damping, FlightReport* report) {
  const sim::World world = sim::LoadWorld("stairs");
  sim::FaultEvent gust;
  gust.kind = sim::FaultKind::kGust;
  gust.start = 9.0;
  gust.end = 11.0;
  gust.wind_peak = Eigen::Vector3d(0.0, 0.8, 0.0);
  ScriptedLink link(world, 4, {gust});
  FlightOptions o = Options(world, 40);
  o.flight_damping = damping;
  FlightLoop loop(&link, o, &world);
  *report = loop.Run(NearGoal());
  double worst = 0.0;
  Eigen::Vector2d from = Eigen::Vector2d::Zero(), target(1e9, 1e9);
  for (const auto& t : loop.ticks()) {
    const Eigen::Vector2d p = t.true_position.head<2>();
    if ((t.target_position.head<2>() - target).norm() > 1e-9) {
      from = p;
      target = t.target_position.head<2>();
    }
    if (t.time < gust.start || t.time > gust.end + 3.0) continue;
    EXPECT_EQ(t.phase, "fly") << t.time;  // flying, not lost, all along
    const Eigen::Vector2d seg = target - from;
    const double a = seg.squaredNorm() > 0 ? std::clamp((p - from).dot(seg) / seg.squaredNorm(), 0.0, 1.0) : 0.0;
    worst = std::max(worst, (p - (from + a * seg)).norm());
  }
  return worst;
}

TEST(FlightLoop, FlightDampingKeepsTheVehicleOnItsPathInAGust) {
  FlightReport damped_report, free_report;
  const double damped = FlightGustDeviation(1.0, &damped_report);
  const double free = FlightGustDeviation(0.0, &free_report);
  // Measured: 0.024 m against 0.110 m.
  EXPECT_GT(free, 0.08);
  EXPECT_LT(damped, 0.5 * free) << damped << " vs " << free;
  EXPECT_EQ(damped_report.collisions, 0u);
  EXPECT_EQ(free_report.collisions, 0u);
}

// A gust already blowing when tracking is lost (from 7.5 s for 3 s; lost
// 8-11 s), with a wash-out of 2 s: the damping's default wash-out starts at
// the disturbance of the hold's first tick, so the gust's push at that time
// is taken for the dead reckoning's error and hardly cancelled (0.43 m
// against 0.44 m undamped); started at zero (hold_damping_from_zero) it is
// (0.25 m).
TEST(FlightLoop, LostHoldDampingFromZeroCancelsAGustAlreadyBlowing) {
  double start_zero = -1.0, start_default = -1.0, start_free = -1.0;
  const double zero = LostHoldDrift(7.5, 10.5, 1.0, 2.0, true, &start_zero);
  const double washed = LostHoldDrift(7.5, 10.5, 1.0, 2.0, false, &start_default);
  const double free = LostHoldDrift(7.5, 10.5, 0.0, 2.0, false, &start_free);
  // The hold started while the gust blew, the same in the three flights.
  ASSERT_GT(start_zero, 7.5);
  ASSERT_LT(start_zero, 10.5 - 1.0);
  EXPECT_NEAR(start_default, start_zero, 1e-9);
  EXPECT_NEAR(start_free, start_zero, 1e-9);
  EXPECT_GT(free, 0.3);
  EXPECT_GT(washed, 0.9 * free) << washed << " vs " << free;
  EXPECT_LT(zero, 0.7 * washed) << zero << " vs " << washed;
}

// hold_damping_sigmas: the damping's dead band grows with the dead
// reckoning's velocity uncertainty. An accelerometer bias of 0.06 m/s^2 the
// fix filter does not estimate (2 sigma of its fresh bias) and a lost hold
// of 10 s (8-18 s; the bias moved the loss to 9.5 s): the plain damping
// flies the dead reckoning's own velocity error (0.41 m with no wind,
// against 0.00 m undamped; with a gust of 0.8 m/s from 9 to 11 s, 0.58 m
// against 0.33 m undamped). With 2 sigmas it flies nothing in calm air and
// still damps the gust (0.25 m). Without the bias it damps the gust less
// than the plain damping (0.30 m against 0.22 m; 0.39 m undamped).
TEST(FlightLoop, LostHoldDampingWithinTheDeadReckoningsUncertainty) {
  LostHold h;
  h.damping = 1.0;
  h.washout_s = 2.0;
  h.from_zero = true;
  h.blank_to = 18.0;
  h.bias = Eigen::Vector3d(0.0, 0.06, 0.0);
  auto drift = [](LostHold c, double damping, double sigmas, bool gust) {
    c.damping = damping;
    c.sigmas = sigmas;
    if (gust) {
      c.gust_start = 9.0;
      c.gust_end = 11.0;
    }
    double start = -1.0;
    const double d = LostHoldDrift(c, &start);
    EXPECT_GE(start, 8.0 - 1e-9);
    EXPECT_LT(start, 11.0);
    return d;
  };
  const double calm_plain = drift(h, 1.0, 0.0, false);
  const double calm_gated = drift(h, 1.0, 2.0, false);
  EXPECT_GT(calm_plain, 0.3);
  EXPECT_LT(calm_gated, 0.05);
  const double gust_free = drift(h, 0.0, 0.0, true);
  const double gust_plain = drift(h, 1.0, 0.0, true);
  const double gust_gated = drift(h, 1.0, 2.0, true);
  EXPECT_GT(gust_plain, gust_free);
  EXPECT_LT(gust_gated, 0.85 * gust_free) << gust_gated << " vs " << gust_free;
  // Without the bias the gated damping still damps the gust.
  h.bias.setZero();
  const double nobias_free = drift(h, 0.0, 0.0, true);
  const double nobias_gated = drift(h, 1.0, 2.0, true);
  EXPECT_LT(nobias_gated, 0.85 * nobias_free) << nobias_gated << " vs " << nobias_free;
}

// The same lost window with the retreat (the default): no keyframe's path
// is free for the grown ball, so the vehicle flies back along the
// trajectory it was on, toward where that trajectory started (the last plan
// before the loss), checked with the 0.40 m ball it was planned with; it
// holds there (zero velocity) while still lost and flies on after the
// camera comes back. Without the retreat it holds where it lost tracking.
TEST(FlightLoop, RecoveryRetreatsAlongTheFlownTrajectory) {
  const sim::World world = sim::LoadWorld("stairs");
  struct Outcome {
    bool retreat_event = false;
    double ball = -1.0;
    double d_loss = 0.0, d_end = 0.0;  // true distances to the trajectory's start
    FlightReport report;
  };
  auto fly = [&](bool retreat) {
    ScriptedLink link(world, 4);
    link.blank_from = 7.4;
    link.blank_to = 10.4;
    FlightOptions o = Options(world, 120);
    o.recovery_retreat = retreat;
    FlightLoop loop(&link, o, &world);
    Outcome out;
    out.report = loop.Run(NearGoal());
    for (const auto& e : out.report.events) {
      const auto k = e.message.find("ball ", e.message.find("retreating"));
      if (e.kind == "recovery" && e.message.find("retreating") != std::string::npos &&
          k != std::string::npos) {
        out.retreat_event = true;
        out.ball = std::stod(e.message.substr(k + 5));
        break;
      }
    }
    // The last plan before the loss started the trajectory; the vehicle's
    // true position then, at the loss and at the end of the recovery.
    const double lost_at = FirstEventTime(out.report, "lost");
    EXPECT_GE(lost_at, 7.4);
    double plan_at = -1.0;
    for (const auto& p : loop.plans())
      if (p.time < lost_at) plan_at = p.time;
    EXPECT_GT(plan_at, 0.0);
    Eigen::Vector3d start = Eigen::Vector3d::Zero(), at_loss = start, at_end = start;
    for (const auto& t : loop.ticks()) {
      if (t.time <= plan_at + 1e-9) start = t.true_position;
      if (t.time <= lost_at + 1e-9) at_loss = t.true_position;
      if (t.time <= 10.3) at_end = t.true_position;
    }
    out.d_loss = (at_loss - start).norm();
    out.d_end = (at_end - start).norm();
    return out;
  };
  const Outcome with = fly(true);
  const Outcome without = fly(false);
  ASSERT_TRUE(with.retreat_event);
  EXPECT_NEAR(with.ball, 0.40, 0.005);
  EXPECT_GE(with.report.recovery_retreats, 1);
  EXPECT_GT(with.d_loss, 0.2);
  EXPECT_LT(with.d_end, with.d_loss - 0.15) << with.d_loss;
  EXPECT_EQ(with.report.collisions, 0u);
  EXPECT_TRUE(with.report.success) << with.report.end_reason;
  EXPECT_FALSE(without.retreat_event);
  EXPECT_EQ(without.report.recovery_retreats, 0);
  EXPECT_GT(without.d_end, without.d_loss - 0.05);
}

// The loss memory in the loop: the pose estimated when tracking was lost
// (here by a blank camera) is handed to every later planning cycle of the
// goal, so no goal-striving or exploration target comes within 0.3 m and
// 0.4 rad of it; without the memory the planner does send the vehicle back
// there.
TEST(FlightLoop, LossMemoryKeepsTheTargetsAwayFromWhereTrackingWasLost) {
  const sim::World world = sim::LoadWorld("stairs");
  // Returns the number of goal / explore targets planned after the loss
  // within the neighbourhood of the pose estimated at the loss.
  auto fly = [&](bool memory, int* after) {
    ScriptedLink link(world, 4);
    link.blank_from = 7.4;
    link.blank_to = 10.4;
    FlightOptions o = Options(world, 60);
    o.loss_memory = memory;
    FlightLoop loop(&link, o, &world);
    const FlightReport r = loop.Run(NearGoal());
    const double lost_at = FirstEventTime(r, "lost");
    EXPECT_GE(lost_at, 7.4);
    const TickRecord* at_loss = nullptr;
    for (const auto& t : loop.ticks())
      if (t.time <= lost_at + 1e-9 && t.has_estimate) at_loss = &t;
    EXPECT_NE(at_loss, nullptr);
    int near = 0;
    *after = 0;
    for (const auto& p : loop.plans()) {
      if (p.time <= lost_at || (p.mode != "goal" && p.mode != "explore") || !at_loss) continue;
      ++*after;
      if ((p.target_position - at_loss->est_position).norm() < 0.3 &&
          std::abs(sim::WrapAngle(p.target_yaw - at_loss->est_yaw)) < 0.4)
        ++near;
    }
    return near;
  };
  int after_without = 0, after_with = 0;
  ASSERT_GE(fly(false, &after_without), 1);
  EXPECT_EQ(fly(true, &after_with), 0);
  EXPECT_GE(after_with, 1);
}

// The naive planner flies straight to its goal, here 0.2 m in front of the
// frame's -x wall (x = -1.5 m), behind the vehicle, which faces +x and so
// never sees that space: without the brake (the naive baseline's default)
// it flies the body sphere (0.3 m) into the wall; with it (brake_naive) the
// command loses its component toward the unknown cells beyond the initial
// free cuboid, and the vehicle stops farther from the wall. (Not always
// short of it: the keyframe free balls carve the cells their ball touches,
// up to 0.17 m beyond it, and the braked vehicle creeps on keyframe by
// keyframe; since the IMU prior of session 6 it ends 4 cm inside the
// wall's 0.3 m, the free flight 16 cm.)
TEST(FlightLoop, BrakeStopsACommandIntoSpaceThatIsNotFree) {
  const sim::World world = sim::LoadWorld("stairs");
  auto fly = [&](bool brake, double* min_x) {
    SimDroneLink link(world, DefaultSimLinkOptions(1, true, false));
    FlightOptions o = Options(world, 40);
    o.planner = "naive";
    o.brake = brake;
    o.brake_naive = brake;
    FlightLoop loop(&link, o, &world);
    const FlightReport r = loop.Run({Goal{1, Eigen::Vector3d(-1.3, 0.0, 1.2), 0.0}});
    *min_x = 1e9;
    for (const auto& t : loop.ticks()) *min_x = std::min(*min_x, t.true_position.x());
    return r.collisions;
  };
  double x_brake = 0.0, x_free = 0.0;
  fly(true, &x_brake);
  EXPECT_GE(fly(false, &x_free), 1u);
  EXPECT_LT(x_free, -1.5 + 0.3);
  EXPECT_GT(x_brake, x_free + 0.1);
}

TEST(FlightLoop, LostForeverHoversThenLands) {
  const sim::World world = sim::LoadWorld("stairs");
  ScriptedLink link(world, 4);
  link.blank_from = 8.0;
  FlightOptions o = Options(world, 120);
  o.recovery_timeout_s = 3.0;
  o.lost_land_timeout_s = 6.0;
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run(NearGoal());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.end_reason, "localization lost");
  const auto seq = PhaseSequence(r);
  const std::vector<std::string> tail = {"recover", "hover", "land"};
  ASSERT_GE(seq.size(), 3u);
  EXPECT_EQ(std::vector<std::string>(seq.end() - 3, seq.end()), tail);
  EXPECT_TRUE(r.landed);
}

// Lost in a view that stays blank (the camera within 0.6 rad of the start's
// heading, from 8 s on): the hold keeps that yaw and lands after
// lost_land_timeout_s; the recovery turn turns in place to a yaw that sees
// the map, relocalises there, and the vehicle does not move while it turns.
TEST(FlightLoop, RecoveryTurnRelocalisesWhereTheHoldCannot) {
  const sim::World world = sim::LoadWorld("stairs");
  auto fly = [&](bool turn, std::vector<TickRecord>* ticks) {
    ScriptedLink link(world, 4);
    link.blank_sector_from = 8.0;
    link.blank_sector_yaw = world.start_yaw;
    link.blank_sector_half_width = 0.6;
    FlightOptions o = Options(world, 60);
    o.recovery_turn = turn;
    FlightLoop loop(&link, o, &world);
    const FlightReport r = loop.Run(NearGoal());
    if (ticks) *ticks = loop.ticks();
    return r;
  };
  const FlightReport hold = fly(false, nullptr);
  EXPECT_EQ(hold.end_reason, "localization lost");
  EXPECT_EQ(hold.recoveries_successful, 0);
  EXPECT_EQ(hold.recovery_turns, 0);
  std::vector<TickRecord> ticks;
  const FlightReport turn = fly(true, &ticks);
  EXPECT_NE(turn.end_reason, "localization lost");
  EXPECT_GE(turn.recovery_turns, 1);
  EXPECT_GE(turn.recoveries_successful, 1);
  // The first loss: lost from its first tick to the relocalisation; the
  // vehicle's true position over the turn.
  size_t i0 = 0;
  while (i0 < ticks.size() && ticks[i0].tracking != "lost") ++i0;
  ASSERT_LT(i0, ticks.size());
  size_t i1 = i0;
  while (i1 < ticks.size() && ticks[i1].tracking == "lost") ++i1;
  ASSERT_LT(i1, ticks.size()) << "never relocalised";
  double moved = 0.0;
  for (size_t i = i0; i < i1; ++i)
    moved = std::max(moved, (ticks[i].true_position - ticks[i0].true_position).norm());
  // The coast into the hold (the vehicle stops from flight speed) is all.
  EXPECT_LT(moved, 0.25);
  // The first turn waits recovery_turn_delay_s into the hold and comes
  // before the relocalisation (the sector stays blank: holding alone never
  // relocalises, above).
  double first_turn = -1.0;
  for (const auto& e : turn.events)
    if (e.kind == "recovery" && e.message.rfind("turning in place", 0) == 0) {
      first_turn = e.time;
      break;
    }
  ASSERT_GE(first_turn, 0.0);
  EXPECT_GE(first_turn, ticks[i0].time + FlightOptions().recovery_turn_delay_s - 0.15);
  EXPECT_LT(first_turn, ticks[i1].time);
}

TEST(FlightLoop, HooksPauseTakeOverAndStop) {
  const sim::World world = sim::LoadWorld("stairs");
  SimDroneLink link(world, DefaultSimLinkOptions(1, true, false));
  FlightOptions o = Options(world, 120);
  FlightLoop loop(&link, o, &world);
  VelocityCommand manual;
  manual.velocity = Eigen::Vector3d(0, 0, 0.1);
  loop.on_tick = [&](const TickRecord& t) {
    if (t.time >= 5.0 && t.time < 5.05) loop.SetPaused(true);
    if (t.time >= 6.0 && t.time < 6.05) loop.SetPaused(false);
    if (t.time >= 6.5 && t.time < 6.55) loop.TakeOver(manual);
    if (t.time >= 7.5 && t.time < 7.55) loop.ReleaseTakeOver();
    if (t.time >= 8.0 && t.time < 8.05) loop.RequestStop();
  };
  const FlightReport r = loop.Run({Goal{1, Eigen::Vector3d(7.5, 0, 2.7), 0.0}});
  EXPECT_EQ(r.end_reason, "stopped by the client");
  EXPECT_TRUE(r.landed);
  for (const auto& t : loop.ticks()) {
    if (t.time > 5.15 && t.time < 5.95) {
      EXPECT_EQ(t.mode, "paused");
      EXPECT_EQ(t.command.velocity.norm(), 0.0);
    }
    if (t.time > 6.65 && t.time < 7.45) {
      EXPECT_EQ(t.mode, "takeover");
      EXPECT_EQ(t.command.velocity.z(), 0.1);
    }
    if (t.time > 8.2) {
      EXPECT_TRUE(t.phase == "land" || t.phase == "done") << t.phase;
    }
  }
}

TEST(FlightLoop, NaivePlannerFliesStraightToTheGoal) {
  const sim::World world = sim::LoadWorld("stairs");
  SimDroneLink link(world, DefaultSimLinkOptions(1, true, false));
  FlightOptions o = Options(world, 60);
  o.planner = "naive";
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run(NearGoal());
  EXPECT_TRUE(r.success) << r.end_reason;
  EXPECT_EQ(r.exploration_entries, 0);
  for (const auto& p : loop.plans()) EXPECT_EQ(p.mode, "goal");
}

// A `random` world flown as `amloc fly --world random --seed N --faults
// all-on --slam features` does, toward the goal experiments/flight/goals.py
// picks for it (its position given here, at 1.2 m; the yaw looks from the
// start to it), for `duration` s; returns the collisions.
uint64_t RandomWorldCollisions(uint64_t seed, double goal_x, double goal_y, double duration,
                               const std::function<void(FlightOptions*)>& change) {
  const sim::World world = sim::LoadWorld("random", seed);
  const Eigen::Vector3d p(goal_x, goal_y, 1.2);
  const Goal goal{1, p,
                  std::atan2(p.y() - world.start_position.y(), p.x() - world.start_position.x())};
  SimLinkOptions so = DefaultSimLinkOptions(seed, true, false);
  so.drone.faults = sim::FaultOptions::AllOn(so.drone.faults.seed);
  so.drone.faults.horizon_s = duration + 300.0;
  SimDroneLink link(world, so);
  FlightOptions o = Options(world, duration);
  o.camera_offset = so.drone.vehicle.camera_offset;
  o.localizer.features.seed = seed;
  change(&o);
  FlightLoop loop(&link, o, &world);
  return loop.Run({goal}).collisions;
}

// Video latency alone (80 ms + U[0, 40 ms], the all-on preset's) in random
// world 60, flown toward its goals.py goal: without the IMU prior in the
// feature SLAM's pose refinement, the refined yaw drifted 1-2 degrees while
// the vehicle flew sideways, its estimate stayed within 0.1 m of the start
// while it flew 2 m, and the points triangulated from that keyframe chain
// kept it there (session 6: position error 1.9 m at 7.5 s, then a contact).
// With the prior the estimate follows.
TEST(FlightLoop, VideoLatencyDoesNotFreezeTheFeatureSlamEstimate) {
  auto max_error = [](bool motion_prior) {
    const sim::World world = sim::LoadWorld("random", 60);
    const Eigen::Vector3d p(-2.25, -3.25, 1.2);
    const Goal goal{1, p, std::atan2(p.y() - world.start_position.y(),
                                     p.x() - world.start_position.x())};
    SimLinkOptions so = DefaultSimLinkOptions(60, true, false);
    so.onboard_hold = false;  // the link and loop of session 5, where it was found
    so.drone.faults.latency_s = 0.08;
    so.drone.faults.latency_jitter_s = 0.04;
    SimDroneLink link(world, so);
    FlightOptions o = Options(world, 12.0);
    o.camera_offset = so.drone.vehicle.camera_offset;
    o.localizer.features.seed = 60;
    o.localizer.features.motion_prior = motion_prior;
    // The dead reckoning of session 5 too: with the bias estimate (session
    // 9) the estimate without the prior stays within 0.17 m here.
    o.dead_reckoning_filter.estimate_accel_bias = false;
    o.avoidance_trigger_margin_m = o.collision_margin_m;
    o.planner_options.min_quality = 0.2;
    o.planner_options.improvement_quality = 0.25;
    o.planner_options.exploration_keyframe_distance = o.localizer.features.keyframe_distance_m;
    o.planner_options.exploration_keyframe_angle =
        o.localizer.features.keyframe_angle_deg * M_PI / 180.0;
    FlightLoop loop(&link, o, &world);
    loop.Run({goal});
    double worst = 0.0;
    for (const auto& t : loop.ticks())
      if (t.phase == "fly" && t.has_truth && t.has_estimate)
        worst = std::max(worst, (t.est_position - t.true_position).norm());
    return worst;
  };
  EXPECT_LT(max_error(true), 0.25);
  // The scenario still shows the failure without the prior (else this test
  // would no longer test anything).
  EXPECT_GT(max_error(false), 0.5);
}

// Seed 93: with the collision ball on the camera, the vehicle's back (its
// body origin is 0.2 m behind the camera) touched an obstacle's top and
// side 5 times in 300 s (session 4). With the body ball: none. (The
// camera-ball variant of this flight no longer touches since the fixes are
// fused by FixFilter, session 5: the flight takes another path, so only
// the body-ball flight is checked.)
// With the paper's goal-striving tie-break (higher Q), as in session 4.
TEST(FlightLoop, CollisionChecksOnTheBodyBallKeepItOffTheWalls) {
  EXPECT_EQ(RandomWorldCollisions(93, 2.25, -3.25, 300,
                                  [](FlightOptions* o) {
                                    o->planner_options.goal_yaw_tiebreak = false;
                                    o->exploration_memory = false;
                                  }),
            0u);
  // And with the loop's defaults (goal-yaw tie-break, exploration memory).
  EXPECT_EQ(RandomWorldCollisions(93, 2.25, -3.25, 300, [](FlightOptions*) {}), 0u);
}

// A steady side wind of 0.3 m/s, which the simulated link's velocity hold
// does not reject: with the P term alone (1/s) the (estimated) vehicle
// hovers 0.3 m downwind of every reference it holds; the integral term
// brings it back to its dead band (0.1 m) plus a little P. (The estimate
// itself is off by the drift during the uncontrolled settle and
// initialisation, so the estimate, the controller's input, is compared.)
// The flight's collision ball is the vehicle radius plus the margin; the
// ball carved free at a keyframe (where the vehicle was) must be at least as
// large, or a keyframe pose outside the initial free cuboid is unsafe by its
// own unknown shell: collision avoidance then finds no target and the
// vehicle hovers for good (the ORB `lab` flights, session 5).
TEST(FlightLoop, AKeyframePoseIsSafeUnderTheFlightsCollisionBall) {
  FlightOptions fo;
  ASSERT_GT(fo.collision_margin_m, 0.0);
  const OccupancyOptions oo = FlightOccupancyOptions(fo);
  EXPECT_DOUBLE_EQ(oo.vehicle_radius, fo.occupancy.vehicle_radius + fo.collision_margin_m);
  Map map;
  map.AddCamera(Camera::Pinhole(1, 640, 360, 560, 560, 320, 180));
  Keyframe kf;
  kf.id = 1;
  kf.camera_id = 1;
  // Body at (2, 3, 1.2), yaw 0.7; camera 0.2 m ahead of it (camera_offset).
  const Eigen::Vector3d body(2.0, 3.0, 1.2);
  const double yaw = 0.7;
  const Rigid3d world_from_cam =
      sim::WorldFromBody(body, yaw) * sim::ForwardCamFromBody(fo.camera_offset).Inverse();
  kf.cam_from_world = world_from_cam.Inverse();
  map.AddKeyframe(kf);
  OccupancyOptions no_cuboid = oo;
  no_cuboid.initial_free_space = false;
  const OccupancyMap occ = OccupancyMap::FromMap(map, no_cuboid);
  const double c = occ.CollisionProbability(body);
  EXPECT_LE(c, fo.planner_options.avoidance_collision);  // a valid avoidance target
  EXPECT_LE(c, 0.12);
  // The ball of the vehicle radius alone (the default before) leaves the
  // margin's shell unknown.
  no_cuboid.keyframe_free_radius = fo.occupancy.vehicle_radius;
  EXPECT_EQ(OccupancyMap::FromMap(map, no_cuboid).CollisionProbability(body), 0.5);
}

TEST(FlightLoop, IntegralTermHoldsTheReferenceInASteadyWind) {
  const sim::World world = sim::LoadWorld("stairs");
  auto fly = [&](double ki) {
    SimLinkOptions so = DefaultSimLinkOptions(1, true, false);
    so.onboard_hold = false;  // a link whose velocity hold does not reject wind
    so.drone.vehicle.mean_wind = Eigen::Vector3d(0.0, -0.3, 0.0);
    SimDroneLink link(world, so);
    FlightOptions o = Options(world, 120);
    o.ki = ki;
    FlightLoop loop(&link, o, &world);
    const FlightReport r = loop.Run(NearGoal());
    // Mean horizontal distance of the estimated body to the reference target
    // over the flight ticks whose target has been held for 3 s.
    double sum = 0.0;
    int n = 0;
    double held_since = -1.0;
    Eigen::Vector3d last = Eigen::Vector3d::Constant(1e9);
    for (const auto& t : loop.ticks()) {
      if (t.phase != "fly") continue;
      if ((t.target_position - last).norm() > 1e-9) {
        last = t.target_position;
        held_since = t.time;
      }
      if (t.time - held_since < 3.0) continue;
      sum += (t.est_position - t.target_position).head<2>().norm();
      ++n;
    }
    return std::make_pair(r, n > 0 ? sum / n : -1.0);
  };
  const auto [p_only, p_offset] = fly(0.0);
  EXPECT_GT(p_offset, 0.25);
  const auto [pi, pi_offset] = fly(0.5);
  EXPECT_GE(pi_offset, 0.0);
  EXPECT_LT(pi_offset, 0.15);
  EXPECT_EQ(pi.collisions, 0u);
}

TEST(FlightLoop, GoalsFromBodyPoses) {
  PoseRecord p;
  p.id = 4;
  p.world_from_cam = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
                             Eigen::Vector3d(1, 2, 3));
  const auto g = GoalsFromPoses({p});
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].id, 4);
  EXPECT_NEAR(g[0].yaw, M_PI / 2, 1e-12);
  EXPECT_EQ(g[0].position, Eigen::Vector3d(1, 2, 3));
}

TEST(FlightLoop, MapWallRmsOfAPerfectMapIsZero) {
  const sim::World world = sim::LoadWorld("lab");
  Map m;
  m.AddCamera(Camera::Pinhole(1, 640, 360, 560, 560, 320, 180));
  std::map<keyframe_t, Eigen::Vector3d> truth;
  for (keyframe_t k = 1; k <= 3; ++k) {
    Keyframe kf;
    kf.id = k;
    kf.camera_id = 1;
    const Eigen::Vector3d c = k == 1 ? Eigen::Vector3d(0.5, 0.0, 1.2)
                              : k == 2 ? Eigen::Vector3d(1.0, 1.0, 1.2)
                                       : Eigen::Vector3d(0.0, 1.0, 1.5);
    kf.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), -c);
    m.AddKeyframe(kf);
    truth[k] = c;
  }
  Point3D on_wall;
  on_wall.xyz = Eigen::Vector3d(4.0, -1.0, 1.0);  // the +x wall of the lab
  m.AddPoint(on_wall);
  EXPECT_NEAR(*MapWallRms(m, truth, world), 0.0, 1e-9);
  // A point 0.3 m in front of the wall, the map shifted by 1 m: the
  // alignment removes the shift, not the offset.
  Map shifted = m;
  for (auto& [id, kf] : shifted.mutable_keyframes())
    kf.cam_from_world.translation -= Eigen::Vector3d(1, 0, 0);
  for (auto& [id, p] : shifted.mutable_points()) p.xyz = Eigen::Vector3d(4.7, -1.0, 1.0);
  EXPECT_NEAR(*MapWallRms(shifted, truth, world), 0.3, 1e-6);
  EXPECT_FALSE(MapWallRms(m, {{1, truth[1]}}, world).has_value());
  // Without alignment the shifted map's point is where it is (0.7 m out).
  EXPECT_NEAR(*MapWallRms(shifted, truth, world, false), 0.7, 1e-6);
  // Collinear keyframes: no alignment.
  std::map<keyframe_t, Eigen::Vector3d> line;
  for (keyframe_t k = 1; k <= 3; ++k) line[k] = Eigen::Vector3d(0.5 * k, 0, 1.2);
  EXPECT_FALSE(MapWallRms(m, line, world).has_value());
  EXPECT_FALSE(MapWallDistances(m, line, world).has_value());

  // The robust summary: points 0, 0.1 and 0.2 m in front of the +x wall and
  // one 100 m beyond it. RMS sqrt((0.01 + 0.04 + 10^4) / 4), median 0.15 m
  // (the mean of the middle two), one of four beyond 0.5 m.
  Map far = m;
  for (const double x : {3.9, 3.8, 104.0}) {
    Point3D p;
    p.xyz = Eigen::Vector3d(x, -1.0, 1.0);
    far.AddPoint(p);
  }
  const auto w = MapWallDistances(far, truth, world);
  ASSERT_TRUE(w.has_value());
  EXPECT_NEAR(w->rms, std::sqrt((0.01 + 0.04 + 1e4) / 4), 1e-6);
  EXPECT_NEAR(w->median, 0.15, 1e-6);
  EXPECT_NEAR(w->far_share, 0.25, 1e-12);
  EXPECT_NEAR(*MapWallRms(far, truth, world), w->rms, 1e-12);
}

TEST(FlightLoop, DemoFlightReachesItsGoals) {
  testing::TempDir dir;
  const FlightReport r = RunDemoFlight(dir.File("demo"));
  EXPECT_TRUE(r.success) << r.end_reason;
  EXPECT_EQ(r.goals_reached, 2u);
  EXPECT_EQ(r.collisions, 0u);
  EXPECT_LE(r.duration_s, DemoFlightOptions(sim::LoadWorld("stairs")).max_duration_s + 5.0);
  EXPECT_TRUE(std::ifstream(dir.File("demo/report.json")).good());
}

// The demo flight's second goal lies past a passage of the stairs frame
// that the 0.40 m ball (the 0.10 m margin) does not fit through on seed 2:
// without the narrow-margin cycle the vehicle hovers in a dead end (72 s of
// the 150); with it (the default, 0.05 m) that cycle plans with the 0.35 m
// ball and the flight reaches both goals. (Seed 1 showed it until session
// 11; since the OctoMap also has the rays of points triangulated after their
// older keyframe, seed 1's wide ball gets through.)
TEST(FlightLoop, NarrowMarginCycleFliesWhereTheWideBallHovers) {
  const sim::World world = sim::LoadWorld("stairs");
  auto fly = [&](double narrow) {
    SimDroneLink link(world, DefaultSimLinkOptions(2, true, false));
    FlightOptions o = DemoFlightOptions(world, 2);
    o.narrow_collision_margin_m = narrow;
    // The demo flight of session 7, where the dead end was found: without
    // the bias estimate and the exploration memory (session 9), 150 s.
    o.dead_reckoning_filter.estimate_accel_bias = false;
    o.exploration_memory = false;
    o.max_duration_s = 150.0;
    FlightLoop loop(&link, o, &world);
    return loop.Run(BuiltinGoals(world));
  };
  const FlightReport wide = fly(-1.0);
  EXPECT_FALSE(wide.success);
  EXPECT_EQ(wide.narrow_margin_plans, 0);
  EXPECT_GT(wide.mode_time_s.at("hover"), 30.0);
  const FlightReport both = fly(FlightOptions().narrow_collision_margin_m);
  EXPECT_TRUE(both.success) << both.end_reason;
  EXPECT_GE(both.narrow_margin_plans, 1);
  EXPECT_EQ(both.collisions, 0u);
}

// With the sub-cell test in the narrow cycle only, the masks change nothing
// else: a flight without a narrow cycle (the stairs dead end of the test
// above with the narrow cycle off) is the same tick for tick.
TEST(FlightLoop, SubcellsNarrowOnlyLeavesTheOtherCyclesAlone) {
  const sim::World world = sim::LoadWorld("stairs");
  auto fly = [&](bool subcells, const std::string& dir) {
    SimDroneLink link(world, DefaultSimLinkOptions(2, true, false));
    FlightOptions o = DemoFlightOptions(world, 2);
    o.narrow_collision_margin_m = -1.0;
    o.dead_reckoning_filter.estimate_accel_bias = false;
    o.exploration_memory = false;
    o.max_duration_s = 60.0;
    o.occupancy.free_subcells = subcells;
    o.subcells_narrow_only = subcells;
    o.output_dir = dir;
    FlightLoop loop(&link, o, &world);
    return loop.Run(BuiltinGoals(world));
  };
  testing::TempDir a, b;
  const FlightReport plain = fly(false, a.path());
  const FlightReport masked = fly(true, b.path());
  EXPECT_EQ(plain.narrow_margin_plans, 0);
  EXPECT_GT(plain.planner_cycles, 5);
  const std::string ticks = testing::ReadFile(a.File("ticks.csv"));
  EXPECT_GT(ticks.size(), 10000u);
  EXPECT_EQ(testing::ReadFile(b.File("ticks.csv")), ticks);
  EXPECT_EQ(masked.planner_cycles, plain.planner_cycles);
}

// An accelerometer bias of 0.05 m/s^2 along the body's +y (the
// initialisation flies left, +y) makes the dead-reckoned baseline, and with
// it the map, too large. With scale_estimation the IMU's estimate corrects
// the map during the flight: the scale the correction applied matches the
// one the truth shows before it (est - c0 against true - c0), and after it
// the estimate is metric again; without the option the error stays. Goals
// 2.5 m ahead of the start and back in lab_rich (the error of a scale is
// its distance from the start). Measured: lambda 1.05 before the
// correction at 63 s, 0.968 applied; the largest position error of the last
// 30 s 0.05 m against 0.13 m without.
struct ScaleFlight {
  FlightReport report;
  double lambda_before = 0.0;     // from the truth, the ticks before the correction
  double max_error_after = 0.0;   // the last 30 s
};
ScaleFlight FlyWithBiasedImu(bool scale_estimation) {
  const sim::World world = sim::LoadWorld("lab_rich");
  SimLinkOptions lo = DefaultSimLinkOptions(2, true, false);
  lo.drone.imu.initial_accel_bias = Eigen::Vector3d(0.0, 0.05, 0.0);
  SimDroneLink link(world, lo);
  FlightOptions o = Options(world, 150);
  o.scale_estimation = scale_estimation;
  o.exploration_memory = true;
  FlightLoop loop(&link, o, &world);
  ScaleFlight f;
  f.report = loop.Run(BackAndForth(6));
  const double t_corr = FirstEventTime(f.report, "scale");
  const Eigen::Vector3d c0 = world.start_position + Eigen::Vector3d(0.2, 0.0, 0.0);  // camera
  double num = 0.0, den = 0.0;
  for (const TickRecord& t : loop.ticks()) {
    if (!t.has_estimate || t.phase != "fly") continue;
    if (t_corr < 0 || t.time < t_corr) {
      num += (t.est_position - c0).dot(t.true_position - c0);
      den += (t.true_position - c0).squaredNorm();
    }
    if (t.time > loop.ticks().back().time - 30.0)
      f.max_error_after = std::max(f.max_error_after, (t.est_position - t.true_position).norm());
  }
  f.lambda_before = den > 0 ? num / den : 0.0;
  return f;
}

TEST(FlightLoop, ScaleEstimationCorrectsAMapTheInitialisationScaledWrong) {
  const ScaleFlight off = FlyWithBiasedImu(false);
  const ScaleFlight on = FlyWithBiasedImu(true);
  // The bias made the map larger than the world.
  EXPECT_GT(off.lambda_before, 1.04);
  EXPECT_EQ(off.report.scale_corrections, 0);
  EXPECT_FALSE(off.report.scale_lambda.has_value());
  ASSERT_GE(on.report.scale_corrections, 1);
  EXPECT_GT(on.lambda_before, 1.04);
  // The correction took out what the truth shows, to 2 %.
  EXPECT_NEAR(on.report.scale_applied * on.lambda_before, 1.0, 0.02)
      << on.report.scale_applied << " x " << on.lambda_before;
  ASSERT_TRUE(on.report.scale_lambda.has_value());
  EXPECT_NEAR(*on.report.scale_lambda, 1.0, 0.02);
  EXPECT_GT(on.report.scale_windows, 30);
  EXPECT_EQ(on.report.collisions, 0u);
  EXPECT_LT(on.max_error_after, 0.6 * off.max_error_after)
      << on.max_error_after << " vs " << off.max_error_after;
}

// A gust in the settle (0.3 m/s to the left at its peak, 0.2-2.2 s) moves
// the vehicle when the first keyframe is taken, while the initialisation
// assumes rest. The rest test integrates the IMU from the loop's start,
// rejects the rest and starts the dead reckoning with that velocity, so the
// map is metric; without it the baseline misses the motion before the first
// keyframe and the map is too small (random seed 234 of the committed batch
// came out at 0.72 that way, and declared its goal reached 1.5 m from it).
// Goals 2.5 m ahead of the start and back in lab_rich; the scale is the
// least-squares fit of the estimate's displacement to the truth's from their
// means over the flight. Measured: 0.97 with the test (0.161 m/s found, the
// truth's about 0.18; the rest is the accelerometer's noise over 1.2 s), 0.63
// without.
struct GustFlight {
  FlightReport report;
  double lambda = 0.0;
};
GustFlight FlyWithAGustInTheSettle(double start_rest_sigmas) {
  const sim::World world = sim::LoadWorld("lab_rich");
  SimLinkOptions lo = DefaultSimLinkOptions(2, true, false);
  sim::FaultEvent gust;
  gust.kind = sim::FaultKind::kGust;
  gust.start = 0.2;
  gust.end = 2.2;
  gust.wind_peak = Eigen::Vector3d(0.0, 0.3, 0.0);
  lo.drone.faults.scripted.push_back(gust);
  SimDroneLink link(world, lo);
  FlightOptions o = Options(world, 40.0);
  o.start_rest_sigmas = start_rest_sigmas;
  FlightLoop loop(&link, o, &world);
  GustFlight f;
  f.report = loop.Run(BackAndForth(4));
  std::vector<const TickRecord*> fly;
  Eigen::Vector3d mean_est = Eigen::Vector3d::Zero(), mean_true = Eigen::Vector3d::Zero();
  for (const TickRecord& t : loop.ticks())
    if (t.has_estimate && t.phase == "fly") {
      fly.push_back(&t);
      mean_est += t.est_position;
      mean_true += t.true_position;
    }
  if (fly.empty()) return f;
  mean_est /= static_cast<double>(fly.size());
  mean_true /= static_cast<double>(fly.size());
  double num = 0.0, den = 0.0;
  for (const TickRecord* t : fly) {
    num += (t->est_position - mean_est).dot(t->true_position - mean_true);
    den += (t->true_position - mean_true).squaredNorm();
  }
  f.lambda = den > 0 ? num / den : 0.0;
  return f;
}

TEST(FlightLoop, RestTestStartsTheDeadReckoningWithAGustsVelocity) {
  const GustFlight on = FlyWithAGustInTheSettle(FlightOptions().start_rest_sigmas);
  const GustFlight off = FlyWithAGustInTheSettle(0.0);
  // The gust blows along +y: the velocity the test found is mostly that.
  EXPECT_GT(on.report.init_start_velocity.y(), 0.1);
  EXPECT_LT(std::abs(on.report.init_start_velocity.x()), 0.05);
  EXPECT_GE(FirstEventTime(on.report, "init"), 0.0);
  bool moving_event = false;
  for (const auto& e : on.report.events)
    moving_event |= e.message.rfind("moving at the first keyframe", 0) == 0;
  EXPECT_TRUE(moving_event);
  EXPECT_EQ(off.report.init_start_velocity, Eigen::Vector3d::Zero());
  EXPECT_NEAR(on.lambda, 1.0, 0.05);
  EXPECT_LT(off.lambda, 0.85);
  EXPECT_EQ(on.report.collisions, 0u);
}

// The wind integral's anti-windup (FlightOptions::wind_antiwindup): a
// headwind gust of 1 m/s at its peak (3-6 s) against the straight flight of
// the naive planner to a goal 2.5 m ahead in lab_rich holds the vehicle
// back while the reference goes on, and the integral term winds up. When the
// gust has dropped the vehicle catches up and the wound-up term flies it
// past its target; with the anti-windup the term loses its component along
// the error as soon as the vehicle is past its reference. Measured: 0.26 m
// past the goal without, 0.07 m with (0.15 / 0.04 m at a peak of 0.8 m/s,
// 0.32 / 0.14 m at 1.2 m/s).
double OvershootAfterAHeadwind(bool antiwindup, double approach_gain = 0.0,
                               double flight_damping = 0.0) {
  const sim::World world = sim::LoadWorld("lab_rich");
  sim::FaultEvent gust;
  gust.kind = sim::FaultKind::kGust;
  gust.start = 3.0;
  gust.end = 6.0;
  gust.wind_peak = Eigen::Vector3d(-1.0, 0.0, 0.0);
  ScriptedLink link(world, 2, {gust});
  FlightOptions o = Options(world, 30.0);
  o.planner = "naive";
  o.wind_antiwindup = antiwindup;
  o.approach_gain = approach_gain;
  o.flight_damping = flight_damping;
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run({Goal{1, Eigen::Vector3d(2.5, 0.0, 1.2), 0.0}});
  EXPECT_TRUE(r.success) << r.end_reason;
  EXPECT_EQ(r.collisions, 0u);
  double over = -1e9;
  for (const auto& t : loop.ticks())
    if (t.phase == "fly") over = std::max(over, t.true_position.x() - 2.5);
  return over;
}

TEST(FlightLoop, WindAntiwindupBrakesAfterAGust) {
  const double plain = OvershootAfterAHeadwind(false);
  const double braked = OvershootAfterAHeadwind(true);
  EXPECT_GT(plain, 0.15);
  EXPECT_LT(braked, 0.5 * plain) << braked << " vs " << plain;
}

// The same flight with the gust damping in flight (flight_damping 1) and with
// the approach limit (approach_gain 1/s) as well: the damping keeps the gust
// from holding the vehicle back (the onboard hold point then leads it less,
// and the wind integral winds up less), the limit stops what is left of the
// wound-up command at the target. Measured: 0.262 m past the goal plainly,
// 0.110 m damped, 0.07 m short of it with both (the goal reached either
// way); the limit alone 0.237 m (the onboard hold point's lead, which no
// command limit removes).
TEST(FlightLoop, FlightDampingAndTheApproachLimitStopAtTheTargetAfterAGust) {
  const double plain = OvershootAfterAHeadwind(false);
  const double damped = OvershootAfterAHeadwind(false, 0.0, 1.0);
  const double both = OvershootAfterAHeadwind(false, 1.0, 1.0);
  EXPECT_LT(damped, 0.5 * plain) << damped << " vs " << plain;
  EXPECT_LT(both, 0.5 * damped) << both << " vs " << damped;
  EXPECT_LT(both, 0.0) << both;
}

// The IMU consistency monitor (imu_consistency_window_s, 1 s, 3 sigma): the
// video freezes for 4 s while the vehicle flies to a goal 2.5 m ahead in the
// lab, so the feature back end keeps tracking the frozen image "good" at the
// pose of its last frame. Without the monitor the estimate stands still
// while the vehicle flies on (measured: 0.76 m flown, 0.82 m off at worst);
// with it the freeze is found 0.6 s in, the dead reckoning goes on from the
// IMU and the frozen poses are refused (2): 0.24 m off at worst. Without a
// freeze the monitor changes nothing, tick for tick.
struct FreezeFlight {
  FlightReport report;
  double max_error = 0.0;  // estimate vs truth during the freeze (m)
  double moved = 0.0;      // the true distance flown during it (m)
};
FreezeFlight FlyThroughAFrozenVideo(double window) {
  const sim::World world = sim::LoadWorld("lab");
  ScriptedLink link(world, 3);
  link.freeze_from = 4.0;
  link.freeze_to = 8.0;
  FlightOptions o = Options(world, 40);
  o.imu_consistency_window_s = window;
  FlightLoop loop(&link, o, &world);
  FreezeFlight f;
  f.report = loop.Run(BackAndForth(1));
  Eigen::Vector3d first = Eigen::Vector3d::Zero(), last = Eigen::Vector3d::Zero();
  bool has_first = false;
  for (const TickRecord& t : loop.ticks()) {
    if (t.time < 4.0 || t.time >= 8.0 || !t.has_estimate) continue;
    if (!has_first) first = t.true_position;
    has_first = true;
    last = t.true_position;
    f.max_error = std::max(f.max_error, (t.est_position - t.true_position).norm());
  }
  f.moved = (last - first).norm();
  return f;
}

TEST(FlightLoop, ImuConsistencyFindsAFrozenVideo) {
  const FreezeFlight plain = FlyThroughAFrozenVideo(0.0);
  const FreezeFlight monitored = FlyThroughAFrozenVideo(1.0);
  EXPECT_GT(plain.moved, 0.5);
  EXPECT_EQ(plain.report.imu_inconsistencies, 0);
  EXPECT_GT(plain.max_error, 0.5 * plain.moved) << "the estimate stood still";
  EXPECT_GE(monitored.report.imu_inconsistencies, 1);
  const double found = FirstEventTime(monitored.report, "inconsistent");
  EXPECT_GT(found, 4.0);
  EXPECT_LT(found, 4.0 + 1.0 + 0.5);
  EXPECT_GT(monitored.report.imu_rejected_fixes, 0);
  EXPECT_LT(monitored.max_error, 0.5 * plain.max_error)
      << monitored.max_error << " vs " << plain.max_error;
  EXPECT_EQ(monitored.report.collisions, 0u);
  // Without a freeze the monitor finds nothing and changes nothing.
  const sim::World world = sim::LoadWorld("lab");
  std::string ticks[2];
  for (int k = 0; k < 2; ++k) {
    ScriptedLink link(world, 3);
    testing::TempDir dir;
    FlightOptions o = Options(world, 40);
    o.imu_consistency_window_s = k == 0 ? 0.0 : 1.0;
    o.output_dir = dir.path();
    FlightLoop loop(&link, o, &world);
    const FlightReport clean = loop.Run(BackAndForth(1));
    EXPECT_EQ(clean.imu_inconsistencies, 0);
    ticks[k] = testing::ReadFile(dir.File("ticks.csv"));
  }
  EXPECT_GT(ticks[0].size(), 1000u);
  EXPECT_EQ(ticks[0], ticks[1]);
}

// Navdata (FlightOptions::navdata_*): the simulator's velocity and altitude
// samples as Kalman updates of the dead reckoning. A blank camera for 6 s
// while the vehicle flies toward a goal 2.5 m ahead in the lab: lost, the
// loop recovers on the dead reckoning. Measured: 0.37 m off at worst on the
// IMU alone, 0.07 m with navdata.
double LostFlightError(bool navdata, FlightReport* report) {
  const sim::World world = sim::LoadWorld("lab");
  ScriptedLink link(world, 3);
  link.blank_from = 4.0;
  link.blank_to = 10.0;
  FlightOptions o = Options(world, 40);
  o.navdata_velocity = o.navdata_altitude = navdata;
  FlightLoop loop(&link, o, &world);
  *report = loop.Run(BackAndForth(1));
  double worst = 0.0;
  for (const TickRecord& t : loop.ticks())
    if (t.time >= 4.0 && t.time < 10.0 && t.has_estimate)
      worst = std::max(worst, (t.est_position - t.true_position).norm());
  return worst;
}

TEST(FlightLoop, NavdataKeepsTheDeadReckoningWhileLost) {
  FlightReport imu, nav;
  const double imu_error = LostFlightError(false, &imu);
  const double nav_error = LostFlightError(true, &nav);
  EXPECT_EQ(imu.navdata_updates, 0);
  EXPECT_GT(nav.navdata_updates, 400);
  EXPECT_EQ(nav.navdata_stale, 0);
  EXPECT_GE(imu.localization_losses, 1);
  EXPECT_GE(nav.localization_losses, 1);
  EXPECT_GT(imu_error, 0.2);
  EXPECT_LT(nav_error, 0.4 * imu_error) << nav_error << " vs " << imu_error;
  EXPECT_EQ(nav.collisions, 0u);
  // Off, the simulator's navdata changes nothing: the same flight with the
  // sensor switched off in the simulator, tick for tick.
  const sim::World world = sim::LoadWorld("stairs");
  std::string ticks[2];
  for (int k = 0; k < 2; ++k) {
    SimLinkOptions so = DefaultSimLinkOptions(7, true, false);
    if (k == 1) so.drone.navdata.rate_hz = 0.0;
    SimDroneLink link(world, so);
    testing::TempDir dir;
    FlightOptions o = Options(world, 20);
    o.output_dir = dir.path();
    FlightLoop loop(&link, o, &world);
    loop.Run(NearGoal());
    ticks[k] = testing::ReadFile(dir.File("ticks.csv"));
  }
  EXPECT_GT(ticks[0].size(), 1000u);
  EXPECT_EQ(ticks[0], ticks[1]);
}

// FlightOptions::navdata_map_*: the keyframes follow the navdata's heights. An
// altimeter 0.3 m high lifts the map, and with it the visual fixes (the
// dead reckoning takes no navdata here), over the second half of a flight
// to 2.5 m and back; a true one leaves them where they were.
double MeanHeightError(double altitude_offset, bool navdata_map, FlightReport* report) {
  const sim::World world = sim::LoadWorld("lab");
  ScriptedLink link(world, 3);
  link.altitude_offset = altitude_offset;
  FlightOptions o = Options(world, 40);
  o.navdata_map_velocity = o.navdata_map_altitude = navdata_map;
  // Sure of itself, so that the images do not outweigh it.
  o.navdata_altitude_sigma_m = 0.01;
  FlightLoop loop(&link, o, &world);
  *report = loop.Run(BackAndForth(2));
  double sum = 0.0;
  int n = 0;
  for (const TickRecord& t : loop.ticks())
    if (t.time >= 20.0 && t.has_estimate) {
      sum += t.est_position.z() - t.true_position.z();
      ++n;
    }
  return n > 0 ? sum / n : std::nan("");
}

TEST(FlightLoop, NavdataMapHoldsTheKeyframesToTheAltimeter) {
  FlightReport off, true_alt, high;
  const double e_off = MeanHeightError(0.3, false, &off);
  const double e_true = MeanHeightError(0.0, true, &true_alt);
  const double e_high = MeanHeightError(0.3, true, &high);
  EXPECT_EQ(off.navdata_map_frames, 0);
  EXPECT_EQ(off.localizer_stats.ba_centre_priors, 0);
  EXPECT_GT(high.navdata_map_frames, 100);
  EXPECT_GT(high.localizer_stats.ba_centre_priors, 0);
  EXPECT_LT(std::abs(e_off), 0.05) << e_off;
  EXPECT_LT(std::abs(e_true), 0.05) << e_true;
  EXPECT_GT(e_high, 0.1) << e_high << " (off: " << e_off << ", true altimeter: " << e_true << ")";
}

// The options of `amloc fly --slam features --planner paper
// --new-keyframe-exploration --min-quality 0.2 --improve-quality 0.25
// --final-approach --seed 1` (the final approach tests below).
FlightOptions FinalApproachOptions(const sim::World& world, double max_duration) {
  FlightOptions o = Options(world, max_duration);
  o.camera_offset = DefaultSimLinkOptions(1, true, false).drone.vehicle.camera_offset;
  o.localizer.features.seed = 1;
  o.planner_options.min_quality = 0.2;
  o.planner_options.improvement_quality = 0.25;
  o.planner_options.exploration_keyframe_distance = o.localizer.features.keyframe_distance_m;
  o.planner_options.exploration_keyframe_angle =
      o.localizer.features.keyframe_angle_deg * M_PI / 180.0;
  o.final_approach_on_tracking = true;
  return o;
}

// The final approach suspends the periodic replan, so a target the vehicle
// does not reach must end it: the 360 degree turn in `lab_rich`, seed 1, as
// `amloc fly --slam features --planner paper --new-keyframe-exploration
// --min-quality 0.2 --improve-quality 0.25 --final-approach` flies it (its
// first goal's yaw is unmapped: a turn on tracking starts at 5.1 s), with a
// vehicle that stops turning at 5 s. (Seed 2 before session 20, whose first
// turn now starts at 14.3 s and reaches the goal.) With final_approach_slack_s the loop
// plans again 5 s after the turn's reference ends; with the slack infinite
// it would wait for the rest of the flight.
TEST(FlightLoop, FinalApproachNotReachedInTimeEnds) {
  const sim::World world =
      sim::LoadWorld(std::string(AMLOC_SOURCE_DIR) + "/datasets/worlds/lab_rich.yaml");
  const std::vector<Goal> goals = {Goal{1, world.start_position, world.start_yaw + M_PI / 2}};
  auto fly = [&](double slack) {
    ScriptedLink link(world, 1);
    link.yaw_frozen_from = 5.0;
    FlightOptions o = FinalApproachOptions(world, 25.0);
    o.final_approach_slack_s = slack;
    FlightLoop loop(&link, o, &world);
    const FlightReport r = loop.Run(goals);
    return std::make_pair(r, loop.plans());
  };
  auto turn_start = [](const std::vector<PlanRecord>& plans) {
    for (const auto& p : plans)
      if (p.reason.rfind("final approach on tracking: turn by", 0) == 0 && p.time >= 5.0)
        return p.time;
    return -1.0;
  };
  const auto [ends, ends_plans] = fly(5.0);
  const double t_turn = turn_start(ends_plans);
  ASSERT_GT(t_turn, 0.0) << "no turn on tracking after 5 s";
  double t_next = -1.0;
  for (const auto& p : ends_plans)
    if (p.time > t_turn && t_next < 0) {
      t_next = p.time;
      EXPECT_EQ(p.trigger, "final approach: not at its target in time");
    }
  // The turn's reference (at most pi / max_yaw_rate = 9 s) plus the slack.
  EXPECT_GT(t_next, t_turn + 5.0) << "turn at " << t_turn << ", next plan at " << t_next;
  EXPECT_LT(t_next, t_turn + 9.0 + 5.0 + 0.5);
  EXPECT_GE(FirstEventTime(ends, "final_approach"), 0.0);
  const auto [waits, waits_plans] = fly(1e9);
  EXPECT_EQ(turn_start(waits_plans), t_turn);
  for (const auto& p : waits_plans) EXPECT_LE(p.time, t_turn) << p.trigger << ": " << p.reason;
}

// The plain lab's first turn goal (yaw +90 degrees at the start), flown as
// `amloc fly --slam features --planner paper --new-keyframe-exploration
// --min-quality 0.2 --improve-quality 0.25 --final-approach` flies it.
std::pair<FlightReport, std::vector<PlanRecord>> FlyLabTurn(
    int attempts, int retry_keyframes, double max_duration, std::vector<TickRecord>* ticks,
    double goal_yaw = M_PI / 2, const std::function<void(FlightOptions*)>& more = {}) {
  const sim::World world = sim::LoadWorld("lab");
  const std::vector<Goal> goals = {Goal{1, world.start_position, world.start_yaw + goal_yaw}};
  ScriptedLink link(world, 1);
  FlightOptions o = FinalApproachOptions(world, max_duration);
  o.final_approach_attempts = attempts;
  o.final_approach_retry_keyframes = retry_keyframes;
  if (more) more(&o);
  FlightLoop loop(&link, o, &world);
  const FlightReport r = loop.Run(goals);
  if (ticks) *ticks = loop.ticks();
  return {r, loop.plans()};
}

// The vehicle at the goal's position with the yaw 90 degrees off: its
// camera, 0.2 m ahead, is 0.28 m from the goal's camera, beyond the
// planner's 0.2 m, so the planner does not call the goal reached. No final
// approach may then fly "over 0.01 m" to where the vehicle already is: it
// ends at once and spends an attempt (before session 20 the third of the
// goal's three attempts was such a flight, and no turn came in the rest of
// the flight); the turn on tracking comes when the yaw is near enough.
TEST(FlightLoop, FinalApproachAtTheGoalsPositionTurns) {
  const auto [report, plans] = FlyLabTurn(3, 0, 15.0, nullptr);
  const std::string reach = "final approach on tracking over ";
  const std::string turn = "final approach on tracking: turn by";
  int turns = 0;
  for (const auto& p : plans) {
    if (p.reason.rfind(reach, 0) == 0) {
      const double d = std::stod(p.reason.substr(reach.size()));
      EXPECT_GT(d, 0.2) << p.time << ": " << p.reason;
    }
    if (p.reason.rfind(turn, 0) == 0) ++turns;
  }
  EXPECT_GE(turns, 1);
  EXPECT_GE(report.final_approaches, 2);
}

// FlightOptions::final_approach_retry_keyframes: beyond the goal's attempts
// one more approach each time the map has grown by that many keyframes
// since the last one started; without it, none.
TEST(FlightLoop, FinalApproachRetriesOnceTheMapHasGrown) {
  const auto [no_retry, no_retry_plans] = FlyLabTurn(1, 0, 60.0, nullptr);
  EXPECT_EQ(no_retry.final_approaches, 1);
  std::vector<TickRecord> ticks;
  const auto [retry, plans] = FlyLabTurn(1, 3, 60.0, &ticks);
  EXPECT_GE(retry.final_approaches, 2);
  auto keyframes_at = [&](double t) {
    size_t k = 0;
    for (const TickRecord& tick : ticks)
      if (tick.time <= t + 1e-9) k = tick.keyframes;
    return k;
  };
  std::vector<size_t> at_start;
  for (const auto& p : plans)
    if (p.reason.rfind("final approach on tracking", 0) == 0) at_start.push_back(keyframes_at(p.time));
  ASSERT_EQ(at_start.size(), static_cast<size_t>(retry.final_approaches));
  // A retry needs 3 more keyframes than the last start's snapshot had; the
  // tick of the same time may be recorded a snapshot before, hence 2.
  for (size_t i = 1; i < at_start.size(); ++i)
    EXPECT_GE(at_start[i], at_start[i - 1] + 2) << "approach " << i + 1;
}

// FlightOptions::final_approach_body_position: a goal half a turn from the
// start's yaw. The planner's test is on the camera, so without the option a
// turn on tracking starts only within 60 degrees of the goal's yaw (the
// camera within 0.2 m of the goal's); with it, at the goal's position
// whatever the yaw.
double LargestTurnOnTracking(const std::vector<PlanRecord>& plans) {
  const std::string turn = "final approach on tracking: turn by ";
  double largest = 0.0;
  for (const auto& p : plans)
    if (p.reason.rfind(turn, 0) == 0)
      largest = std::max(largest, std::abs(std::stod(p.reason.substr(turn.size()))));
  return largest;
}

TEST(FlightLoop, FinalApproachBodyPositionTurnsFromAnyYaw) {
  const auto [off, off_plans] = FlyLabTurn(3, 0, 20.0, nullptr, M_PI);
  EXPECT_LE(LargestTurnOnTracking(off_plans), M_PI / 3 + 1e-6);
  const auto [on, on_plans] = FlyLabTurn(3, 0, 20.0, nullptr, M_PI, [](FlightOptions* o) {
    o->final_approach_body_position = true;
  });
  EXPECT_GT(LargestTurnOnTracking(on_plans), 1.5);
}

// FlightOptions::final_approach_min_ratio. An approach lasts from its start
// to its "ended" event, or to the loss of tracking, or to the next one; it
// is relaxed (may go on with fewer than 30 points) when its start says so.
struct ApproachSpan {
  double from = 0.0, to = 0.0;
  bool relaxed = false, ended = false;
};

std::vector<ApproachSpan> ApproachSpans(const FlightReport& r) {
  std::vector<ApproachSpan> spans;
  std::optional<ApproachSpan> open;
  for (const auto& e : r.events) {
    const bool starts = e.kind == "final_approach" &&
                        e.message.rfind("final approach on tracking", 0) == 0;
    const bool ended = e.kind == "final_approach" && e.message.rfind("ended: ", 0) == 0;
    if (open && (starts || ended || e.kind == "lost")) {
      open->to = e.time;
      open->ended = ended;
      spans.push_back(*open);
      open.reset();
    }
    if (starts)
      open = ApproachSpan{e.time, 0.0, e.message.find("exploration offers") != std::string::npos};
  }
  return spans;
}

// The plain lab's first turn (3 attempts and a retry every 2 keyframes,
// 90 s): with the ratio 0.4, relaxed approaches go on through frames with
// fewer than 30 points found, never fewer than 10, and end at a frame below
// 40 % of those attempted; the others, and every approach with the ratio
// off, live through no frame with fewer than 30. The lab's +y wall offers
// exploration nothing (no new point), so approaches there are relaxed.
TEST(FlightLoop, FinalApproachMinRatioKeepsABarrenViewsFewPoints) {
  for (const bool ratio : {false, true}) {
    std::vector<TickRecord> ticks;
    const auto [r, plans] = FlyLabTurn(3, 2, 90.0, &ticks, M_PI / 2, [&](FlightOptions* o) {
      if (ratio) o->final_approach_min_ratio = 0.4;
    });
    int relaxed = 0, relaxed_below_30 = 0;
    for (const ApproachSpan& a : ApproachSpans(r)) {
      relaxed += a.relaxed;
      for (const TickRecord& t : ticks) {
        if (a.ended && std::abs(t.time - a.to) < 1e-6) {
          if (a.relaxed)
            EXPECT_TRUE(t.tracking != "good" || t.found < 10 || t.found < 0.4 * t.attempted)
                << t.time << ": " << t.found << " of " << t.attempted;
          else
            EXPECT_TRUE(t.tracking != "good" || t.found < 30) << t.time << ": " << t.found;
        }
        if (t.time <= a.from + 1e-6 || t.time >= a.to - 1e-6) continue;
        if (a.relaxed) {
          EXPECT_GE(t.found, 10) << t.time;
          relaxed_below_30 += t.found < 30;
        } else {
          EXPECT_GE(t.found, 30) << t.time;
        }
      }
    }
    if (ratio) {
      EXPECT_GT(relaxed, 0);
      EXPECT_GT(relaxed_below_30, 0);
    } else {
      EXPECT_EQ(relaxed, 0);
    }
  }
}

// FlightOptions::final_approach_ratio_max_likelihood: in the rich lab's
// first 15 s exploration targets are worth new points (or there is no safe
// one), so none of the five approaches is relaxed (the first that is comes
// at 17.6 s); with the gate open (any L) they are.
TEST(FlightLoop, FinalApproachMinRatioWaitsWhileExplorationCanGrowTheMap) {
  const sim::World world =
      sim::LoadWorld(std::string(AMLOC_SOURCE_DIR) + "/datasets/worlds/lab_rich.yaml");
  auto relaxed_approaches = [&](double max_likelihood) {
    ScriptedLink link(world, 1);
    FlightOptions o = FinalApproachOptions(world, 15.0);
    o.final_approach_retry_keyframes = 2;
    o.final_approach_min_ratio = 0.4;
    o.final_approach_ratio_max_likelihood = max_likelihood;
    FlightLoop loop(&link, o, &world);
    const FlightReport r = loop.Run({Goal{1, world.start_position, world.start_yaw + M_PI / 2},
                                     Goal{2, world.start_position, world.start_yaw + M_PI}});
    int n = 0, all = 0;
    for (const ApproachSpan& a : ApproachSpans(r)) {
      n += a.relaxed;
      ++all;
    }
    return std::make_pair(n, all);
  };
  const auto [gated, gated_all] = relaxed_approaches(1.0);
  const auto [open, open_all] = relaxed_approaches(1e9);
  EXPECT_GT(gated_all, 0);
  EXPECT_EQ(gated, 0);
  EXPECT_GT(open, 0);
}

}  // namespace
}  // namespace amloc::online
