// End-to-end: `amloc octomap` and `amloc plan` on a synthetic room snapshot.
#include <filesystem>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/map/map_io.h"
#include "amloc/map/pose_io.h"
#include "amloc/occupancy/occupancy_map.h"
#include "common/test_util.h"

namespace amloc {
namespace {

using amloc::testing::RunAmloc;
using amloc::testing::TempDir;

class PlanCli : public ::testing::Test {
 protected:
  void SetUp() override {
    map_path_ = dir_.File("room.amap");
    const auto r = RunAmloc("map synth --seed 3 -o " + map_path_);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    map_ = ReadMap(map_path_);
    // The third keyframe (by id), world_from_cam.
    auto it = map_.keyframes().begin();
    std::advance(it, 2);
    current_ = it->second.cam_from_world.Inverse();
  }
  std::string PoseArg(const Rigid3d& p) const { return FormatPoseString(p); }
  Rigid3d Shifted(const Eigen::Vector3d& d) const {
    Rigid3d p = current_;
    p.translation += d;
    return p;
  }

  TempDir dir_;
  std::string map_path_;
  Map map_;
  Rigid3d current_;
};

TEST_F(PlanCli, OctomapWritesTheTreeAndPrintsStatistics) {
  const std::string bt = dir_.File("room.bt");
  const auto r = RunAmloc("octomap " + map_path_ + " -o " + bt + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["keyframes"].get<size_t>(), map_.keyframes().size());
  EXPECT_EQ(j["rays"].get<size_t>(), map_.NumObservations());
  EXPECT_GT(j["occupied_leaves"].get<size_t>(), 0u);
  EXPECT_GT(j["free_volume_m3"].get<double>(), 1.2 * 1.6 * 2.0 * 0.9);
  EXPECT_DOUBLE_EQ(j["resolution"].get<double>(), 0.1);
  ASSERT_TRUE(std::filesystem::exists(bt));
  // The file is a real OctoMap: map points are occupied in it.
  const OccupancyMap back = OccupancyMap::ReadBinary(bt);
  size_t occupied = 0;
  for (const auto& [id, p] : map_.points()) occupied += back.IsOccupied(p.xyz);
  EXPECT_GT(occupied, map_.points().size() * 9 / 10);

  const auto text = RunAmloc("octomap " + map_path_);
  EXPECT_EQ(text.exit_code, 0);
  EXPECT_NE(text.out.find("occupied"), std::string::npos);
}

TEST_F(PlanCli, OctomapViewCarvingFreesMoreSpaceAndCountsIt) {
  const auto rays = RunAmloc("octomap " + map_path_ + " --json");
  ASSERT_EQ(rays.exit_code, 0) << rays.err;
  const auto a = nlohmann::json::parse(rays.out);
  EXPECT_EQ(a["view_carved_cells"], 0);
  const auto carved = RunAmloc("octomap " + map_path_ + " --view-carving --json");
  ASSERT_EQ(carved.exit_code, 0) << carved.err;
  const auto b = nlohmann::json::parse(carved.out);
  EXPECT_GT(b["view_triangles"].get<size_t>(), 0u);
  EXPECT_GT(b["view_carved_cells"].get<size_t>(), 0u);
  EXPECT_GT(b["free_volume_m3"].get<double>(), a["free_volume_m3"].get<double>());
  EXPECT_EQ(b["rays"], a["rays"]);
  const auto bad = RunAmloc("octomap " + map_path_ + " --view-carving --view-carving-depth-ratio 0.5");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--view-carving-depth-ratio"), std::string::npos) << bad.err;
  const auto orphan = RunAmloc("octomap " + map_path_ + " --view-carving-margin 0.5");
  EXPECT_EQ(orphan.exit_code, 2);
  EXPECT_NE(orphan.err.find("needs --view-carving"), std::string::npos) << orphan.err;
}

TEST_F(PlanCli, PlanPrintsExactlyTheIssuesKeysAndASafePose) {
  const Rigid3d goal = Shifted({2.0, 0.0, 0.0});
  const auto r = RunAmloc("plan " + map_path_ + " --pose " + PoseArg(current_) + " --goal " +
                          PoseArg(goal) + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  std::set<std::string> keys;
  for (const auto& [k, v] : j.items()) keys.insert(k);
  EXPECT_EQ(keys, (std::set<std::string>{"mode", "pose", "quality", "likelihood", "collision",
                                         "goal_distance", "refined_gain",
                                         "candidates_evaluated", "time_ms", "top"}));
  const std::set<std::string> modes = {"goal", "explore", "improve", "avoid"};
  EXPECT_TRUE(modes.count(j["mode"].get<std::string>()));
  ASSERT_EQ(j["pose"].size(), 7u);
  const Eigen::Vector3d t(j["pose"][0], j["pose"][1], j["pose"][2]);
  const Eigen::Vector4d q(j["pose"][3], j["pose"][4], j["pose"][5], j["pose"][6]);
  EXPECT_NEAR(q.norm(), 1.0, 1e-9);
  // Independently rebuilt free space: the chosen pose is safe.
  const OccupancyMap occ = OccupancyMap::FromMap(map_, OccupancyOptions());
  EXPECT_LE(occ.CollisionProbability(t), 0.4 + 1e-6);
  EXPECT_NEAR(j["collision"].get<double>(), occ.CollisionProbability(t), 1e-9);
  EXPECT_NEAR(j["goal_distance"].get<double>(), (t - goal.translation).norm(), 1e-9);
  EXPECT_GE(j["candidates_evaluated"].get<size_t>(), 1u);
  EXPECT_LE(j["top"].size(), 5u);
  if (j["mode"] == "goal") {
    EXPECT_EQ(j["candidates_evaluated"].get<size_t>(), 5103u);
    EXPECT_LT(j["goal_distance"].get<double>(), 2.0);
    EXPECT_GE(j["quality"].get<double>(), 0.35);
  }
}

TEST_F(PlanCli, QualitySourceSwapsTheQualityForACriterionScore) {
  // docs/planning.md: a criterion source replaces Q by a score clamped to
  // [0, 1]; on this room the paper's Q of the chosen pose is below 1 while the
  // calibrated D-opt score of the well-observed poses saturates.
  const Rigid3d goal = Shifted({2.0, 0.0, 0.0});
  const std::string base = "plan " + map_path_ + " --pose " + PoseArg(current_) + " --goal " +
                           PoseArg(goal) + " --mode goal --threads 1 --json";
  const auto paper = RunAmloc(base);
  const auto dopt = RunAmloc(base + " --quality-source d-opt");
  ASSERT_EQ(paper.exit_code, 0) << paper.err;
  ASSERT_EQ(dopt.exit_code, 0) << dopt.err;
  const auto jp = nlohmann::json::parse(paper.out), jd = nlohmann::json::parse(dopt.out);
  EXPECT_LT(jp["quality"].get<double>(), 1.0);
  EXPECT_GE(jd["quality"].get<double>(), 0.0);
  EXPECT_LE(jd["quality"].get<double>(), 1.0);
  EXPECT_NE(jp["quality"].get<double>(), jd["quality"].get<double>());
  const auto bad = RunAmloc(base + " --quality-source x");
  EXPECT_EQ(bad.exit_code, 2);
}

TEST_F(PlanCli, RefineExplainAndForcedModes) {
  const Rigid3d goal = Shifted({1.5, 0.4, 0.1});
  const std::string base =
      "plan " + map_path_ + " --pose " + PoseArg(current_) + " --goal " + PoseArg(goal);
  const auto r = RunAmloc(base + " --mode goal --refine cobyla --json");
  if (r.exit_code == 0) {
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_GE(j["refined_gain"].get<double>(), 0.0);
    EXPECT_EQ(j["mode"], "goal");
  } else {
    EXPECT_EQ(r.exit_code, 4) << r.err;  // no safe pose is the only other outcome
  }
  const auto e = RunAmloc(base + " --mode goal --explain");
  EXPECT_TRUE(e.exit_code == 0 || e.exit_code == 4) << e.err;
  EXPECT_NE((e.out + e.err).find("rejected candidates:"), std::string::npos);
  const auto x = RunAmloc(base + " --mode explore --json");
  if (x.exit_code == 0) {
    EXPECT_EQ(nlohmann::json::parse(x.out)["mode"], "explore");
  }
  const auto a = RunAmloc(base + " --mode avoid --json");
  ASSERT_EQ(a.exit_code, 0) << a.err;  // every keyframe pose is free (the vehicle was there)
  EXPECT_EQ(nlohmann::json::parse(a.out)["mode"], "avoid");
}

// --free-subcells: the chosen pose is safe in an independently built
// OctoMap with the sub-cell masks; with a .bt file (no masks) it is refused
// with one line and no output.
TEST_F(PlanCli, FreeSubcellsPlansOnTheMasksAndRefusesABtFile) {
  const Rigid3d goal = Shifted({2.0, 0.0, 0.0});
  const auto r = RunAmloc("plan " + map_path_ + " --pose " + PoseArg(current_) + " --goal " +
                          PoseArg(goal) + " --free-subcells --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const Eigen::Vector3d t(j["pose"][0], j["pose"][1], j["pose"][2]);
  OccupancyOptions oo;
  oo.free_subcells = true;
  const OccupancyMap occ = OccupancyMap::FromMap(map_, oo);
  EXPECT_LE(occ.CollisionProbability(t), 0.4 + 1e-6);
  EXPECT_NEAR(j["collision"].get<double>(), occ.CollisionProbability(t), 1e-9);

  const std::string bt = dir_.File("room.bt");
  ASSERT_EQ(RunAmloc("octomap " + map_path_ + " -o " + bt).exit_code, 0);
  const auto b = RunAmloc("plan " + map_path_ + " --pose " + PoseArg(current_) + " --goal " +
                          PoseArg(goal) + " --free-subcells --octomap " + bt);
  EXPECT_EQ(b.exit_code, 2);
  EXPECT_TRUE(b.out.empty());
  EXPECT_NE(b.err.find("--free-subcells"), std::string::npos) << b.err;
  EXPECT_NE(b.err.find("sub-cell masks"), std::string::npos) << b.err;
}

TEST_F(PlanCli, UnsafeOrEmptyInputsFailClearly) {
  // A goal at a wall point: inside an obstacle.
  const Eigen::Vector3d wall = map_.points().begin()->second.xyz;
  Rigid3d goal = current_;
  goal.translation = wall;
  const auto g = RunAmloc("plan " + map_path_ + " --pose " + PoseArg(current_) + " --goal " +
                          PoseArg(goal));
  EXPECT_EQ(g.exit_code, 2);
  EXPECT_NE(g.err.find("obstacle"), std::string::npos) << g.err;
  EXPECT_TRUE(g.out.empty());
  const auto p = RunAmloc("plan " + map_path_ + " --pose " + PoseArg(goal) + " --goal " +
                          PoseArg(current_));
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("occupied"), std::string::npos) << p.err;

  // A map without points.
  Map empty;
  empty.AddCamera(map_.cameras().begin()->second);
  Keyframe kf;
  kf.id = 1;
  kf.camera_id = map_.cameras().begin()->first;
  empty.AddKeyframe(kf);
  const std::string empty_path = dir_.File("empty.amap");
  WriteMap(empty, empty_path, MapFormat::kNative);
  const auto e = RunAmloc("plan " + empty_path + " --pose " + PoseArg(current_) + " --goal " +
                          PoseArg(current_));
  EXPECT_EQ(e.exit_code, 2);
  EXPECT_NE(e.err.find("no points"), std::string::npos) << e.err;
  const auto o = RunAmloc("octomap " + empty_path + " --no-initial-free --json");
  EXPECT_EQ(o.exit_code, 0) << o.err;  // a tree with just the keyframe ball
  const auto bad = RunAmloc("plan " + map_path_ + " --pose 0,0,1,2,0,0,0 --goal " +
                            PoseArg(current_));
  EXPECT_EQ(bad.exit_code, 2);
}

}  // namespace
}  // namespace amloc
