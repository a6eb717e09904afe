// `amloc view` and `amloc render-figure` end to end.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/map/map_io.h"
#include "amloc/viz/figure.h"
#include "amloc/viz/viewer.h"
#include "common/test_util.h"

namespace amloc::viz {
namespace {

using amloc::testing::ReadFile;
using amloc::testing::RunAmloc;
using amloc::testing::TempDir;
namespace fs = std::filesystem;

constexpr const char* kPose = "0,0,1.2,0.5,-0.5,0.5,-0.5";
constexpr const char* kGoal = "3,0,1.2,0.5,-0.5,0.5,-0.5";

class VizCli : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(RunAmloc("map synth --seed 1 -o " + tmp_.File("room.amap")).exit_code, 0);
    // At the middle keyframe looking at the mapped wall, and turned away from it.
    std::ofstream(tmp_.File("poses.csv"))
        << "id,tx,ty,tz,qw,qx,qy,qz\n"
        << "1,0,0,1.2,0.5,-0.5,0.5,-0.5\n"
        << "2,0,0,1.2,0.5,0.5,-0.5,-0.5\n";
  }
  TempDir tmp_;
};

TEST_F(VizCli, ViewWritesThePage) {
  const auto r = RunAmloc("view " + tmp_.File("room.amap") + " --poses " + tmp_.File("poses.csv") +
                          " -o " + tmp_.File("v.html") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const Map map = ReadMap(tmp_.File("room.amap"));
  EXPECT_EQ(j["points"], map.points().size());
  EXPECT_EQ(j["keyframes"], map.keyframes().size());
  EXPECT_EQ(j["poses"], 2);
  EXPECT_EQ(j["score"], "quality");
  const auto scene = nlohmann::json::parse(ExtractSceneJson(ReadFile(tmp_.File("v.html"))));
  ASSERT_EQ(scene["poses"].size(), 2u);
  // Facing the mapped wall localizes better than facing away from it.
  EXPECT_GT(scene["poses"][0]["scores"]["quality"].get<double>(),
            scene["poses"][1]["scores"]["quality"].get<double>());
  EXPECT_EQ(scene["points"]["count"], map.points().size());
}

TEST_F(VizCli, ViewAndFigureOfAPlan) {
  const auto plan = RunAmloc("plan " + tmp_.File("room.amap") + " --pose " + kPose + " --goal " +
                             kGoal + " --json");
  ASSERT_EQ(plan.exit_code, 0) << plan.err;
  std::ofstream(tmp_.File("plan.json")) << plan.out;
  const std::string args = tmp_.File("room.amap") + " --plan " + tmp_.File("plan.json") +
                           " --start " + kPose + " --goal " + kGoal;
  auto r = RunAmloc("view " + args + " -o " + tmp_.File("p.html"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto scene = nlohmann::json::parse(ExtractSceneJson(ReadFile(tmp_.File("p.html"))));
  const auto pj = nlohmann::json::parse(plan.out);
  EXPECT_EQ(scene["plan"]["pose"], pj["pose"]);
  EXPECT_EQ(scene["plan"]["top"].size(), pj["top"].size());
  EXPECT_EQ(scene["plan"]["start"][0], 0.0);

  r = RunAmloc("render-figure " + args + " -o " + tmp_.File("p.png") + " --width 800 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const RgbImage img = ReadImage(tmp_.File("p.png"));
  EXPECT_EQ(img.width, 800);
  // The planned path and chosen pose are drawn: magenta pixels exist.
  size_t magenta = 0;
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) magenta += img.At(x, y) == Rgb{208, 0, 208};
  }
  EXPECT_GT(magenta, 10u);
}

TEST_F(VizCli, BadInputExitsTwoAndWritesNothing) {
  std::ofstream(tmp_.File("bad.csv")) << "id,tx,ty,tz,qw,qx,qy,qz\n1,0,0,1,2,0,0,0\n";
  auto r = RunAmloc("view " + tmp_.File("room.amap") + " --poses " + tmp_.File("bad.csv") +
                    " -o " + tmp_.File("v.html"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("amloc: error:"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_.File("v.html")));
  r = RunAmloc("render-figure " + tmp_.File("room.amap") + " --poses " +
               tmp_.File("poses.csv") + " --score d_opt -o " + tmp_.File("f.png"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("d_opt"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_.File("f.png")));
  r = RunAmloc("view " + tmp_.File("room.amap") + " --three-js /nonexistent.js -o " +
               tmp_.File("v.html"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("libjs-three"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace amloc::viz
