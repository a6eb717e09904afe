#include <cmath>
#include <functional>
#include <set>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/planning/candidates.h"
#include "amloc/planning/planner.h"
#include "common/test_util.h"

namespace amloc {
namespace {

// --- Candidate grid and trajectories.

TEST(CandidateGrid, PaperGridHas5103CandidatesOnTheSteps) {
  CandidateGridOptions o;
  EXPECT_EQ(o.NumPositionsPerAxis(), 9);
  EXPECT_EQ(o.NumYaws(), 7);
  const VehicleState s0(1.0, -2.0, 1.5, 0.3);
  const auto grid = CandidateGrid(s0, o);
  ASSERT_EQ(grid.size(), 5103u);
  std::set<std::tuple<long, long, long, long>> seen;
  for (const auto& s : grid) {
    // Offsets are integer multiples of the steps within the ranges.
    const Eigen::Vector3d dp = (s.head<3>() - s0.head<3>()) / 0.3;
    const double dy = WrapAngle(s[3] - s0[3]) / 0.2;
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(dp[a], std::round(dp[a]), 1e-9);
      EXPECT_LE(std::abs(std::round(dp[a])), 4);
    }
    EXPECT_NEAR(dy, std::round(dy), 1e-9);
    EXPECT_LE(std::abs(std::round(dy)), 3);
    seen.insert({std::lround(dp[0]), std::lround(dp[1]), std::lround(dp[2]), std::lround(dy)});
  }
  EXPECT_EQ(seen.size(), 5103u);  // all distinct
  // Order: yaw fastest, then z, y, x.
  EXPECT_NEAR(grid[0][0], 1.0 - 1.2, 1e-12);
  EXPECT_NEAR(grid[0][3], 0.3 - 0.6, 1e-12);
  EXPECT_NEAR(grid[1][3], 0.3 - 0.4, 1e-12);
  EXPECT_NEAR(grid[7][2], 1.5 - 1.2 + 0.3, 1e-12);
  // The current state is the middle candidate.
  EXPECT_LT((grid[5103 / 2] - s0).norm(), 1e-12);
}

TEST(CandidateGrid, ConfigurableStepsAndRanges) {
  CandidateGridOptions o;
  o.step_xyz = 0.5;
  o.range_xyz = 1.0;
  o.step_yaw = 0.3;
  o.range_yaw = 0.3;
  EXPECT_EQ(CandidateGrid(VehicleState::Zero(), o).size(), 5u * 5u * 5u * 3u);
  o.range_xyz = 0.0;
  o.range_yaw = 0.0;
  EXPECT_EQ(CandidateGrid(VehicleState::Zero(), o).size(), 1u);
  o.step_xyz = 0;
  EXPECT_NE(o.Check(), "");
}

TEST(Trajectory, SamplesRespectBothSpacingsAndTheShortYawArc) {
  const VehicleState a(0, 0, 0, 3.0), b(1.0, 0, 0, -3.0);
  const auto s = SampleTrajectory(a, b, 0.05, 0.1);
  ASSERT_EQ(s.size(), 21u);  // 1.0 / 0.05 = 20 steps beat 0.283 / 0.1
  EXPECT_LT((s.front() - a).norm(), 1e-12);
  EXPECT_NEAR(s.back()[0], 1.0, 1e-12);
  EXPECT_NEAR(WrapAngle(s.back()[3] - b[3]), 0.0, 1e-12);
  for (size_t i = 1; i < s.size(); ++i) {
    EXPECT_LE((s[i].head<3>() - s[i - 1].head<3>()).norm(), 0.05 + 1e-12);
    // Through pi, never through 0.
    EXPECT_GT(std::abs(s[i][3]), 2.9);
  }
  const auto turn = SampleTrajectory(a, VehicleState(0, 0, 0, 2.0), 0.05, 0.1);
  EXPECT_EQ(turn.size(), 11u);
}

TEST(Trajectory, StateAndPoseRoundTrip) {
  const GravityFrame g(Eigen::Vector3d(0, -1, 0));
  const VehicleState s(0.5, -1.0, 2.0, 1.1);
  const VehicleState back = StateOf(g, PoseOf(g, s));
  EXPECT_LT((back - s).norm(), 1e-12);
}

// --- Planner on constructed situations.

// Quality from a function of the camera centre; potential points with
// weights; a point is visible within half_fov of the optical axis, and its
// likelihood contribution is w cos(angle).
class FakeEvaluator : public PlanningEvaluator {
 public:
  std::function<double(const Eigen::Vector3d&)> quality = [](const Eigen::Vector3d&) {
    return 1.0;
  };
  struct Pot {
    Eigen::Vector3d x;
    double w;
  };
  std::vector<Pot> points;
  double half_fov = 1.0;
  // Where each potential point's ray starts (goal-space exploration); empty:
  // PotentialPoints() gives nullptr, as an evaluator without geometry.
  std::vector<Eigen::Vector3d> sources;
  std::vector<PotentialPoint> geometry;
  const std::vector<PotentialPoint>* PotentialPoints() const override {
    return geometry.empty() ? nullptr : &geometry;
  }
  void SetSources(const std::vector<Eigen::Vector3d>& from) {
    geometry.clear();
    for (size_t j = 0; j < points.size(); ++j) {
      PotentialPoint p;
      p.position = points[j].x;
      p.source_centre = from[j];
      p.probability = 1.0;
      geometry.push_back(p);
    }
  }

