// `amloc slam --log-quality` and `amloc quality --trajectory` end to end on a
// written synthetic sequence.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/slam/synthetic_video.h"
#include "common/test_util.h"

namespace amloc {
namespace {

namespace fs = std::filesystem;

std::vector<std::vector<std::string>> ReadCsv(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream s(line);
    std::string c;
    while (std::getline(s, c, ',')) cells.push_back(c);
    if (!line.empty() && line.back() == ',') cells.push_back("");
    rows.push_back(cells);
  }
  return rows;
}

int Column(const std::vector<std::string>& header, const std::string& name) {
  for (size_t i = 0; i < header.size(); ++i) {
    if (header[i] == name) return static_cast<int>(i);
  }
  return -1;
}

class QualityTrajectoryCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    slam::SyntheticVideoOptions o;
    o.num_frames = 24;
    const slam::SyntheticVideo v = slam::MakeSyntheticVideo(o);
    seq_ = dir_->File("seq");
    slam::WriteSyntheticSequence(v, seq_);
    out_ = dir_->File("out");
    run_ = testing::RunAmloc("slam " + seq_ + " -o " + out_ +
                             " --threads 1 --snapshot-every 1 --features 1000 --log-quality --json");
  }
  static void TearDownTestSuite() { delete dir_; }
  static testing::TempDir* dir_;
  static std::string seq_, out_;
  static testing::CommandResult run_;
};
testing::TempDir* QualityTrajectoryCli::dir_ = nullptr;
std::string QualityTrajectoryCli::seq_, QualityTrajectoryCli::out_;
testing::CommandResult QualityTrajectoryCli::run_;

TEST_F(QualityTrajectoryCli, SlamLogsTheQualityOfEveryTrackedFrame) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  const auto j = nlohmann::json::parse(run_.out);
  ASSERT_EQ(j["status"], "tracking");
  ASSERT_TRUE(j.contains("quality"));
  const auto& q = j["quality"];
  const auto rows = ReadCsv(out_ + "/frames.csv");
  ASSERT_EQ(rows.size(), 25u);
  const int c_q = Column(rows[0], "quality"), c_pose = Column(rows[0], "has_pose"),
            c_kf = Column(rows[0], "keyframe"), c_map = Column(rows[0], "quality_map_keyframe");
  ASSERT_GE(c_q, 0);
  ASSERT_GE(c_map, 0);
  ASSERT_EQ(rows[0].back(), "note");
  // The first frame with a pose initialises the map: no map before it, so no
  // quality; every later frame with a pose has one in [0, 1], scored on the
  // map of the newest keyframe frame before it.
  int first_pose = -1, scored = 0;
  int last_kf_frame = -1;
  for (size_t i = 1; i < rows.size(); ++i) {
    const auto& r = rows[i];
    ASSERT_GT(r.size(), static_cast<size_t>(c_map)) << i;
    if (r[c_pose] == "1" && first_pose < 0) {
      first_pose = static_cast<int>(i);
      EXPECT_EQ(r[c_q], "") << "initialising frame " << i;
    } else if (r[c_pose] == "1") {
      ASSERT_NE(r[c_q], "") << i;
      const double v = std::stod(r[c_q]);
      EXPECT_GE(v, 0.0);
      EXPECT_LE(v, 1.0);
      EXPECT_GT(v, 0.0) << "tracked frame " << i << " scores nothing";
      EXPECT_NE(r[c_map], "");
      ++scored;
    }
    if (r[c_kf] == "1") last_kf_frame = static_cast<int>(i);
  }
  EXPECT_GE(first_pose, 1);
  EXPECT_GE(last_kf_frame, first_pose);
  EXPECT_EQ(q["frames_scored"].get<int>(), scored);
  EXPECT_GE(scored, 10);
  EXPECT_TRUE(fs::exists(out_ + "/quality.csv"));
  EXPECT_TRUE(fs::exists(out_ + "/quality.png"));
  EXPECT_GT(fs::file_size(out_ + "/quality.png"), 10000u);
  EXPECT_EQ(ReadCsv(out_ + "/quality.csv").size(), 25u);
}

TEST_F(QualityTrajectoryCli, QualityAlongTheTrajectoryOnTheMapAndOnSnapshots) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  const std::string traj = out_ + "/trajectory.txt";
  int poses = 0;
  {
    std::ifstream in(traj);
    std::string line;
    while (std::getline(in, line)) poses += !line.empty() && line[0] != '#';
  }
  ASSERT_GT(poses, 10);
  auto r = testing::RunAmloc("quality " + out_ + "/map.amap --trajectory " + traj + " --csv " +
                             dir_->File("q.csv") + " --summary " + dir_->File("q.json") +
                             " --plot " + dir_->File("q.png") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["trajectory_format"], "tum");
  EXPECT_EQ(j["poses"].get<int>(), poses);
  EXPECT_EQ(j["poses_evaluated"].get<int>(), poses);  // the final map covers every pose
  EXPECT_EQ(j["per_pose"].size(), static_cast<size_t>(poses));
  EXPECT_GT(j["quality_mean"].get<double>(), 0.0);
  EXPECT_EQ(ReadCsv(dir_->File("q.csv")).size(), static_cast<size_t>(poses + 1));
  EXPECT_TRUE(fs::exists(dir_->File("q.json")));
  EXPECT_GT(fs::file_size(dir_->File("q.png")), 10000u);
  // On the snapshots: the poses before the first snapshot have no map.
  r = testing::RunAmloc("quality --snapshots " + out_ + "/snapshots --trajectory " + traj +
                        " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["poses"].get<int>(), poses);
  EXPECT_LT(j["poses_evaluated"].get<int>(), poses);
  EXPECT_GT(j["poses_evaluated"].get<int>(), poses / 2);
  EXPECT_FALSE(j["per_pose"][0]["evaluated"].get<bool>());
}

TEST_F(QualityTrajectoryCli, BadTrajectoryInputExitsWithOneLine) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  { std::ofstream(dir_->File("bad.txt")) << "1 2 3 4 5\n"; }
  auto r = testing::RunAmloc("quality " + out_ + "/map.amap --trajectory " + dir_->File("bad.txt") +
                             " --csv " + dir_->File("never.csv"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("line 1"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_->File("never.csv")));
  // --trajectory with --pose, and MAP with --snapshots, are refused.
  r = testing::RunAmloc("quality " + out_ + "/map.amap --trajectory " + out_ +
                        "/trajectory.txt --pose 0,0,0,1,0,0,0");
  EXPECT_EQ(r.exit_code, 2);
  r = testing::RunAmloc("quality " + out_ + "/map.amap --snapshots " + out_ +
                        "/snapshots --trajectory " + out_ + "/trajectory.txt");
  EXPECT_EQ(r.exit_code, 2);
}

}  // namespace
}  // namespace amloc
