// End-to-end tests of `amloc ba`: summary JSON, output map, covariances,
// local window, bad input (exit 2, one line, no output), BAL input.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/map/map_io.h"
#include "common/test_util.h"

namespace amloc {
namespace {

namespace fs = std::filesystem;
using testing::RunAmloc;

size_t CountLines(const std::string& s) {
  size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

std::string MakeRoom(const testing::TempDir& dir) {
  const std::string map = dir.File("room.amap");
  const auto r = RunAmloc(
      "map synth --seed 2 --keyframes 6 --points 4000 --pixel-noise 0.5 --point-noise 0.05 "
      "--pose-noise-t 0.05 --pose-noise-r 0.01 -o " + map);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return map;
}

TEST(BaCli, GlobalBaWritesMapAndSummary) {
  testing::TempDir dir;
  const std::string map = MakeRoom(dir);
  const std::string out = dir.File("refined.amap");
  const std::string summary = dir.File("ba.json");
  const auto r = RunAmloc("ba " + map + " -o " + out + " --summary " + summary + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"initial_cost", "final_cost", "initial_rmse_px", "final_rmse_px",
                          "iterations", "termination", "solver", "time_s", "num_residuals",
                          "num_parameters", "observations_removed", "points_dropped",
                          "time_phases_s"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["termination"], "CONVERGENCE");
  // --solver auto (the default): a 6-keyframe room has far fewer than 100
  // camera blocks, so Ceres ran DENSE_SCHUR.
  EXPECT_EQ(j["solver"], "DENSE_SCHUR");
  EXPECT_LT(j["final_cost"].get<double>(), j["initial_cost"].get<double>());
  // The noise is 0.5 px per axis: the final RMSE is below 0.5 sqrt(2).
  EXPECT_LT(j["final_rmse_px"].get<double>(), 0.71);
  EXPECT_EQ(nlohmann::json::parse(testing::ReadFile(summary)), j);
  ASSERT_TRUE(fs::exists(out));
  const Map before = ReadMap(map), after = ReadMap(out);
  EXPECT_EQ(after.points().size(), before.points().size());
  EXPECT_EQ(j["num_residuals"].get<size_t>(), 2 * before.NumObservations());
  // The first keyframe is the gauge: unchanged.
  EXPECT_EQ(after.keyframes().begin()->second.cam_from_world.translation,
            before.keyframes().begin()->second.cam_from_world.translation);
}

TEST(BaCli, CovarianceAndLocalWindow) {
  testing::TempDir dir;
  const std::string map = MakeRoom(dir);
  const std::string out = dir.File("refined.amap");
  const auto r = RunAmloc("ba " + map + " -o " + out +
                          " --covariance all --local-window 2 --loss cauchy:2 --threads 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["covariance_status"], "ok");
  EXPECT_EQ(j["num_variable_keyframes"], 2);
  EXPECT_EQ(j["num_pose_covariances"], 2);
  EXPECT_EQ(j["loss"], "cauchy");
  const Map after = ReadMap(out);
  int with_cov = 0;
  for (const auto& [id, p] : after.points()) with_cov += p.covariance.has_value() ? 1 : 0;
  EXPECT_EQ(with_cov, j["num_point_covariances"].get<int>());
  EXPECT_GT(with_cov, 0);
  EXPECT_TRUE(after.keyframes().rbegin()->second.pose_covariance.has_value());
}

TEST(BaCli, BadInputExitsTwoWithOneLineAndNoOutput) {
  testing::TempDir dir;
  const std::string map = MakeRoom(dir);
  const std::string out = dir.File("refined.amap");
  for (const std::string args : {"--loss foo:1", "--loss huber:-1", "--threads 0"}) {
    const auto r = RunAmloc("ba " + map + " -o " + out + " " + args);
    EXPECT_EQ(r.exit_code, 2) << args << ": " << r.err;
    EXPECT_EQ(CountLines(r.err), 1u) << r.err;
    EXPECT_FALSE(fs::exists(out)) << args;
  }
  const auto missing = RunAmloc("ba " + dir.File("nope.amap") + " -o " + out);
  EXPECT_EQ(missing.exit_code, 2) << missing.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST(BaCli, BalProblemReducesTheCost) {
  AMLOC_REQUIRE_DATASET(bal, "bal/problem-49-7776-pre.txt");
  testing::TempDir dir;
  const std::string out = dir.File("ladybug.amap");
  const auto r = RunAmloc("ba " + bal + " -o " + out +
                          " --refine-intrinsics --gauge none --max-iterations 10 --threads 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  // One residual block per observation the reader kept (31843 in the file),
  // except those behind the camera at the start (left out and counted).
  EXPECT_EQ(j["num_residual_blocks"].get<size_t>() +
                j["observations_skipped_behind_camera"].get<size_t>(),
            ReadMap(bal).NumObservations());
  EXPECT_LE(j["num_residual_blocks"].get<int>(), 31843);
  EXPECT_LT(j["final_cost"].get<double>(), 0.05 * j["initial_cost"].get<double>());
  EXPECT_LT(j["final_rmse_px"].get<double>(), j["initial_rmse_px"].get<double>());
  // Ceres' bundle_adjuster reaches a cost of ~1.33e4 on this problem, i.e.
  // RMSE sqrt(2 cost / 31843) = 0.92 px; allow 1 px after 10 iterations.
  EXPECT_LT(j["final_rmse_px"].get<double>(), 1.0);
  EXPECT_TRUE(fs::exists(out));
}

}  // namespace
}  // namespace amloc
