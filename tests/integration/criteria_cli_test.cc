// End-to-end tests of `amloc criteria` and `amloc ablate`.
#include <cmath>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/criteria/fisher.h"
#include "amloc/map/map_io.h"
#include "amloc/map/pose_io.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

using testing::RunAmloc;

std::string Q(const std::string& s) { return "'" + s + "'"; }

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

// Rows of a CSV without the timing columns (those vary run to run).
std::vector<std::string> RowsWithoutTimes(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::stringstream hs(line);
  for (std::string f; std::getline(hs, f, ',');) header.push_back(f);
  std::vector<std::string> rows;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::string kept;
    size_t i = 0;
    for (std::string f; std::getline(ls, f, ','); ++i)
      if (header[i].rfind("time_", 0) != 0) kept += f + ",";
    rows.push_back(kept);
  }
  std::sort(rows.begin(), rows.end());
  return rows;
}

class CriteriaCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    SynthOptions so;
    so.seed = 5;
    so.texture = TextureDensity::kRich;
    so.rich_density = 12;
    map_ = new Map(SynthesizeRoom(so).map);
    map_path_ = dir_->File("room.amap");
    WriteMap(*map_, map_path_, MapFormat::kNative);
    poses_path_ = dir_->File("poses.csv");
    const Rigid3d kf = map_->keyframe(3).cam_from_world.Inverse();
    Rigid3d away = kf;
    away.rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ())) * kf.rotation;
    WritePosesCsv(poses_path_, {{7, kf}, {8, away}});
  }
  static void TearDownTestSuite() {
    delete map_;
    delete dir_;
  }
  static testing::TempDir* dir_;
  static Map* map_;
  static std::string map_path_, poses_path_;
};
testing::TempDir* CriteriaCli::dir_ = nullptr;
Map* CriteriaCli::map_ = nullptr;
std::string CriteriaCli::map_path_, CriteriaCli::poses_path_;