  double Quality(const Rigid3d& cam_from_world) const override {
    return quality(cam_from_world.Inverse().translation);
  }
  size_t NumPotentialPoints() const override { return points.size(); }
  // cos of the angle between the optical axis and the direction to point j,
  // or nullopt if not visible.
  std::optional<double> See(const Rigid3d& world_from_cam, size_t j) const {
    const Eigen::Vector3d d = (points[j].x - world_from_cam.translation).normalized();
    const double c = d.dot(world_from_cam.rotation * Eigen::Vector3d::UnitZ());
    if (std::acos(std::clamp(c, -1.0, 1.0)) >= half_fov) return std::nullopt;
    return c;
  }
  double Likelihood(const Rigid3d& cam_from_world,
                    const std::vector<uint8_t>* mask) const override {
    const Rigid3d w = cam_from_world.Inverse();
    double sum = 0;
    for (size_t j = 0; j < points.size(); ++j) {
      if (mask && !(*mask)[j]) continue;
      if (const auto c = See(w, j)) sum += points[j].w * *c;
    }
    return sum;
  }
  std::vector<uint32_t> VisiblePotentialPoints(const Rigid3d& cam_from_world) const override {
    std::vector<uint32_t> out;
    for (size_t j = 0; j < points.size(); ++j) {
      if (See(cam_from_world.Inverse(), j)) out.push_back(uint32_t(j));
    }
    return out;
  }
};

// Free space: a 7 x 7 x 3.6 m block centred on (0, 0, 1).
OccupancyMap OpenSpace() {
  OccupancyMap occ;
  const GravityFrame g;
  occ.CarveFreeCuboid(g.HorizontalPose({0, 0, 1}, 0.0), g, Eigen::Vector3d(7, 7, 3.6));
  return occ;
}

// Makes cell (i, j, k) (centre (i, j, k) * 0.1 + 0.05) occupied with 6 hits.
void Obstacle(OccupancyMap* occ, int i, int j, int k) {
  const Eigen::Vector3d c = Eigen::Vector3d(i, j, k) * 0.1 + Eigen::Vector3d::Constant(0.05);
  for (int n = 0; n < 6; ++n) occ->InsertRay(c - Eigen::Vector3d(0.3, 0, 0), c);
}

// A wall of occupied cells x in [0.5, 0.6], y in [-3, 3], z in [-1, 3].
void Wall(OccupancyMap* occ) {
  for (int j = -30; j < 30; ++j) {
    for (int k = -10; k < 30; ++k) Obstacle(occ, 5, j, k);
  }
}

const OccupancyMap& SharedOpenSpace() {
  static const OccupancyMap occ = OpenSpace();
  return occ;
}

const OccupancyMap& SharedWall() {
  static const OccupancyMap occ = [] {
    OccupancyMap o = OpenSpace();
    Wall(&o);
    return o;
  }();
  return occ;
}

Map MapWithKeyframes(const std::vector<Eigen::Vector3d>& centres) {
  Map map;
  map.AddCamera(Camera::Pinhole(1, 640, 360, 500, 500, 320, 180));
  const GravityFrame g;
  keyframe_t id = 1;
  for (const auto& c : centres) {
    Keyframe kf;
    kf.id = id++;
    kf.camera_id = 1;
    kf.cam_from_world = g.HorizontalPose(c, 0.0).Inverse();
    map.AddKeyframe(kf);
  }
  return map;
}

const GravityFrame kG;

TEST(Planner, GoalStrivingInOpenSpaceTakesTheGridPointClosestToTheGoal) {
  const OccupancyMap& occ = SharedOpenSpace();
  FakeEvaluator ev;
  const Map map = MapWithKeyframes({{0, 0, 1}});
  PlannerOptions o;
  const Planner planner(map, ev, occ, o);
  const PlanResult r = planner.Plan(kG.HorizontalPose({0, 0, 1}, 0.0),
                                    kG.HorizontalPose({5, 0, 1}, 0.0));
  EXPECT_EQ(r.status, PlanStatus::kOk);
  EXPECT_EQ(r.mode, PlanMode::kGoalStriving);
  EXPECT_EQ(r.candidates_evaluated, 5103u);
  EXPECT_MATRIX_NEAR(r.world_from_cam.translation, Eigen::Vector3d(1.2, 0, 1), 1e-9);
  EXPECT_NEAR(r.goal_distance, 3.8, 1e-9);
  EXPECT_NEAR(r.current_goal_distance, 5.0, 1e-12);
  // Equal distances for all yaws: the grid order's first yaw, -0.6.
  EXPECT_NEAR(r.state[3], -0.6, 1e-9);
  EXPECT_NEAR(r.collision, 0.1192, 1e-4);
  EXPECT_EQ(r.refined_gain, 0.0);
  ASSERT_EQ(r.top.size(), 5u);
  EXPECT_EQ(r.top[0].rejection, "");
  for (const auto& t : r.top) EXPECT_GE(t.goal_distance, r.goal_distance - 1e-12);
}

TEST(Planner, TrajectoryThroughLowQualityFallsBackToTheNextBest) {
  const OccupancyMap& occ = SharedOpenSpace();
  FakeEvaluator ev;
  // A small pocket of low quality on the straight line to (1.2, 0, 1) that no
  // grid point lies in (grid points are 0.15 m away from its centre).
  ev.quality = [](const Eigen::Vector3d& c) {
    return (c - Eigen::Vector3d(0.75, 0, 1)).norm() < 0.1 ? 0.2 : 1.0;
  };
  const Map map = MapWithKeyframes({{0, 0, 1}});
  PlannerOptions o;
  o.record_rejections = true;
  const Planner planner(map, ev, occ, o);
  const PlanResult r = planner.Plan(kG.HorizontalPose({0, 0, 1}, 0.0),
                                    kG.HorizontalPose({5, 0, 1}, 0.0));
  EXPECT_EQ(r.mode, PlanMode::kGoalStriving);
  // The 7 yaws at (1.2, 0, 1) fail; the next distance 3.8118 is shared by
  // (1.2, +-0.3, 1) and (1.2, 0, 1 +- 0.3); grid order puts y = -0.3 first.
  EXPECT_MATRIX_NEAR(r.world_from_cam.translation, Eigen::Vector3d(1.2, -0.3, 1), 1e-9);
  EXPECT_NEAR(r.goal_distance, std::sqrt(3.8 * 3.8 + 0.09), 1e-9);
  EXPECT_EQ(r.trajectories_checked, 8u);
  int trajectory_rejections = 0;
  for (const auto& c : r.rejected) {
    if (c.rejection.rfind("trajectory quality", 0) == 0) {
      ++trajectory_rejections;
      EXPECT_LT((c.world_from_cam.translation - Eigen::Vector3d(1.2, 0, 1)).norm(), 1e-9);
    }
  }
  EXPECT_EQ(trajectory_rejections, 7);
}

TEST(Planner, WallBlocksEveryTrajectorySoAutoSwitchesToExploration) {
  const OccupancyMap& occ = SharedWall();
  FakeEvaluator ev;
  ev.points = {{{3, 2.5, 1}, 1.0}};
  const Map map = MapWithKeyframes({{0, 0, 1}});
  PlannerOptions o;
  o.record_rejections = true;
  const Planner planner(map, ev, occ, o);
  const PlanResult r = planner.Plan(kG.HorizontalPose({0, 0, 1}, 0.0),
                                    kG.HorizontalPose({5, 0, 1}, 0.0));
  EXPECT_EQ(r.status, PlanStatus::kOk);
  EXPECT_EQ(r.mode, PlanMode::kExploration);
  // Stays on this side, safely.
  EXPECT_LE(r.world_from_cam.translation.x(), 1e-9);
  EXPECT_LE(r.collision, 0.4 + 1e-6);
  EXPECT_LE(occ.TrajectoryCollisionProbability({0, 0, 1}, r.world_from_cam.translation), 0.4 + 1e-6);
  bool wall_rejection = false, collision_rejection = false;
  for (const auto& c : r.rejected) {
    wall_rejection |= c.rejection.rfind("trajectory collision", 0) == 0 &&
                      std::abs(c.world_from_cam.translation.x() - 1.2) < 1e-9;
    collision_rejection |= c.rejection.rfind("collision", 0) == 0 &&
                           std::abs(c.world_from_cam.translation.x() - 0.3) < 1e-9;
  }
  EXPECT_TRUE(wall_rejection);
  EXPECT_TRUE(collision_rejection);
  EXPECT_NE(r.reason.find("goal striving"), std::string::npos);
}

TEST(Planner, ExplorationCountsOnlyPointsSeenFromTheBadPartOfThePath) {
  const OccupancyMap& occ = SharedWall();
  FakeEvaluator ev;
  ev.quality = [](const Eigen::Vector3d& c) { return c.x() > 1.0 ? 0.2 : 1.0; };
  // A: seen from the path beyond x = 1 (e.g. from (1.2, 0, 1)); B: heavier, seen
  // from candidates on the near side but from no pose on the path.
  ev.points = {{{3, 2.5, 1}, 1.0}, {{0.3, -3, 1}, 10.0}};
  const Map map = MapWithKeyframes({{0, 0, 1}});
  const Planner planner(map, ev, occ, PlannerOptions());
  const Rigid3d current = kG.HorizontalPose({0, 0, 1}, 0.0);
  const Eigen::Vector3d goal(5, 0, 1);
  const PlanResult r = planner.Plan(current, kG.HorizontalPose(goal, 0.0));
  ASSERT_EQ(r.status, PlanStatus::kOk);
  EXPECT_EQ(r.mode, PlanMode::kExploration);
  EXPECT_EQ(r.mask_size, 1u);

  // Independently: the best safe candidate by w_A cos(angle to A), ties by
  // goal distance; and the best without the mask (B would win).
  const auto grid = CandidateGrid(StateOf(kG, current), CandidateGridOptions());
  double best = -1, best_d = 0, best_all = -1;
  Eigen::Vector3d best_p = Eigen::Vector3d::Zero(), best_all_p = Eigen::Vector3d::Zero();
  for (const auto& s : grid) {
    const Rigid3d pose = PoseOf(kG, s);
    if (occ.CollisionProbability(pose.translation) > 0.4 + 1e-6) continue;
    if (ev.quality(pose.translation) < 0.35) continue;
    const double l = ev.Likelihood(pose.Inverse(), nullptr);
    std::vector<uint8_t> mask = {1, 0};
    const double lm = ev.Likelihood(pose.Inverse(), &mask);
    const double d = (pose.translation - goal).norm();
    if (lm > best || (lm == best && d < best_d)) {
      best = lm;
      best_d = d;
      best_p = pose.translation;
    }
    if (l > best_all) {
      best_all = l;
      best_all_p = pose.translation;
    }
  }
  EXPECT_NEAR(r.likelihood, best, 1e-12);
  EXPECT_MATRIX_NEAR(r.world_from_cam.translation, best_p, 1e-9);
  EXPECT_GT((best_all_p - best_p).norm(), 0.1);  // the mask matters here
  EXPECT_GT(best, 0.9);
}

TEST(Planner, CollisionAvoidanceReturnsToTheClosestSafeKeyframe) {
  const OccupancyMap& occ = SharedWall();
  FakeEvaluator ev;
  // K1 is closest but 0.2 m from the wall; K2 is the closest safe one.
  const Map map = MapWithKeyframes({{0.3, 0.5, 1}, {-0.5, 0, 1}, {-2, 0, 1}});
  PlannerOptions o;
  o.record_rejections = true;
  const Planner planner(map, ev, occ, o);
  const PlanResult r = planner.Plan(kG.HorizontalPose({0.35, 0, 1}, 0.0),
                                    kG.HorizontalPose({-5, 0, 1}, 0.0));
  EXPECT_GT(r.current_collision, 0.9);
  EXPECT_EQ(r.status, PlanStatus::kOk);
  EXPECT_EQ(r.mode, PlanMode::kAvoidance);
  EXPECT_MATRIX_NEAR(r.world_from_cam.translation, Eigen::Vector3d(-0.5, 0, 1), 1e-9);
  EXPECT_LT(r.collision, 0.3);
  ASSERT_FALSE(r.rejected.empty());
  EXPECT_EQ(r.rejected[0].keyframe_id, 1u);
  EXPECT_EQ(r.rejected[0].rejection.rfind("collision", 0), 0u);
  // Forced avoidance from a safe pose picks the same keyframe rule.
  const PlanResult f = planner.Plan(kG.HorizontalPose({-1.8, 0, 1}, 0.0),
                                    kG.HorizontalPose({-5, 0, 1}, 0.0), PlanMode::kAvoidance);
  EXPECT_MATRIX_NEAR(f.world_from_cam.translation, Eigen::Vector3d(-2, 0, 1), 1e-9);
}

TEST(Planner, CollisionCentreOffTheCameraChecksTheBallThatCanTouchTheWall) {
  // The wall's cells start at x = 0.5. The camera looks away from it (yaw pi,
  // along -x) from x = -0.5; the goal lies behind, at x = 0.4. With the ball
  // on the camera centre, the grid point x = 0.1 is safe (0.4 m from the
  // wall) and the closest to the goal; the vehicle centre, 0.2 m behind the
  // camera, would be at x = 0.3 (0.2 m from the wall, inside the 0.3 m
  // ball). With the ball on the vehicle centre every yaw at x = 0.1 collides
  // (the centre is at least 0.2 cos 0.6 = 0.165 m behind: x >= 0.265), and
  // x = -0.2 is the closest safe grid point (centre at x <= 0.0).
  const OccupancyMap& occ = SharedWall();
  FakeEvaluator ev;
  const Map map = MapWithKeyframes({{-0.5, 0, 1}});
  const Rigid3d current = kG.HorizontalPose({-0.5, 0, 1}, M_PI);
  const Rigid3d goal = kG.HorizontalPose({0.4, 0, 1}, M_PI);
  PlannerOptions o;
  {
    const PlanResult lens = Planner(map, ev, occ, o).Plan(current, goal);
    ASSERT_EQ(lens.status, PlanStatus::kOk);
    EXPECT_NEAR(lens.world_from_cam.translation.x(), 0.1, 1e-9);
  }
  o.collision_centre_in_cam = Eigen::Vector3d(0, 0, -0.2);
  const PlanResult body = Planner(map, ev, occ, o).Plan(current, goal);
  ASSERT_EQ(body.status, PlanStatus::kOk);
  EXPECT_EQ(body.mode, PlanMode::kGoalStriving);
  EXPECT_MATRIX_NEAR(body.world_from_cam.translation, Eigen::Vector3d(-0.2, 0, 1), 1e-9);
  EXPECT_LE(body.collision, 0.4);
  // The current pose's C is the body ball's: at x = -0.3 it is free.
  EXPECT_NEAR(body.current_collision, 0.1192, 1e-4);
  // The same pose turned to face the wall: the centre is 0.2 m farther
  // from it than the camera, so C at a camera 0.25 m from the wall is free.
  const PlanResult facing =
      Planner(map, ev, occ, o)
          .Plan(kG.HorizontalPose({0.25, 0, 1}, 0.0), goal, PlanMode::kAvoidance);
  EXPECT_NEAR(facing.current_collision, 0.1192, 1e-4);
  o.collision_centre_in_cam.z() = std::nan("");
  EXPECT_NE(o.Check().find("collision_centre_in_cam"), std::string::npos);
}

// The avoidance trigger's ball (current_collision_radius): a camera 0.33 m
// from the wall's cells (x = 0.17, cells from x = 0.5) is safe for the
// occupancy's 0.3 m ball and in collision for a 0.35 m one.
TEST(Planner, CurrentCollisionRadiusSetsTheAvoidanceTriggersBall) {
  const OccupancyMap& occ = SharedWall();
  FakeEvaluator ev;
  const Map map = MapWithKeyframes({{-0.5, 0, 1}});
  const Rigid3d current = kG.HorizontalPose({0.17, 0, 1}, M_PI);
  const Rigid3d goal = kG.HorizontalPose({-2, 0, 1}, M_PI);
  PlannerOptions o;
  const PlanResult own = Planner(map, ev, occ, o).Plan(current, goal);
  EXPECT_NEAR(own.current_collision, 0.1192, 1e-4);
  EXPECT_NE(own.mode, PlanMode::kAvoidance);
  o.current_collision_radius = 0.35;
  const PlanResult wide = Planner(map, ev, occ, o).Plan(current, goal);
  EXPECT_GT(wide.current_collision, 0.9);
  EXPECT_EQ(wide.mode, PlanMode::kAvoidance);
}

// collision_radius is the ball of the candidates and trajectories: the
// wall's cells x in [0.5, 0.6] keep the 0.3 m ball of a candidate at x = 0.3
// unsafe (the planner explores, as in the test above), a 0.15 m ball there
// clears it by 5 cm, so goal striving goes there (and since the wall is
// one cell thick, the candidates behind it are safe too, their trajectories
// not).
TEST(Planner, CollisionRadiusIsTheBallOfTheCandidates) {
  const OccupancyMap& occ = SharedWall();
  FakeEvaluator ev;
  ev.points = {{{3, 2.5, 1}, 1.0}};
  const Map map = MapWithKeyframes({{0, 0, 1}});
  const Rigid3d current = kG.HorizontalPose({0, 0, 1}, 0.0);
  const Rigid3d goal = kG.HorizontalPose({5, 0, 1}, 0.0);
  PlannerOptions o;
  const PlanResult wide = Planner(map, ev, occ, o).Plan(current, goal);
  EXPECT_EQ(wide.mode, PlanMode::kExploration);
  EXPECT_LE(wide.world_from_cam.translation.x(), 1e-9);
  o.collision_radius = 0.15;
  // The candidates behind the one-cell wall are safe for this ball too, and
  // every trajectory to them crosses it: let them all be checked.
  o.max_trajectory_checks = 10000;
  const PlanResult narrow = Planner(map, ev, occ, o).Plan(current, goal);
  ASSERT_EQ(narrow.status, PlanStatus::kOk);
  EXPECT_EQ(narrow.mode, PlanMode::kGoalStriving) << narrow.reason;
  EXPECT_MATRIX_NEAR(narrow.world_from_cam.translation, Eigen::Vector3d(0.3, 0, 1), 1e-9);
  EXPECT_LE(narrow.collision, 0.4 + 1e-6);
  EXPECT_GT(occ.CollisionProbability(narrow.world_from_cam.translation), 0.9);
}

// Sub-cell free evidence (OccupancyOptions::free_subcells): horizontal rays
// at every sub-cell height from z = 0.0875 up fill the space above the
// floor's cells (z in [0, 0.1]) except their three lower sub-layers; below
// z = 0 nothing was seen. The goal lies low ahead. With the cell test the
// lowest candidate layer (z = 0.93 - 2 * 0.3 = 0.33, the ball down to 0.03)
// is free; with the sub-cells the ball reaches the unverified sub-layers
// (below 0.075) and the planner takes the next layer up, z = 0.63. Without
// PlannerOptions::subcells the masked map plans as the one without masks.
TEST(Planner, SubcellsKeepTheBallOutOfTheUnverifiedPartOfFreeCells) {
  OccupancyOptions with;
  with.free_subcells = true;
  OccupancyMap masked(with), plain;
  for (double z = 0.0875; z < 2.0; z += 0.025)
    for (double y = -1.4875; y < 1.5; y += 0.025) {
      masked.InsertRay({-1.5, y, z}, {3.5, y, z});
      plain.InsertRay({-1.5, y, z}, {3.5, y, z});
    }
  FakeEvaluator ev;
  const Map map = MapWithKeyframes({{0, 0, 0.93}});
  const Rigid3d current = kG.HorizontalPose({0, 0, 0.93}, 0.0);
  const Rigid3d goal = kG.HorizontalPose({2.5, 0, 0.1}, 0.0);
  PlannerOptions o;
  const PlanResult cells = Planner(map, ev, plain, o).Plan(current, goal);
  const PlanResult sub = Planner(map, ev, masked, o).Plan(current, goal);
  o.subcells = false;
  const PlanResult off = Planner(map, ev, masked, o).Plan(current, goal);
  ASSERT_EQ(cells.status, PlanStatus::kOk);
  ASSERT_EQ(sub.status, PlanStatus::kOk);
  EXPECT_EQ(cells.mode, PlanMode::kGoalStriving) << cells.reason;
  EXPECT_EQ(sub.mode, PlanMode::kGoalStriving) << sub.reason;
  EXPECT_NEAR(cells.world_from_cam.translation.z(), 0.33, 1e-9);
  EXPECT_NEAR(sub.world_from_cam.translation.z(), 0.63, 1e-9);
  EXPECT_NEAR(cells.world_from_cam.translation.x(), sub.world_from_cam.translation.x(), 1e-9);
  EXPECT_EQ(masked.CollisionProbability(cells.world_from_cam.translation), 0.5);
  EXPECT_LE(sub.collision, 0.4);
  EXPECT_EQ(off.world_from_cam.translation, cells.world_from_cam.translation);
  EXPECT_EQ(off.collision, cells.collision);
  EXPECT_EQ(off.reason, cells.reason);
}

TEST(Planner, LocalizationImprovementFliesBackToAGoodKeyframeOnAFreePath) {
  OccupancyMap occ = OpenSpace();
  FakeEvaluator ev;
  ev.quality = [](const Eigen::Vector3d& c) { return c.x() > 1.0 ? 0.2 : 1.0; };
  const Map map = MapWithKeyframes({{1.8, 0, 1}, {0.5, 0, 1}, {0.8, -1.5, 1}});
  const Planner planner(map, ev, occ, PlannerOptions());
  const Rigid3d current = kG.HorizontalPose({1.5, 0, 1}, 0.0);
  const Rigid3d goal = kG.HorizontalPose({5, 0, 1}, 0.0);
  const PlanResult r = planner.Plan(current, goal);
  EXPECT_EQ(r.mode, PlanMode::kImprovement);
  EXPECT_MATRIX_NEAR(r.world_from_cam.translation, Eigen::Vector3d(0.5, 0, 1), 1e-9);
  EXPECT_GT(r.quality, 0.4);

  // An obstacle cell on the straight line to K2 (box [1.0, 1.1] x [0, 0.1] x
  // [1.0, 1.1]); the current pose is 0.4 m from it, K3's path passes its
  // edge (1.1, 0) at 0.6 / |(0.7, 1.5)| = 0.36 m.
  Obstacle(&occ, 10, 0, 10);
  const Planner blocked(map, ev, occ, PlannerOptions());
  const PlanResult b = blocked.Plan(current, goal);
  EXPECT_EQ(b.mode, PlanMode::kImprovement);
  EXPECT_LE(b.current_collision, 0.4 + 1e-6);
  EXPECT_MATRIX_NEAR(b.world_from_cam.translation, Eigen::Vector3d(0.8, -1.5, 1), 1e-9);
  bool k2_trajectory = false;
  for (const auto& t : b.top) {
    k2_trajectory |= t.keyframe_id == 2 && t.rejection.rfind("trajectory collision", 0) == 0;
  }
  EXPECT_TRUE(k2_trajectory);
}

TEST(Planner, ImprovementFallsBackToTheBestReachableKeyframeAboveTheCurrentQuality) {
  const OccupancyMap& occ = SharedOpenSpace();
  FakeEvaluator ev;
  // No keyframe reaches q_improve = 0.4: K1 (1.8, 0, 1) has the current 0.2,
  // K2 (0.5, 0, 1) 0.3 and is the nearest better one, K3 (-1, 0, 1) 0.38.
  ev.quality = [](const Eigen::Vector3d& c) {
    return c.x() > 1.0 ? 0.2 : c.x() > 0.0 ? 0.3 : 0.38;
  };
  const Map map = MapWithKeyframes({{1.8, 0, 1}, {0.5, 0, 1}, {-1, 0, 1}});
  const Rigid3d current = kG.HorizontalPose({1.5, 0, 1}, 0.0);
  const Rigid3d goal = kG.HorizontalPose({5, 0, 1}, 0.0);
  const PlanResult r = Planner(map, ev, occ, PlannerOptions()).Plan(current, goal);
  ASSERT_EQ(r.status, PlanStatus::kOk);
  EXPECT_EQ(r.mode, PlanMode::kImprovement);
  EXPECT_DOUBLE_EQ(r.current_quality, 0.2);
  EXPECT_MATRIX_NEAR(r.world_from_cam.translation, Eigen::Vector3d(-1, 0, 1), 1e-9);
  EXPECT_DOUBLE_EQ(r.quality, 0.38);
  EXPECT_NE(r.reason.find("the best reachable"), std::string::npos) << r.reason;
  // The paper's rule alone: nothing qualifies.
  PlannerOptions strict;
  strict.improvement_fallback = false;
  const PlanResult s = Planner(map, ev, occ, strict).Plan(current, goal);
  EXPECT_EQ(s.status, PlanStatus::kNoSafePose);
  EXPECT_EQ(s.mode, PlanMode::kImprovement);
  // A keyframe no better than the current quality is never a fallback.
  FakeEvaluator flat;
  flat.quality = [](const Eigen::Vector3d&) { return 0.2; };
  const PlanResult f = Planner(map, flat, occ, PlannerOptions()).Plan(current, goal);
  EXPECT_EQ(f.status, PlanStatus::kNoSafePose);
}

TEST(Planner, ExplorationMovesEvenWhenTheCurrentStateIsTheLikelihoodOptimum) {
  const OccupancyMap& occ = SharedOpenSpace();
  FakeEvaluator ev;
  ev.half_fov = 0.3;
  // One potential point 1 m ahead of the current pose: every candidate on the
  // line y = 0, z = 1 with yaw 0 sees it head on (L = 1); the goal straight
  // above makes the current state the nearest of them.
  ev.points = {{{1, 0, 1}, 1.0}};
  const Map map = MapWithKeyframes({{0, 0, 1}});
  const Rigid3d current = kG.HorizontalPose({0, 0, 1}, 0.0);
  const Rigid3d goal = kG.HorizontalPose({0, 0, 5}, 0.0);
  PlannerOptions stay;
  stay.exploration_must_move = false;
  const PlanResult s = Planner(map, ev, occ, stay).Plan(current, goal, PlanMode::kExploration);
  ASSERT_EQ(s.status, PlanStatus::kOk);
  EXPECT_MATRIX_NEAR(s.world_from_cam.translation, Eigen::Vector3d(0, 0, 1), 1e-9);
  EXPECT_NEAR(s.likelihood, 1.0, 1e-12);

  const PlanResult r =
      Planner(map, ev, occ, PlannerOptions()).Plan(current, goal, PlanMode::kExploration);
  ASSERT_EQ(r.status, PlanStatus::kOk);
  EXPECT_EQ(r.mode, PlanMode::kExploration);
  EXPECT_NEAR(r.likelihood, 1.0, 1e-12);
  // A neighbour on the line, one step (0.3 m) away, yaw 0.
  EXPECT_NEAR(std::abs(r.world_from_cam.translation.x()), 0.3, 1e-9);
  EXPECT_NEAR(r.world_from_cam.translation.y(), 0.0, 1e-9);
  EXPECT_NEAR(r.world_from_cam.translation.z(), 1.0, 1e-9);
  EXPECT_NEAR(r.state[3], 0.0, 1e-9);
}

// Keyframes (yaw 0) on the line y = 0, z = 1 at every grid step from -1.2 to
// 1.2 m; a potential point at (1.5, 0, 1) seen head on from that line; the
// vehicle at (0, 0, 1), the goal 4 m above it.
struct KeyframeLineScene {
  FakeEvaluator ev;
  std::vector<Eigen::Vector3d> line;
  Map map;
  Rigid3d current = kG.HorizontalPose({0, 0, 1}, 0.0);
  Rigid3d goal = kG.HorizontalPose({0, 0, 5}, 0.0);
  KeyframeLineScene() {
    ev.half_fov = 0.5;
    ev.points = {{{1.5, 0, 1}, 1.0}};
    for (int i = -4; i <= 4; ++i) line.emplace_back(0.3 * i, 0, 1);
    map = MapWithKeyframes(line);
  }
};

TEST(Planner, ExplorationGoesWhereTheSlamTakesANewKeyframe) {
  const OccupancyMap& occ = SharedOpenSpace();
  const KeyframeLineScene scene;
  const FakeEvaluator& ev = scene.ev;
  const std::vector<Eigen::Vector3d>& line = scene.line;
  const Map& map = scene.map;
  const Rigid3d current = scene.current, goal = scene.goal;

  // The paper's rule: the best likelihood is on the line, at a keyframe.
  const PlanResult paper =
      Planner(map, ev, occ, PlannerOptions()).Plan(current, goal, PlanMode::kExploration);
  ASSERT_EQ(paper.status, PlanStatus::kOk);
  EXPECT_NEAR(paper.likelihood, 1.0, 1e-12);
  EXPECT_NEAR(paper.world_from_cam.translation.y(), 0.0, 1e-9);
  EXPECT_NEAR(paper.world_from_cam.translation.z(), 1.0, 1e-9);

  PlannerOptions o;
  o.exploration_keyframe_distance = 0.4;
  o.exploration_keyframe_angle = 15.0 * M_PI / 180.0;
  const PlanResult r = Planner(map, ev, occ, o).Plan(current, goal, PlanMode::kExploration);
  ASSERT_EQ(r.status, PlanStatus::kOk);
  EXPECT_EQ(r.mode, PlanMode::kExploration);
  // Away from every keyframe (more than 0.4 m, or turned by more than 15 deg),
  // still seeing the point, so with a smaller likelihood.
  double nearest = 1e9;
  for (const auto& c : line) nearest = std::min(nearest, (c - r.world_from_cam.translation).norm());
  EXPECT_TRUE(nearest > 0.4 || std::abs(r.state[3]) > 15.0 * M_PI / 180.0)
      << "nearest keyframe " << nearest << " m, yaw " << r.state[3];
  EXPECT_GT(r.likelihood, 0.0);
  EXPECT_LT(r.likelihood, 1.0);
  EXPECT_EQ(r.reason.find("no new keyframe"), std::string::npos) << r.reason;

  // Keyframes at every grid position and an angle rule that never passes: no
  // candidate gives a new keyframe, so the rule yields to the paper's choice.
  std::vector<Eigen::Vector3d> everywhere;
  for (int i = -4; i <= 4; ++i)
    for (int j = -4; j <= 4; ++j)
      for (int k = -4; k <= 4; ++k) everywhere.emplace_back(0.3 * i, 0.3 * j, 1 + 0.3 * k);
  const Map full = MapWithKeyframes(everywhere);
  o.exploration_keyframe_angle = M_PI;
  const PlanResult f = Planner(full, ev, occ, o).Plan(current, goal, PlanMode::kExploration);
  const PlanResult fp =
      Planner(full, ev, occ, PlannerOptions()).Plan(current, goal, PlanMode::kExploration);
  ASSERT_EQ(f.status, PlanStatus::kOk);
  ASSERT_EQ(fp.status, PlanStatus::kOk);
  EXPECT_MATRIX_NEAR(f.world_from_cam.translation, fp.world_from_cam.translation, 1e-12);
  EXPECT_NEAR(f.state[3], fp.state[3], 1e-12);
  EXPECT_NE(f.reason.find("no new keyframe"), std::string::npos) << f.reason;
}

// Exploration reach: keyframes at every position of the grid (+-1.2 m) and
// an angle rule that never passes, so no grid candidate gives a new
// keyframe; a potential point at (1.5, 0, 1).
TEST(Planner, ExplorationReachSearchesAWiderGridForANewKeyframe) {
  const OccupancyMap& occ = SharedOpenSpace();
  FakeEvaluator ev;
  ev.half_fov = 0.5;
  ev.points = {{{1.5, 0, 1}, 1.0}};
  std::vector<Eigen::Vector3d> everywhere;
  for (int i = -4; i <= 4; ++i)
    for (int j = -4; j <= 4; ++j)
      for (int k = -4; k <= 4; ++k) everywhere.emplace_back(0.3 * i, 0.3 * j, 1 + 0.3 * k);
  const Map full = MapWithKeyframes(everywhere);
  const Rigid3d current = kG.HorizontalPose({0, 0, 1}, 0.0);
  const Rigid3d goal = kG.HorizontalPose({0, 0, 5}, 0.0);
  PlannerOptions o;
  o.exploration_keyframe_distance = 0.4;
  o.exploration_keyframe_angle = M_PI;
  const PlanResult off = Planner(full, ev, occ, o).Plan(current, goal, PlanMode::kExploration);
  ASSERT_EQ(off.status, PlanStatus::kOk);
  EXPECT_FALSE(off.wide_exploration);
  EXPECT_NE(off.reason.find("no new keyframe"), std::string::npos) << off.reason;
  EXPECT_EQ(off.reason.find("reach"), std::string::npos) << off.reason;

  // Grid x2 (0.6 m steps to 2.4 m): the point is seen head on (L = 1, the
  // most one point of weight 1 gives) from (-1.8, 0, 1) and (-2.4, 0, 1) at
  // yaw 0, 0.6 m and 1.2 m beyond the last keyframe; the nearer to the goal
  // (4.39 m against 4.67 m) wins the tie.
  o.exploration_reach = 2.0;
  const PlanResult r = Planner(full, ev, occ, o).Plan(current, goal, PlanMode::kExploration);
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.reason;
  EXPECT_EQ(r.mode, PlanMode::kExploration);
  EXPECT_TRUE(r.wide_exploration);
  EXPECT_MATRIX_NEAR(r.world_from_cam.translation, Eigen::Vector3d(-1.8, 0, 1), 1e-9);
  EXPECT_NEAR(r.state[3], 0.0, 1e-9);
  EXPECT_NEAR(r.likelihood, 1.0, 1e-12);
  EXPECT_NE(r.reason.find("no feasible grid candidate gives a new keyframe; reach (grid x2)"),
            std::string::npos)
      << r.reason;

  // Free space only to 1.5 m from the vehicle: every candidate of the wider
  // grid beyond the grid's range, (9^3 - 5^3) positions x 7 yaws = 4228, is
  // in unknown space; the choice is the one without the reach.
  OccupancyMap small;
  small.CarveFreeCuboid(kG.HorizontalPose({0, 0, 1}, 0.0), kG, Eigen::Vector3d(3, 3, 3));
  PlannerOptions no_reach = o;
  no_reach.exploration_reach = 0.0;
  const PlanResult n = Planner(full, ev, small, o).Plan(current, goal, PlanMode::kExploration);
  const PlanResult nr =
      Planner(full, ev, small, no_reach).Plan(current, goal, PlanMode::kExploration);
  ASSERT_EQ(n.status, PlanStatus::kOk);
  ASSERT_EQ(nr.status, PlanStatus::kOk);
  EXPECT_FALSE(n.wide_exploration);
  EXPECT_MATRIX_NEAR(n.world_from_cam.translation, nr.world_from_cam.translation, 1e-12);
  EXPECT_NE(n.reason.find("reach (grid x2): none of 4228 candidates (4228 unsafe or visited"),
            std::string::npos)
      << n.reason;

  PlannerOptions bad;
  bad.exploration_reach = 1.0;
  EXPECT_NE(bad.Check().find("exploration_reach"), std::string::npos);
  bad.exploration_reach = -2.0;
  EXPECT_NE(bad.Check().find("exploration_reach"), std::string::npos);
}

// Goal-space exploration: the goal's ball lies in unknown space (free
// space ends at x = 0.4), so goal striving has no candidate, and the
// potential points behind the goal's unknown cells, then the views of those
// cells, choose the exploration destination instead of the paper's mask.
struct UnknownGoalScene {
  OccupancyMap occ;
  FakeEvaluator ev;
  Map map = MapWithKeyframes({{0, 0, 1}});
  Rigid3d current = kG.HorizontalPose({0, 0, 1}, 0.0);
  Rigid3d goal = kG.HorizontalPose({0.95, 0, 1}, 0.0);
  UnknownGoalScene() {
    // Free: cell centres x in [-3, 0.4], |y| <= 3.5, z in [-0.8, 2.8].
    occ.CarveFreeCuboid(kG.HorizontalPose({-1.3, 0, 1}, 0.0), kG, Eigen::Vector3d(3.4, 7, 3.6));
    // Bad localization beyond x = 0.5: the paper's mask is what the path's
    // poses there see.
    ev.quality = [](const Eigen::Vector3d& c) { return c.x() > 0.5 ? 0.2 : 1.0; };
    // A: behind the goal, its ray from (0, 0, 1) through the goal's cells;
    // C: heavier, seen from the same path, its ray along y = 2.5.
    ev.points = {{{3, 0, 1}, 1.0}, {{3, 2.5, 1}, 10.0}};
    ev.SetSources({{0, 0, 1}, {-2, 2.5, 1}});
  }
};

// The unknown cells whose box touches the ball B(centre, r), counted here
// from the cell boxes.
std::vector<Eigen::Vector3d> UnknownCellsTouching(const OccupancyMap& occ,
                                                  const Eigen::Vector3d& centre, double r) {
  std::vector<Eigen::Vector3d> out;
  for (int i = -20; i <= 40; ++i)
    for (int j = -20; j <= 20; ++j)
      for (int k = -10; k <= 30; ++k) {
        const Eigen::Vector3d lo(0.1 * i, 0.1 * j, 0.1 * k);
        double d2 = 0;
        for (int a = 0; a < 3; ++a) {
          const double v = std::max({lo[a] - centre[a], 0.0, centre[a] - lo[a] - 0.1});
          d2 += v * v;
        }
        const Eigen::Vector3d mid = lo + Eigen::Vector3d::Constant(0.05);
        if (d2 <= r * r && !occ.IsKnown(mid)) out.push_back(mid);
      }
  return out;
}

TEST(Planner, GoalSpaceExplorationLooksBehindTheGoalsUnknownCells) {
  const UnknownGoalScene scene;
  const OccupancyMap& occ = scene.occ;
  const FakeEvaluator& ev = scene.ev;
  const auto unknown = UnknownCellsTouching(occ, {0.95, 0, 1}, 0.3);
  ASSERT_GT(unknown.size(), 50u);

  const PlanResult paper = Planner(scene.map, ev, occ, PlannerOptions()).Plan(scene.current, scene.goal);
  ASSERT_EQ(paper.status, PlanStatus::kOk);
  ASSERT_EQ(paper.mode, PlanMode::kExploration);
  EXPECT_EQ(paper.mask_size, 2u);
  EXPECT_EQ(paper.goal_space_cells, 0u);

  PlannerOptions o;
  o.goal_space_exploration = true;
  const PlanResult r = Planner(scene.map, ev, occ, o).Plan(scene.current, scene.goal);
  ASSERT_EQ(r.status, PlanStatus::kOk);
  EXPECT_EQ(r.mode, PlanMode::kExploration);
  EXPECT_EQ(r.goal_space_cells, unknown.size());
  EXPECT_EQ(r.goal_space_points, 1u);  // A only
  EXPECT_NE(r.reason.find("goal-space exploration"), std::string::npos) << r.reason;
  // The best safe candidate for A alone, by brute force over the grid; the
  // paper's choice looks toward C instead.
  const std::vector<uint8_t> only_a = {1, 0};
  double best = -1;
  for (const auto& s : CandidateGrid(StateOf(kG, scene.current), CandidateGridOptions())) {
    const Rigid3d pose = PoseOf(kG, s);
    if (occ.CollisionProbability(pose.translation) > 0.4 + 1e-6) continue;
    if (ev.quality(pose.translation) < 0.35) continue;
    if ((pose.translation - scene.current.translation).norm() < 0.15 && std::abs(s[3]) < 0.1)
      continue;  // exploration moves
    best = std::max(best, ev.Likelihood(pose.Inverse(), &only_a));
  }
  EXPECT_NEAR(r.likelihood, best, 1e-12);
  EXPECT_NEAR(ev.Likelihood(r.world_from_cam.Inverse(), &only_a), best, 1e-12);
  EXPECT_GT(best, 0.9);
  EXPECT_LT(ev.Likelihood(paper.world_from_cam.Inverse(), &only_a), best - 0.05);

  // Farther from the goal than goal_space_distance: the paper's choice.
  o.goal_space_distance = 0.9;
  const PlanResult far = Planner(scene.map, ev, occ, o).Plan(scene.current, scene.goal);
  EXPECT_EQ(far.goal_space_cells, 0u);
  EXPECT_MATRIX_NEAR(far.world_from_cam.translation, paper.world_from_cam.translation, 1e-12);
  EXPECT_NEAR(far.state[3], paper.state[3], 1e-12);
}

TEST(Planner, GoalSpaceExplorationWithoutPointsBehindGoesWhereItSeesTheCells) {
  UnknownGoalScene scene;
  scene.ev.points.resize(1);  // C only: nothing lies behind the goal
  scene.ev.points[0] = {{3, 2.5, 1}, 10.0};
  scene.ev.SetSources({{-2, 2.5, 1}});
  const OccupancyMap& occ = scene.occ;
  const auto unknown = UnknownCellsTouching(occ, {0.95, 0, 1}, 0.3);
  PlannerOptions o;
  o.goal_space_exploration = true;
  const PlanResult r = Planner(scene.map, scene.ev, occ, o).Plan(scene.current, scene.goal);
  ASSERT_EQ(r.status, PlanStatus::kOk);
  EXPECT_EQ(r.mode, PlanMode::kExploration);
  EXPECT_EQ(r.goal_space_points, 0u);
  EXPECT_NE(r.reason.find("no potential point behind them"), std::string::npos) << r.reason;
  // Cells in view of a pose: in front, in the 640 x 360 image (f = 500),
  // within 4 m.
  auto in_view = [&](const Rigid3d& world_from_cam) {
    int n = 0;
    for (const auto& x : unknown) {
      const Eigen::Vector3d p = world_from_cam.Inverse() * x;
      if (p.z() <= 0 || p.norm() > 4.0) continue;
      const double u = 500 * p.x() / p.z() + 320, v = 500 * p.y() / p.z() + 180;
      n += u >= 0 && u < 640 && v >= 0 && v < 360;
    }
    return n;
  };
  int best = -1;
  for (const auto& s : CandidateGrid(StateOf(kG, scene.current), CandidateGridOptions())) {
    const Rigid3d pose = PoseOf(kG, s);
    if (occ.CollisionProbability(pose.translation) > 0.4 + 1e-6) continue;
    if (scene.ev.quality(pose.translation) < 0.35) continue;
    if ((pose.translation - scene.current.translation).norm() < 0.15 && std::abs(s[3]) < 0.1)
      continue;
    best = std::max(best, in_view(pose));
  }
  EXPECT_EQ(best, int(unknown.size()));  // some pose sees all of them
  EXPECT_EQ(in_view(r.world_from_cam), best);
  EXPECT_NE(r.reason.find(std::to_string(best) + " of them in view"), std::string::npos) << r.reason;
  // Without the option, the paper's view toward C sees fewer of them.
  const PlanResult paper =
      Planner(scene.map, scene.ev, occ, PlannerOptions()).Plan(scene.current, scene.goal);
  ASSERT_EQ(paper.status, PlanStatus::kOk);
  EXPECT_LT(in_view(paper.world_from_cam), best);
}

// Exploration memory: a destination already reached is not chosen again (nor
// its neighbourhood, half a grid step / half a yaw step), with or without
// refinement; the next best is. Bad poses are one clear error.
TEST(Planner, ExplorationMemorySkipsTheDestinationsAlreadyReached) {
  const OccupancyMap& occ = SharedOpenSpace();
  const KeyframeLineScene scene;
  const FakeEvaluator& ev = scene.ev;
  const Map& map = scene.map;
  const Rigid3d current = scene.current, goal = scene.goal;
  for (RefineAlgorithm refine : {RefineAlgorithm::kNone, RefineAlgorithm::kCobyla}) {
    SCOPED_TRACE(RefineAlgorithmName(refine));
    PlannerOptions o;
    o.refine = refine;
    std::vector<VehicleState> chosen;
    for (int round = 0; round < 3; ++round) {
      const PlanResult r = Planner(map, ev, occ, o).Plan(current, goal, PlanMode::kExploration);
      ASSERT_EQ(r.status, PlanStatus::kOk);
      for (const VehicleState& v : chosen) {
        const bool moves = (r.state.head<3>() - v.head<3>()).norm() >= 0.15 - 1e-9 ||
                           std::abs(WrapAngle(r.state[3] - v[3])) >= 0.1 - 1e-9;
        EXPECT_TRUE(moves) << "round " << round << " went back to " << v.transpose();
      }
      chosen.push_back(r.state);
      o.exploration_visited.push_back(r.world_from_cam);
    }
    // Without the memory the first choice comes back every time.
    const PlanResult again =
        Planner(map, ev, occ, PlannerOptions()).Plan(current, goal, PlanMode::kExploration);
    EXPECT_LT((again.state.head<3>() - chosen[0].head<3>()).norm(), 0.15);
  }
  PlannerOptions bad;
  bad.exploration_visited.push_back(kG.HorizontalPose({std::nan(""), 0, 1}, 0.0));
  try {
    Planner(map, ev, occ, bad);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("exploration_visited"), std::string::npos) << e.what();
  }
}

