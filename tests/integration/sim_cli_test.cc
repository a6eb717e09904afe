// End-to-end tests of `amloc sim ...`.
#include <cmath>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/sim/render.h"
#include "common/test_util.h"

namespace amloc::testing {
namespace {

TEST(SimCli, WorldDescribesTheLab) {
  const CommandResult r = RunAmloc("sim world --world lab --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["name"], "lab");
  EXPECT_NEAR(j["size"][0].get<double>(), 8.0, 1e-9);
  EXPECT_NEAR(j["size"][1].get<double>(), 6.0, 1e-9);
  EXPECT_NEAR(j["size"][2].get<double>(), 3.0, 1e-9);
  EXPECT_EQ(j["bounds_min"][2].get<double>(), 0.0);
  EXPECT_EQ(j["start_position"], nlohmann::json({0.0, 0.0, 1.2}));
  EXPECT_GT(j["num_landmarks"].get<int>(), 0);
}

TEST(SimCli, RenderWritesImageAndDepthWithClosedFormDepths) {
  TempDir dir;
  const CommandResult r =
      RunAmloc("sim render --world lab --body 0,0,1.2,0 -o " + dir.File("f.png") + " --depth " +
               dir.File("d.png") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["width"], 640);
  EXPECT_EQ(j["height"], 360);
  // The body at (0, 0, 1.2) facing +x, the camera 0.2 m ahead of it at
  // x = 0.2: the far wall x = 4 is fronto-parallel (z = 3.8, the largest
  // depth). The nearest point is the table's y = 1.6 face (x in [1.5, 3.1])
  // seen in the leftmost pixel column (x_n = (0.5 - 320) / 560, world y =
  // -x_n z), at z = 1.6 * 560 / 319.5 = 2.80 (world x = 3.0; the floor's
  // nearest, bottom row, is at 1.2 * 560 / 179.5 = 3.74 m).
  EXPECT_NEAR(j["depth_max_m"].get<double>(), 3.8, 1e-5);
  EXPECT_NEAR(j["depth_min_m"].get<double>(), 1.6 * 560 / 319.5, 1e-4);
  EXPECT_EQ(j["hit_fraction"].get<double>(), 1.0);
  const sim::GrayImage img = sim::ReadGrayImage(dir.File("f.png"));
  EXPECT_EQ(img.width, 640);
  EXPECT_EQ(img.height, 360);
  std::ifstream depth(dir.File("d.png"));
  EXPECT_TRUE(depth.good());
}

TEST(SimCli, FeaturesAndFaultsAreDeterministic) {
  const CommandResult a = RunAmloc("sim features --world lab --body 0,0,1.2,45 --json");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const auto j = nlohmann::json::parse(a.out);
  EXPECT_GT(j["num_landmarks"].get<int>(), 0);
  EXPECT_EQ(j["poses"].size(), 1u);
  const CommandResult f1 = RunAmloc("sim faults --seed 3 --all-on --duration 600 --json");
  const CommandResult f2 = RunAmloc("sim faults --seed 3 --all-on --duration 600 --json");
  ASSERT_EQ(f1.exit_code, 0) << f1.err;
  EXPECT_EQ(f1.out, f2.out);
  EXPECT_EQ(nlohmann::json::parse(f1.out)["frames"], 6000);
}

TEST(SimCli, BadWorldFileIsOneClearError) {
  TempDir dir;
  const std::string path = dir.File("bad.yaml");
  std::ofstream(path) << "format: amloc-world\nversion: 1\nname: x\ntextures: {}\n"
                         "surfaces:\n  - {type: box, min: [0, 0, 0], max: [1, 1, 1], "
                         "texture: missing}\n";
  const CommandResult r = RunAmloc("sim world --world " + path);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(path), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("surfaces[0].texture"), std::string::npos) << r.err;
  const CommandResult bad_body = RunAmloc("sim render --world lab --body 0,0,x,0 -o " +
                                          dir.File("f.png"));
  EXPECT_EQ(bad_body.exit_code, 2);
  EXPECT_NE(bad_body.err.find("--body"), std::string::npos) << bad_body.err;
}

}  // namespace
}  // namespace amloc::testing