TEST_F(CriteriaCli, JsonHasEveryCriterionAndTrials) {
  const auto r = RunAmloc("criteria " + Q(map_path_) + " --poses " + Q(poses_path_) +
                          " --trials 3 --seed 4 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["poses"].size(), 2u);
  const auto& p0 = j["poses"][0];
  EXPECT_EQ(p0["id"], 7);
  for (const char* key : {"quality", "likelihood", "d_opt", "e_opt", "t_opt", "visible_points",
                          "trial_success_rate"})
    EXPECT_TRUE(p0.contains(key)) << key;
  // The Fisher criteria agree with the library on the same map and pose.
  const Rigid3d kf = map_->keyframe(3).cam_from_world.Inverse();
  const FisherCriteria f = ComputeFisherCriteria(*map_, map_->cameras().begin()->second, kf,
                                                 FisherOptions());
  EXPECT_NEAR(p0["d_opt"].get<double>(), f.d_opt, 1e-6 * std::abs(f.d_opt));
  EXPECT_NEAR(p0["t_opt"].get<double>(), f.t_opt, 1e-9 * f.t_opt);
  EXPECT_EQ(p0["visible_points"].get<size_t>(), f.visible_points);
  // A keyframe pose localizes; the view turned away (points seen from behind) does not.
  EXPECT_DOUBLE_EQ(p0["trial_success_rate"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(j["poses"][1]["trial_success_rate"].get<double>(), 0.0);
  EXPECT_GT(p0["quality"].get<double>(), j["poses"][1]["quality"].get<double>());
}

TEST_F(CriteriaCli, TextOutputAndBadInput) {
  const auto r = RunAmloc("criteria " + Q(map_path_) + " --poses " + Q(poses_path_));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("d_opt"), std::string::npos);
  const auto bad = RunAmloc("criteria " + Q(map_path_) + " --pose 0,0,1,2,0,0,0");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--pose"), std::string::npos) << bad.err;
  const auto neg = RunAmloc("criteria " + Q(map_path_) + " --poses " + Q(poses_path_) +
                            " --trials -1");
  EXPECT_EQ(neg.exit_code, 2);
  const auto missing = RunAmloc("criteria " + Q(dir_->File("nope.amap")) + " --poses " +
                                Q(poses_path_));
  EXPECT_EQ(missing.exit_code, 2);
}

const char* kTinyDefinition = R"(name: tiny
seed: 3
trials: {repetitions: 2, outlier_share: 0.1}
scenes:
  - name: sparse
    synth: {seed: 2, texture: sparse, pixel_noise: 0.5}
  - name: rich
    synth: {seed: 2, texture: rich, rich_density: 10, pixel_noise: 0.5}
query_sets:
  - {name: around, type: around_keyframes, count: 4}
  - {name: t1, type: table1, keyframe: middle, directions: 2, step_deg: 15, max_deg: 45}
)";

TEST_F(CriteriaCli, AblateRunsResumesShardsAndMergesDeterministically) {
  const std::string def = dir_->File("tiny.yaml");
  WriteText(def, kTinyDefinition);
  const std::string out = dir_->File("run");
  const auto r = RunAmloc("ablate " + Q(def) + " -o " + Q(out) + " --threads 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["units_run"], 4);
  EXPECT_EQ(j["units_skipped"], 0);
  const auto summary = nlohmann::json::parse(testing::ReadFile(out + "/summary.json"));
  EXPECT_TRUE(summary["criteria"].contains("quality"));
  EXPECT_TRUE(summary["criteria"].contains("d_opt"));
  EXPECT_TRUE(summary["table1"].contains("sparse"));
  EXPECT_NE(testing::ReadFile(out + "/summary.md").find("ROC AUC"), std::string::npos);
  const auto rows = RowsWithoutTimes(out + "/rows.csv");
  EXPECT_EQ(rows.size(), summary["rows"].get<size_t>());
  EXPECT_GE(rows.size(), 8u + 2u);  // 2 x 4 around + at least the central views

  // Resume: everything is found finished.
  const auto again = RunAmloc("ablate " + Q(def) + " -o " + Q(out) + " --json");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(nlohmann::json::parse(again.out)["units_skipped"], 4);

  // Two shards with one thread each, merged: the same rows.
  const std::string s0 = dir_->File("s0"), s1 = dir_->File("s1"), all = dir_->File("all");
  ASSERT_EQ(RunAmloc("ablate " + Q(def) + " -o " + Q(s0) + " --shard 0/2 --threads 1").exit_code,
            0);
  ASSERT_EQ(RunAmloc("ablate " + Q(def) + " -o " + Q(s1) + " --shard 1/2 --threads 1").exit_code,
            0);
  const auto m = RunAmloc("ablate merge " + Q(s0) + " " + Q(s1) + " -o " + Q(all) + " --json");
  ASSERT_EQ(m.exit_code, 0) << m.err;
  EXPECT_EQ(nlohmann::json::parse(m.out)["units"], 4);
  EXPECT_EQ(RowsWithoutTimes(all + "/rows.csv"), rows);
}

TEST_F(CriteriaCli, BadDefinitionsFailBeforeWorkNamingTheKey) {
  struct Case {
    std::string yaml, expect;
  };
  const std::vector<Case> cases = {
      {"scenes: [{name: a, synth: {seed: 1}}]\nquery_sets: [{name: q, type: "
       "around_keyframes, count: 2}]\nbogus: 1\n",
       "bogus"},
      {"scenes: [{name: a, synth: {seed: 1, texure: rich}}]\nquery_sets: [{name: q, type: "
       "around_keyframes, count: 2}]\n",
       "texure"},
      {"scenes: [{name: a, map: /nonexistent/map.amap}]\nquery_sets: [{name: q, type: "
       "around_keyframes, count: 2}]\n",
       "/nonexistent/map.amap"},
      {"scenes: [{name: a, synth: {seed: 1}}]\nquery_sets: [{name: q, type: "
       "around_keyframes, count: 0}]\n",
       "count"},
      {"scenes: [{name: a, synth: {seed: 1}}]\nquery_sets: []\n", "query_sets"},
      {"scenes: [{name: a, synth: {seed: 1}}]\nquery_sets: [{name: q, type: table1, "
       "keyframe: 99}]\n",
       "keyframe"},
      {"scenes: [{name: a, synth: {seed: 1}}]\ncriteria: [quality, f_opt]\nquery_sets: "
       "[{name: q, type: around_keyframes, count: 1}]\n",
       "f_opt"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string def = dir_->File("bad" + std::to_string(i) + ".yaml");
    WriteText(def, cases[i].yaml);
    const std::string out = dir_->File("bad_out" + std::to_string(i));
    const auto r = RunAmloc("ablate " + Q(def) + " -o " + Q(out));
    EXPECT_EQ(r.exit_code, 2) << cases[i].yaml << r.err;
    EXPECT_NE(r.err.find(cases[i].expect), std::string::npos) << r.err;
    // No work was done: no unit files.
    std::ifstream probe(out + "/units/a__q.csv");
    EXPECT_FALSE(probe.good());
  }
}

}  // namespace
}  // namespace amloc