// Loss memory: goal striving and exploration do not choose a candidate (nor
// a refined state) within 0.3 m and 0.4 rad of a pose where tracking was
// lost; the next best is. Bad poses are one clear error.
TEST(Planner, LossMemoryAvoidsThePosesWhereTrackingWasLost) {
  const OccupancyMap& occ = SharedOpenSpace();
  FakeEvaluator ev;
  const Map map = MapWithKeyframes({{0, 0, 1}});
  const Rigid3d current = kG.HorizontalPose({0, 0, 1}, 0.0);
  const Rigid3d goal = kG.HorizontalPose({5, 0, 1}, 0.0);
  for (RefineAlgorithm refine : {RefineAlgorithm::kNone, RefineAlgorithm::kCobyla}) {
    SCOPED_TRACE(RefineAlgorithmName(refine));
    PlannerOptions o;
    o.refine = refine;
    const PlanResult plain = Planner(map, ev, occ, o).Plan(current, goal);
    ASSERT_EQ(plain.status, PlanStatus::kOk);
    ASSERT_EQ(plain.mode, PlanMode::kGoalStriving);
    o.loss_poses.push_back(plain.world_from_cam);
    const PlanResult r = Planner(map, ev, occ, o).Plan(current, goal);
    ASSERT_EQ(r.status, PlanStatus::kOk);
    EXPECT_EQ(r.mode, PlanMode::kGoalStriving);
    const bool away = (r.state.head<3>() - plain.state.head<3>()).norm() >= 0.3 - 1e-9 ||
                      std::abs(WrapAngle(r.state[3] - plain.state[3])) >= 0.4 - 1e-9;
    EXPECT_TRUE(away) << r.state.transpose() << " vs " << plain.state.transpose();
    // Still the best of the rest: as close to the goal as the grid allows
    // (another yaw at the same position).
    EXPECT_NEAR(r.goal_distance, plain.goal_distance, 1e-9);
    // Exploration too.
    const PlanResult e0 =
        Planner(map, ev, occ, PlannerOptions()).Plan(current, goal, PlanMode::kExploration);
    PlannerOptions oe;
    oe.refine = refine;
    oe.loss_poses.push_back(e0.world_from_cam);
    const PlanResult e = Planner(map, ev, occ, oe).Plan(current, goal, PlanMode::kExploration);
    ASSERT_EQ(e0.status, PlanStatus::kOk);
    ASSERT_EQ(e.status, PlanStatus::kOk);
    EXPECT_TRUE((e.state.head<3>() - e0.state.head<3>()).norm() >= 0.3 - 1e-9 ||
                std::abs(WrapAngle(e.state[3] - e0.state[3])) >= 0.4 - 1e-9)
        << e.state.transpose() << " vs " << e0.state.transpose();
  }
  PlannerOptions bad;
  bad.loss_poses.push_back(kG.HorizontalPose({std::nan(""), 0, 1}, 0.0));
  try {
    Planner(map, ev, occ, bad);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("loss_poses"), std::string::npos) << e.what();
  }
}

