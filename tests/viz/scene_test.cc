#include "amloc/viz/scene.h"

#include <cmath>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/map/synthetic.h"
#include "amloc/viz/inputs.h"
#include "amloc/viz/viewer.h"
#include "common/test_util.h"

namespace amloc::viz {
namespace {

using amloc::testing::TempDir;
using nlohmann::json;

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

// A hand-made map: one PINHOLE camera 100 x 80, fx = fy = 100, cx = 50, cy = 40.
Map SmallMap() {
  Map map;
  map.AddCamera(Camera::Pinhole(1, 100, 80, 100, 100, 50, 40));
  Keyframe kf;
  kf.id = 1;
  kf.camera_id = 1;
  // world_from_cam: centre (1, 2, 3), identity rotation.
  kf.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 2, 3)).Inverse();
  map.AddKeyframe(kf);
  Point3D p;
  p.xyz = Eigen::Vector3d(0.5, -1.0, 4.0);
  p.color << 10, 20, 30;
  map.AddPoint(p);
  p.id = kInvalidPoint3DId;
  p.xyz = Eigen::Vector3d(2.0, 3.0, 5.0);
  p.color << 200, 100, 0;
  map.AddPoint(p);
  map.metadata().source = "small";
  return map;
}

TEST(VizScene, FrustumCornersByHand) {
  const Camera cam = Camera::Pinhole(1, 100, 80, 100, 100, 50, 40);
  // Identity rotation, centre (1, 2, 3), depth 2: corner (0, 0) is
  // (2 (0 - 50) / 100, 2 (0 - 40) / 100, 2) = (-1, -0.8, 2) in the camera.
  const Rigid3d w(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 2, 3));
  const auto f = Frustum(cam, w, 2.0);
  EXPECT_TRUE(f[0].isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_TRUE(f[1].isApprox(Eigen::Vector3d(0, 1.2, 5)));
  EXPECT_TRUE(f[2].isApprox(Eigen::Vector3d(2, 1.2, 5)));
  EXPECT_TRUE(f[3].isApprox(Eigen::Vector3d(2, 2.8, 5)));
  EXPECT_TRUE(f[4].isApprox(Eigen::Vector3d(0, 2.8, 5)));
  // Camera looking along world +x with z up (world_from_cam quaternion
  // 0.5, -0.5, 0.5, -0.5): camera z -> world x, x -> -y, y -> -z.
  const Rigid3d look_x(Eigen::Quaterniond(0.5, -0.5, 0.5, -0.5), Eigen::Vector3d::Zero());
  const auto g = Frustum(cam, look_x, 2.0);
  // (-1, -0.8, 2) in the camera -> (2, 1, 0.8) in the world.
  EXPECT_TRUE(g[1].isApprox(Eigen::Vector3d(2, 1, 0.8))) << g[1].transpose();
}

TEST(VizScene, FromMapAutomaticDepth) {
  const VizScene s = SceneFromMap(SmallMap());
  ASSERT_EQ(s.points.size(), 2u);
  EXPECT_EQ(s.point_colours[1], (Rgb{200, 100, 0}));
  ASSERT_EQ(s.keyframes.size(), 1u);
  // Bounding box of (0.5,-1,4), (2,3,5), (1,2,3): size (1.5, 4, 2), diagonal
  // sqrt(2.25 + 16 + 4) = 4.7170; 4% of it.
  EXPECT_NEAR(s.frustum_depth, 0.04 * std::sqrt(22.25), 1e-12);
  EXPECT_TRUE(s.keyframes[0].frustum[0].isApprox(Eigen::Vector3d(1, 2, 3)));
}

