// End-to-end tests of `amloc map info|convert|synth`: JSON fields, exit codes,
// one-line errors, no partial output.
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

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

void ExpectBadInput(const testing::CommandResult& r, const std::string& needle) {
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(CountLines(r.err), 1u) << r.err;
  EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
}

TEST(MapCli, SynthThenInfoJson) {
  testing::TempDir dir;
  const std::string out = dir.File("room.amap");
  const auto s = RunAmloc("map synth --seed 3 --keyframes 5 --texture sparse --room 6,5,3 -o " +
                          out + " --json");
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const auto sj = nlohmann::json::parse(s.out);
  EXPECT_EQ(sj["num_keyframes"], 5);
  ASSERT_TRUE(fs::exists(out));

  const auto r = RunAmloc("map info " + out + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"format", "num_cameras", "num_keyframes", "num_points",
                          "num_observations", "num_unmapped_features", "bbox_min", "bbox_max",
                          "mean_track_length", "reprojection_rmse_px", "keyframes"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["format"], "native");
  EXPECT_EQ(j["num_keyframes"], 5);
  EXPECT_EQ(j["num_cameras"], 1);
  EXPECT_EQ(j["num_points"], sj["num_points"]);
  EXPECT_EQ(j["num_observations"], sj["num_observations"]);
  // Internal consistency: per-keyframe counts add up to the totals.
  size_t mapped = 0, features = 0;
  ASSERT_EQ(j["keyframes"].size(), 5u);
  for (const auto& k : j["keyframes"]) {
    EXPECT_TRUE(k.contains("id") && k.contains("name"));
    mapped += k["num_mapped"].get<size_t>();
    features += k["num_features"].get<size_t>();
  }
  EXPECT_EQ(mapped, j["num_observations"].get<size_t>());
  EXPECT_EQ(features - mapped, j["num_unmapped_features"].get<size_t>());
  EXPECT_NEAR(j["mean_track_length"].get<double>(),
              j["num_observations"].get<double>() / j["num_points"].get<double>(), 1e-12);
  // No pixel noise: the synthetic map reprojects exactly (up to rounding).
  EXPECT_LT(j["reprojection_rmse_px"].get<double>(), 1e-6);
  // The room is 6 x 5 x 3 centred at the origin, floor at z = 0.
  EXPECT_GE(j["bbox_min"][0].get<double>(), -3.0 - 1e-9);
  EXPECT_LE(j["bbox_max"][2].get<double>(), 3.0 + 1e-9);

  // Human-readable output too.
  const auto h = RunAmloc("map info " + out);
  EXPECT_EQ(h.exit_code, 0);
  EXPECT_NE(h.out.find("reprojection"), std::string::npos);
}

TEST(MapCli, SynthIsDeterministic) {
  testing::TempDir dir;
  ASSERT_EQ(RunAmloc("map synth --seed 9 -o " + dir.File("a.amap")).exit_code, 0);
  ASSERT_EQ(RunAmloc("map synth --seed 9 -o " + dir.File("b.amap")).exit_code, 0);
  ASSERT_EQ(RunAmloc("map synth --seed 10 -o " + dir.File("c.amap")).exit_code, 0);
  EXPECT_EQ(testing::ReadFile(dir.File("a.amap")), testing::ReadFile(dir.File("b.amap")));
  EXPECT_NE(testing::ReadFile(dir.File("a.amap")), testing::ReadFile(dir.File("c.amap")));
}

TEST(MapCli, ConvertBetweenAllFormats) {
  testing::TempDir dir;
  ASSERT_EQ(RunAmloc("map synth --seed 2 --pixel-noise 0.5 -o " + dir.File("a.amap")).exit_code, 0);
  const auto t = RunAmloc("map convert " + dir.File("a.amap") + " " + dir.File("txt") + " --json");
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_EQ(nlohmann::json::parse(t.out)["output_format"], "colmap-text");
  EXPECT_TRUE(fs::is_regular_file(dir.File("txt/points3D.txt")));
  ASSERT_EQ(RunAmloc("map convert " + dir.File("txt") + " " + dir.File("bin") +
                     " --format colmap-bin").exit_code, 0);
  EXPECT_TRUE(fs::is_regular_file(dir.File("bin/points3D.bin")));
  ASSERT_EQ(RunAmloc("map convert " + dir.File("bin") + " " + dir.File("b.amap")).exit_code, 0);
  // Info agrees across the three formats on what COLMAP can carry.
  const auto a = nlohmann::json::parse(RunAmloc("map info --json " + dir.File("a.amap")).out);
  for (const char* m : {"txt", "bin", "b.amap"}) {
    const auto r = RunAmloc("map info --json " + dir.File(m));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["num_observations"], a["num_observations"]) << m;
    EXPECT_EQ(j["num_unmapped_features"], a["num_unmapped_features"]) << m;
    EXPECT_EQ(j["reprojection_rmse_px"], a["reprojection_rmse_px"]) << m;
  }
  EXPECT_EQ(nlohmann::json::parse(RunAmloc("map info --json " + dir.File("bin")).out)["format"],
            "colmap-bin");
}