TEST(Planner, UnsafeInputsAndTheReachedGoal) {
  const OccupancyMap& occ = SharedWall();
  FakeEvaluator ev;
  const Map map = MapWithKeyframes({{-1, 0, 1}});
  const Planner planner(map, ev, occ, PlannerOptions());
  const Rigid3d here = kG.HorizontalPose({-1, 0, 1}, 0.0);
  EXPECT_THROW(planner.Plan(here, kG.HorizontalPose({0.55, 0, 1}, 0.0)), InputError);
  EXPECT_THROW(planner.Plan(kG.HorizontalPose({0.52, 0.3, 1.2}, 0.0), here), InputError);
  const PlanResult r = planner.Plan(here, kG.HorizontalPose({-1.05, 0, 1}, 0.0));
  EXPECT_EQ(r.status, PlanStatus::kGoalReached);
  EXPECT_MATRIX_NEAR(r.world_from_cam.translation, here.translation, 0.0);
  EXPECT_THROW(Planner(Map(), ev, occ, PlannerOptions()), InputError);

  // Unknown everywhere: nothing is safe, no pose is returned.
  const OccupancyMap unknown;
  const Planner lost(map, ev, unknown, PlannerOptions());
  const PlanResult u = lost.Plan(here, kG.HorizontalPose({3, 0, 1}, 0.0), PlanMode::kGoalStriving);
  EXPECT_EQ(u.status, PlanStatus::kNoSafePose);
  const PlanResult a = lost.Plan(here, kG.HorizontalPose({3, 0, 1}, 0.0));
  EXPECT_EQ(a.mode, PlanMode::kAvoidance);  // unknown = 0.5 > 0.4
  EXPECT_EQ(a.status, PlanStatus::kNoSafePose);
}

