// `amloc demo` end to end: the main job on the embedded default.
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/test_util.h"

namespace amloc {
namespace {

TEST(DemoCli, RunsOnEmbeddedDefaultAndWritesResults) {
  testing::TempDir dir;
  const auto r = testing::RunAmloc("demo --json -o '" + dir.File("demo") + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  // SynthOptions defaults: one camera, six keyframes.
  EXPECT_EQ(j.at("num_cameras").get<int>(), 1);
  EXPECT_EQ(j.at("num_keyframes").get<int>(), 6);
  EXPECT_GT(j.at("num_points").get<int>(), 0);
  EXPECT_EQ(j.at("format").get<std::string>(), "native");
  EXPECT_TRUE(std::filesystem::exists(dir.File("demo/room.amap")));
  // The results file holds the same document.
  const auto file = nlohmann::json::parse(testing::ReadFile(dir.File("demo/demo.json")));
  EXPECT_EQ(file.at("num_points"), j.at("num_points"));
  // Facing the mapped wall the view is well localised; turned around (180 deg)
  // every map point is behind the camera, so the quality is exactly 0.
  const auto& sweep = j.at("yaw_sweep");
  ASSERT_GE(sweep.size(), 2u);
  EXPECT_EQ(sweep.front().at("yaw_deg").get<double>(), 0.0);
  EXPECT_GT(sweep.front().at("quality").get<double>(), 0.35);
  EXPECT_EQ(sweep.back().at("yaw_deg").get<double>(), 180.0);
  EXPECT_EQ(sweep.back().at("visible_points").get<int>(), 0);
  EXPECT_EQ(sweep.back().at("quality").get<double>(), 0.0);
  EXPECT_TRUE(j.at("plan").at("status_ok").get<bool>());
  // The short simulated flight in `stairs` (two built-in goals) reaches both
  // goals without a collision and leaves its report beside the snapshot.
  const auto& flight = j.at("flight");
  EXPECT_TRUE(flight.at("success").get<bool>()) << flight.dump();
  EXPECT_EQ(flight.at("goals_total").get<int>(), 2);
  EXPECT_EQ(flight.at("goals_reached").get<int>(), 2);
  EXPECT_EQ(flight.at("collisions").get<int>(), 0);
  EXPECT_GT(flight.at("map_points").get<int>(), 0);
  EXPECT_TRUE(std::filesystem::exists(dir.File("demo/flight/report.json")));
}

TEST(DemoCli, SameSeedSameNumbers) {
  testing::TempDir dir;
  const auto a = testing::RunAmloc("demo --json --seed 3 -o '" + dir.File("a") + "'");
  const auto b = testing::RunAmloc("demo --json --seed 3 -o '" + dir.File("b") + "'");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const auto ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  EXPECT_EQ(ja.at("num_points"), jb.at("num_points"));
  EXPECT_EQ(ja.at("yaw_sweep"), jb.at("yaw_sweep"));
  EXPECT_EQ(ja.at("plan").at("pose"), jb.at("plan").at("pose"));
  for (const char* key : {"success", "goals_reached", "duration_s", "map_points",
                          "exploration_entries", "localization_losses"}) {
    EXPECT_EQ(ja.at("flight").at(key), jb.at("flight").at(key)) << key;
  }
}

TEST(DemoCli, UnwritableOutputIsOneLineExit2) {
  const auto r = testing::RunAmloc("demo -o /proc/amloc-cannot-write");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("amloc: error:"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace amloc