TEST(MapCli, InfoOnRealData) {
  AMLOC_REQUIRE_DATASET(bal, "bal/problem-21-11315-pre.txt");
  const auto r = RunAmloc("map info --json " + bal);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["format"], "bal");
  EXPECT_EQ(j["num_keyframes"], 21);
  EXPECT_EQ(j["num_points"], 11315);
}

TEST(MapCli, BadInputIsOneLineExit2AndNoOutput) {
  testing::TempDir dir;
  std::ofstream(dir.File("empty.amap")).close();
  ExpectBadInput(RunAmloc("map info " + dir.File("empty.amap")), "empty file");
  ExpectBadInput(RunAmloc("map convert " + dir.File("empty.amap") + " " + dir.File("o.amap")),
                 "empty file");
  EXPECT_FALSE(fs::exists(dir.File("o.amap")));

  ASSERT_EQ(RunAmloc("map synth --seed 1 -o " + dir.File("a.amap")).exit_code, 0);
  const std::string bytes = testing::ReadFile(dir.File("a.amap"));
  std::ofstream(dir.File("cut.amap"), std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  ExpectBadInput(RunAmloc("map convert " + dir.File("cut.amap") + " " + dir.File("out")),
                 "truncated");
  EXPECT_FALSE(fs::exists(dir.File("out")));

  ExpectBadInput(RunAmloc("map convert " + dir.File("a.amap") + " " + dir.File("x.ply")),
                 "cannot choose an output format");
  EXPECT_FALSE(fs::exists(dir.File("x.ply")));
  ExpectBadInput(RunAmloc("map info " + dir.File("missing")), "no such file");
  ExpectBadInput(RunAmloc("map synth --seed 1 --room 1,2 -o " + dir.File("r.amap")), "--room");
  ExpectBadInput(RunAmloc("map synth --seed 1 --room 1,nan,2 -o " + dir.File("r.amap")), "--room");
  EXPECT_FALSE(fs::exists(dir.File("r.amap")));
  // CLI11 rejects an unknown --format value itself (exit 2).
  EXPECT_EQ(RunAmloc("map convert " + dir.File("a.amap") + " " + dir.File("y") +
                     " --format ply").exit_code, 2);
  EXPECT_FALSE(fs::exists(dir.File("y")));

  // A COLMAP model with a line that is too short.
  fs::create_directories(dir.File("bad"));
  std::ofstream(dir.File("bad/cameras.txt")) << "1 PINHOLE 640 480 500 500 320 240\n";
  std::ofstream(dir.File("bad/images.txt")) << "# c\n1 1 0 0 0 1 2\n\n";
  std::ofstream(dir.File("bad/points3D.txt")) << "";
  ExpectBadInput(RunAmloc("map info " + dir.File("bad")), "images.txt: line 2: field 'TZ'");

  // A BAL file whose header promises more than the body holds.
  std::ofstream(dir.File("p.txt")) << "1 1 2\n0 0 1.0 2.0\n";
  ExpectBadInput(RunAmloc("map convert " + dir.File("p.txt") + " " + dir.File("p.amap")),
                 "header");
  EXPECT_FALSE(fs::exists(dir.File("p.amap")));
}

TEST(MapCli, HelpHasExamples) {
  for (const char* cmd : {"map --help", "map info --help", "map convert --help",
                          "map synth --help"}) {
    const auto r = RunAmloc(cmd);
    EXPECT_EQ(r.exit_code, 0) << cmd;
    EXPECT_NE(r.out.find("Examples:"), std::string::npos) << cmd;
  }
}

}  // namespace
}  // namespace amloc