TEST(Planner, LazyQualityGivesTheExhaustiveAnswer) {
  const OccupancyMap& occ = SharedWall();
  FakeEvaluator ev;
  ev.quality = [](const Eigen::Vector3d& c) {
    return 0.3 + 0.1 * std::cos(3 * c.y()) + 0.1 * std::sin(2 * c.z());
  };
  ev.points = {{{-3, 1.5, 1}, 1.0}, {{-3, -2.5, 2}, 2.0}};
  const Map map = MapWithKeyframes({{-1, 0, 1}});
  for (PlanMode mode : {PlanMode::kGoalStriving, PlanMode::kExploration}) {
    PlannerOptions lazy, full;
    full.record_rejections = true;
    const Rigid3d current = kG.HorizontalPose({-1, 0, 1}, 0.3);
    const Rigid3d goal = kG.HorizontalPose({-4, 1, 1.5}, 0.0);
    const PlanResult a = Planner(map, ev, occ, lazy).Plan(current, goal, mode);
    const PlanResult b = Planner(map, ev, occ, full).Plan(current, goal, mode);
    ASSERT_EQ(a.status, PlanStatus::kOk) << a.reason;
    EXPECT_EQ(a.mode, mode);
    EXPECT_LT(a.quality_evaluations, b.quality_evaluations);
    EXPECT_MATRIX_NEAR(a.state, b.state, 0.0);
    ASSERT_EQ(a.top.size(), b.top.size());
    for (size_t i = 0; i < a.top.size(); ++i) {
      EXPECT_MATRIX_NEAR(a.top[i].state, b.top[i].state, 0.0);
      EXPECT_EQ(a.top[i].rejection, b.top[i].rejection);
    }
  }
}

