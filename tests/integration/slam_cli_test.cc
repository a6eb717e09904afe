// `amloc slam` and `amloc slam-eval` end to end on a written synthetic
// sequence (and on the shared EuRoC sequence when present).
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/map/map_io.h"
#include "amloc/slam/synthetic_video.h"
#include "common/test_util.h"

namespace amloc {
namespace {

namespace fs = std::filesystem;

std::string WriteSequence(const testing::TempDir& dir, int frames) {
  slam::SyntheticVideoOptions o;
  o.num_frames = frames;
  const slam::SyntheticVideo v = slam::MakeSyntheticVideo(o);
  const std::string seq = dir.File("seq");
  slam::WriteSyntheticSequence(v, seq);
  return seq;
}

TEST(SlamCli, RunsASyntheticSequenceAndWritesEveryOutput) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir, 30);
  const std::string out = dir.File("out");
  const auto r = testing::RunAmloc("slam " + seq + " -o " + out +
                                   " --threads 1 --snapshot-every 2 --features 1000 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "tracking");
  EXPECT_EQ(j["format"], "tum");
  EXPECT_EQ(j["frames_processed"], 30);
  EXPECT_EQ(j["frames_lost"], 0);
  EXPECT_GE(j["keyframes"].get<int>(), 3);
  EXPECT_EQ(j["snapshots"].get<int>(), j["keyframes"].get<int>() / 2);
  // Every output exists; the map and a snapshot read back as valid maps.
  for (const char* f : {"map.amap", "trajectory.txt", "frames.csv", "summary.json"}) {
    EXPECT_TRUE(fs::exists(fs::path(out) / f)) << f;
  }
  const Map map = ReadMap(out + "/map.amap");
  EXPECT_EQ(static_cast<int>(map.keyframes().size()), j["keyframes"].get<int>());
  EXPECT_NO_THROW(ReadMap(out + "/snapshots/kf_000002.amap"));
  // frames.csv: a header and one row per frame.
  std::ifstream csv(out + "/frames.csv");
  std::string line;
  int rows = 0;
  std::getline(csv, line);
  EXPECT_EQ(line.rfind("index,timestamp_s,name,state,", 0), 0u);
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 30);
  // slam-eval against the exact ground truth (Sim(3): arbitrary scale).
  const auto e = testing::RunAmloc("slam-eval " + out + "/trajectory.txt " + seq +
                                   "/groundtruth.txt --json --plot " + dir.File("ate.png"));
  ASSERT_EQ(e.exit_code, 0) << e.err;
  const auto ej = nlohmann::json::parse(e.out);
  EXPECT_EQ(ej["alignment"], "sim3");
  EXPECT_GE(ej["poses_associated"].get<int>(), 20);
  EXPECT_LT(ej["ate_rmse_m"].get<double>(), 0.01);  // measured ~2 mm on 0.8 m
  EXPECT_TRUE(fs::exists(dir.File("ate.png")));
  EXPECT_GT(fs::file_size(dir.File("ate.png")), 10000u);
}

TEST(SlamCli, MetricBaselineGivesSe3Evaluation) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir, 14);
  const std::string out = dir.File("out");
  const auto r = testing::RunAmloc("slam " + seq + " -o " + out +
                                   " --threads 1 --snapshot-every 0 --init-baseline 0.5 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(nlohmann::json::parse(r.out)["metric_scale"].get<bool>());
  const auto e = testing::RunAmloc("slam-eval " + out + "/trajectory.txt " + seq + "/groundtruth.txt --json");
  ASSERT_EQ(e.exit_code, 0) << e.err;
  EXPECT_EQ(nlohmann::json::parse(e.out)["alignment"], "se3");
}

TEST(SlamCli, BadInputExitsWithOneClearLine) {
  testing::TempDir dir;
  // Missing input.
  auto r = testing::RunAmloc("slam " + dir.File("nope") + " -o " + dir.File("out"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("input not found"), std::string::npos) << r.err;
  // A camera file without intrinsics.
  const std::string seq = WriteSequence(dir, 3);
  { std::ofstream(dir.File("bad.yaml")) << "rate_hz: 20\n"; }
  r = testing::RunAmloc("slam " + seq + " -o " + dir.File("out") + " --camera " + dir.File("bad.yaml"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("intrinsics"), std::string::npos) << r.err;
  // Timestamps out of order.
  { std::ofstream(seq + "/rgb.txt") << "0.2 images/frame_0000.png\n0.1 images/frame_0001.png\n"; }
  r = testing::RunAmloc("slam " + seq + " -o " + dir.File("out"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("out of order"), std::string::npos) << r.err;
  // slam-eval on a malformed trajectory.
  { std::ofstream(dir.File("t.txt")) << "0.0 1 2 3\n"; }
  r = testing::RunAmloc("slam-eval " + dir.File("t.txt") + " " + dir.File("t.txt"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("line 1"), std::string::npos) << r.err;
}

TEST(SlamCli, UnreadableFrameMidwayIsSkippedAndTheRunGoesOn) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir, 20);
  { std::ofstream(seq + "/images/frame_0012.png") << "garbage"; }
  fs::remove(seq + "/images/frame_0015.png");
  const auto r = testing::RunAmloc("slam " + seq + " -o " + dir.File("out") + " --threads 1 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["frames_skipped"], 2);
  EXPECT_EQ(j["frames_processed"], 18);
  EXPECT_EQ(j["status"], "tracking");
  EXPECT_NE(r.err.find("frame_0012.png"), std::string::npos);
}

TEST(SlamCli, EurocAtRestReportsNoParallaxAndWritesNoMap) {
  AMLOC_REQUIRE_DATASET(euroc, "euroc-v1-01-micro");
  testing::TempDir dir;
  const auto r = testing::RunAmloc("slam " + euroc + " -o " + dir.File("out") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "not initialised: no parallax");
  EXPECT_TRUE(j["map"].is_null());
  EXPECT_FALSE(fs::exists(dir.File("out/map.amap")));
  EXPECT_FALSE(fs::exists(dir.File("out/snapshots")) && !fs::is_empty(dir.File("out/snapshots")));
  EXPECT_TRUE(fs::exists(dir.File("out/summary.json")));
}

}  // namespace
}  // namespace amloc