// The page's embedded JSON is the map: every point (id order) with its colour,
// every keyframe centre. Needs no browser and no libjs-three (stand-in scripts).
TEST(VizViewer, EmbeddedJsonEqualsMap) {
  TempDir tmp;
  WriteText(tmp.File("three.js"), "var THREE = {};");
  WriteText(tmp.File("orbit.js"), "THREE.OrbitControls = function () {};");
  ViewerOptions vo;
  vo.three_js = tmp.File("three.js");
  vo.orbit_controls_js = tmp.File("orbit.js");
  SynthOptions so;
  so.num_landmarks = 300;
  Map map = SynthesizeRoom(so).map;
  map.metadata().source = "title with </script> inside";
  const VizScene scene = SceneFromMap(map);
  const std::string html = ViewerHtml(scene, vo);
  // Exactly five script elements close: scene, config, three, controls, viewer.
  size_t closes = 0;
  for (size_t at = html.find("</script>"); at != std::string::npos;
       at = html.find("</script>", at + 1)) {
    ++closes;
  }
  EXPECT_EQ(closes, 5u);
  const json j = json::parse(ExtractSceneJson(html));
  EXPECT_EQ(j["title"], "title with </script> inside");
  ASSERT_EQ(j["points"]["count"].get<size_t>(), map.points().size());
  const auto& xyz = j["points"]["xyz"];
  const auto& rgb = j["points"]["rgb"];
  ASSERT_EQ(xyz.size(), 3 * map.points().size());
  size_t i = 0;
  for (const auto& [id, p] : map.points()) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(xyz[3 * i + k].get<double>(), p.xyz[k]);  // exact round trip
      EXPECT_EQ(rgb[3 * i + k].get<int>(), p.color[k]);
    }
    ++i;
  }
  ASSERT_EQ(j["keyframes"].size(), map.keyframes().size());
  i = 0;
  for (const auto& [id, kf] : map.keyframes()) {
    const auto& k = j["keyframes"][i++];
    EXPECT_EQ(k["id"].get<uint32_t>(), id);
    const Eigen::Vector3d c = kf.Centre();
    for (int d = 0; d < 3; ++d) EXPECT_NEAR(k["frustum"][0][d].get<double>(), c[d], 1e-12);
  }
  EXPECT_TRUE(j["plan"].is_null());
  // The inlined scripts are there verbatim.
  EXPECT_NE(html.find("var THREE = {};"), std::string::npos);
  EXPECT_NE(html.find("THREE.OrbitControls = function () {};"), std::string::npos);
}

TEST(VizViewer, MissingScriptIsInputError) {
  ViewerOptions vo;
  vo.three_js = "/nonexistent/three.min.js";
  EXPECT_THROW(ViewerHtml(SceneFromMap(SmallMap()), vo), InputError);
}

TEST(VizScene, PlanJson) {
  TempDir tmp;
  WriteText(tmp.File("plan.json"), R"({"mode": "goal", "pose": [1, 2, 3, 1, 0, 0, 0],
    "quality": 0.6, "likelihood": 0.1, "collision": 0.2, "goal_distance": 1.5,
    "top": [{"pose": [1, 2, 3, 1, 0, 0, 0], "quality": 0.6, "likelihood": null,
             "collision": 0.2, "goal_distance": 1.5, "keyframe_id": null, "rejection": null},
            {"pose": [0, 0, 1, 0, 1, 0, 0], "quality": 0.3, "collision": 0.1,
             "goal_distance": 2.5}]})");
  const PlanView p = ReadPlanJson(tmp.File("plan.json"));
  EXPECT_EQ(p.mode, "goal");
  EXPECT_TRUE(p.next_world_from_cam.translation.isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_DOUBLE_EQ(p.scores.at("goal_distance"), 1.5);
  ASSERT_EQ(p.top.size(), 2u);
  EXPECT_TRUE(std::isnan(p.top[0].scores.at("likelihood")));
  EXPECT_DOUBLE_EQ(p.top[1].scores.at("quality"), 0.3);
  EXPECT_FALSE(p.start.has_value());

  WriteText(tmp.File("bad.json"), R"({"mode": "goal", "pose": [1, 2, 3]})");
  EXPECT_THROW(ReadPlanJson(tmp.File("bad.json")), InputError);
  WriteText(tmp.File("bad2.json"), R"({"pose": [0, 0, 0, 2, 0, 0, 0]})");  // |q| = 2
  EXPECT_THROW(ReadPlanJson(tmp.File("bad2.json")), InputError);
  WriteText(tmp.File("bad3.json"), "{not json");
  EXPECT_THROW(ReadPlanJson(tmp.File("bad3.json")), InputError);
}

TEST(VizScene, ScoresCsvAndCriteriaJson) {
  TempDir tmp;
  WriteText(tmp.File("s.csv"), "id,d_opt,success\n3,1.5,\n7,-2,0.25\n");
  const auto s = ReadScores(tmp.File("s.csv"));
  ASSERT_EQ(s.size(), 2u);
  EXPECT_DOUBLE_EQ(s.at(3).at("d_opt"), 1.5);
  EXPECT_TRUE(std::isnan(s.at(3).at("success")));
  EXPECT_DOUBLE_EQ(s.at(7).at("success"), 0.25);
  WriteText(tmp.File("bad.csv"), "id,d_opt\n3,abc\n");
  EXPECT_THROW(ReadScores(tmp.File("bad.csv")), InputError);
  WriteText(tmp.File("noid.csv"), "x,d_opt\n3,1\n");
  EXPECT_THROW(ReadScores(tmp.File("noid.csv")), InputError);

  WriteText(tmp.File("c.json"), R"({"map": "m", "poses": [
    {"id": 4, "pose": [1, 0, 0, 1, 0, 0, 0], "quality": 0.5, "t_opt": 3.0, "fisher_status": "ok"}]})");
  std::vector<ScoredPose> poses;
  const auto c = ReadScores(tmp.File("c.json"), &poses);
  EXPECT_DOUBLE_EQ(c.at(4).at("t_opt"), 3.0);
  EXPECT_FALSE(c.at(4).count("fisher_status"));
  ASSERT_EQ(poses.size(), 1u);
  EXPECT_EQ(poses[0].id, 4);
  EXPECT_TRUE(poses[0].world_from_cam.translation.isApprox(Eigen::Vector3d(1, 0, 0)));
}