class RefineTest : public ::testing::TestWithParam<RefineAlgorithm> {};

TEST_P(RefineTest, NeverWorseThanTheGridAndRespectsTheConstraints) {
  const OccupancyMap& occ = SharedOpenSpace();
  FakeEvaluator ev;
  const Map map = MapWithKeyframes({{0, 0, 1}});
  const Rigid3d current = kG.HorizontalPose({0, 0, 1}, 0.0);
  const Rigid3d goal = kG.HorizontalPose({3, 1.0, 1}, 0.0);
  PlannerOptions o;
  const double grid_d = std::sqrt(1.8 * 1.8 + 0.1 * 0.1);  // (1.2, 0.9, 1)
  const PlanResult grid = Planner(map, ev, occ, o).Plan(current, goal);
  EXPECT_NEAR(grid.goal_distance, grid_d, 1e-9);
  o.refine = GetParam();
  o.refine_max_evaluations = 200;
  const PlanResult r = Planner(map, ev, occ, o).Plan(current, goal);
  EXPECT_EQ(r.mode, PlanMode::kGoalStriving);
  EXPECT_GE(r.refined_gain, 0.0);
  EXPECT_NEAR(r.goal_distance, grid_d - r.refined_gain, 1e-9);
  // The box optimum is (1.2, 1.0, 1.0) at distance 1.8: every algorithm gets
  // at least half of the available gain grid_d - 1.8 = 0.00278 m.
  EXPECT_GE(r.goal_distance, 1.8 - 1e-9);
  EXPECT_GT(r.refined_gain, 0.5 * (grid_d - 1.8));
  EXPECT_GT(r.refine_evaluations, 1);
  EXPECT_LE(r.world_from_cam.translation.x(), 1.2 + 1e-9);

  // Quality drops for y > 0.95: the refined pose must stay at y <= 0.95.
  ev.quality = [](const Eigen::Vector3d& c) { return c.y() > 0.95 ? 0.2 : 1.0; };
  const PlanResult c = Planner(map, ev, occ, o).Plan(current, goal);
  EXPECT_GE(c.quality, 0.35);
  EXPECT_LE(c.world_from_cam.translation.y(), 0.95);
  EXPECT_GE(c.refined_gain, 0.0);
  EXPECT_NEAR(c.goal_distance, grid_d - c.refined_gain, 1e-9);
  EXPECT_LE(c.collision, 0.4 + 1e-6);
  std::cerr << RefineAlgorithmName(GetParam()) << ": gain " << r.refined_gain << " ("
            << r.refine_evaluations << " evaluations), constrained gain " << c.refined_gain
            << "\n";
}

INSTANTIATE_TEST_SUITE_P(Algorithms, RefineTest,
                         ::testing::Values(RefineAlgorithm::kCobyla, RefineAlgorithm::kBobyqa,
                                           RefineAlgorithm::kNelderMead,
                                           RefineAlgorithm::kSbplx),
                         [](const auto& info) { return RefineAlgorithmName(info.param); });

TEST(PlannerNames, RoundTrip) {
  for (const char* n : {"auto", "goal", "explore", "improve", "avoid"}) {
    ASSERT_TRUE(PlanModeFromName(n));
    EXPECT_EQ(PlanModeName(*PlanModeFromName(n)), n);
  }
  for (const char* n : {"none", "cobyla", "bobyqa", "neldermead", "sbplx"}) {
    ASSERT_TRUE(RefineAlgorithmFromName(n));
    EXPECT_EQ(RefineAlgorithmName(*RefineAlgorithmFromName(n)), n);
  }
  EXPECT_FALSE(PlanModeFromName("fly"));
}

}  // namespace
}  // namespace amloc