TEST(VizScene, ChooseScoreRanges) {
  VizScene s;
  ScoredPose a, b;
  a.scores = {{"quality", 0.2}, {"likelihood", 3.0}};
  b.scores = {{"quality", 0.4}, {"likelihood", 5.0}};
  s.poses = {a, b};
  ChooseScore(&s, "quality");
  EXPECT_EQ(s.score_min, 0.0);  // fixed [0, 1] for the quality
  EXPECT_EQ(s.score_max, 1.0);
  ChooseScore(&s, "likelihood");
  EXPECT_EQ(s.score_min, 3.0);  // the data's range otherwise
  EXPECT_EQ(s.score_max, 5.0);
  ChooseScore(&s, "likelihood", 0.0, std::nullopt);
  EXPECT_EQ(s.score_min, 0.0);
  EXPECT_THROW(ChooseScore(&s, "d_opt"), InputError);
  // The colour in the JSON follows the score: likelihood 5 on [0, 5] is green.
  const json j = json::parse(SceneToJson(s));
  EXPECT_EQ(j["poses"][1]["colour"], json::array({0, 200, 0}));
  // 3 on [0, 5]: t = 0.6, 0.2 of the way from yellow to green:
  // (255 - 0.2 * 255, 255 - 0.2 * 55, 0) = (204, 244, 0).
  EXPECT_EQ(j["poses"][0]["colour"], json::array({204, 244, 0}));
}

TEST(VizScene, OccupiedCellOfOneRay) {
  OccupancyOptions oo;
  oo.resolution = 0.1;
  OccupancyMap occ(oo);
  // One ray: the end cell is hit (0.7 > 0.5), the traversed cells are free.
  occ.InsertRay(Eigen::Vector3d(0.01, 0.02, 0.03), Eigen::Vector3d(1.03, 0.52, 0.27));
  TempDir tmp;
  occ.WriteBinary(tmp.File("one.bt"));
  double res = 0;
  const auto cells = ReadOccupiedCells(tmp.File("one.bt"), 1000, &res);
  EXPECT_DOUBLE_EQ(res, 0.1);
  ASSERT_EQ(cells.size(), 1u);
  // floor(p / 0.1) = (10, 5, 2): centre (1.05, 0.55, 0.25), a finest cell.
  EXPECT_TRUE(cells[0].centre.isApprox(Eigen::Vector3d(1.05, 0.55, 0.25), 1e-6))
      << cells[0].centre.transpose();
  EXPECT_NEAR(cells[0].size, 0.1, 1e-9);
  std::ofstream(tmp.File("bad.bt")) << "# Octomap OcTree binary file\nnonsense";
  EXPECT_THROW(ReadOccupiedCells(tmp.File("bad.bt")), InputError);
}

TEST(VizScene, AssembleComputesQualityAndReadsTrajectory) {
  TempDir tmp;
  SynthOptions so;
  so.num_landmarks = 400;
  const Map map = SynthesizeRoom(so).map;
  // A pose at the middle keyframe sees the mapped wall; one at the room's far
  // wall looking at it from 5 cm sees (almost) nothing.
  WriteText(tmp.File("p.csv"),
            "id,tx,ty,tz,qw,qx,qy,qz\n1,0,0,1.2,0.5,-0.5,0.5,-0.5\n2,3.95,0,1.2,0.5,-0.5,0.5,-0.5\n");
  WriteText(tmp.File("t.txt"), "0.0 0 0 1 0 0 0 1\n0.1 1 0 1 0 0 0 1\n0.2 2 0 1 0 0 0 1\n");
  SceneInputs in;
  in.poses_file = tmp.File("p.csv");
  in.trajectory_file = tmp.File("t.txt");
  const VizScene s = AssembleScene(map, in);
  ASSERT_EQ(s.poses.size(), 2u);
  EXPECT_GT(s.poses[0].scores.at("quality"), s.poses[1].scores.at("quality"));
  EXPECT_TRUE(s.poses[0].scores.count("likelihood"));
  EXPECT_EQ(s.score, "quality");
  ASSERT_EQ(s.trajectory.size(), 3u);
  EXPECT_TRUE(s.trajectory[2].isApprox(Eigen::Vector3d(2, 0, 1)));
  in.start_pose = "0,0,1,1,0,0,0";  // without --plan
  EXPECT_THROW(AssembleScene(map, in), InputError);
}

}  // namespace
}  // namespace amloc::viz
