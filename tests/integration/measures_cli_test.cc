// End-to-end tests of `amloc quality` and `amloc likelihood`.
#include <cmath>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/map/map_io.h"
#include "amloc/map/pose_io.h"
#include "amloc/measures/localization_quality.h"
#include "amloc/measures/point_generation.h"
#include "common/test_util.h"

namespace amloc {
namespace {

using testing::RunAmloc;

// world_from_cam of a camera at `centre` looking horizontally at `yaw`
// (yaw 0 = +x), as the synthetic room's keyframes: cam z = forward,
// x = right, y = down.
Rigid3d Looking(const Eigen::Vector3d& centre, double yaw) {
  Eigen::Matrix3d base;
  base.col(0) = -Eigen::Vector3d::UnitY();
  base.col(1) = -Eigen::Vector3d::UnitZ();
  base.col(2) = Eigen::Vector3d::UnitX();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).matrix() * base;
  return Rigid3d(Eigen::Quaterniond(R).normalized(), centre);
}

std::string Q(const std::string& s) { return "'" + s + "'"; }

class MeasuresCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    map_path_ = dir_->File("room.amap");
    const auto r = RunAmloc("map synth --seed 3 --points 4000 -o " + Q(map_path_));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    poses_path_ = dir_->File("poses.csv");
    std::vector<PoseRecord> poses;
    for (int k = 0; k < 5; ++k) {
      poses.push_back({10 + k, Looking({0.2 * k - 0.4, 0.1 * k, 1.1}, 0.3 * k - 0.6)});
    }
    poses.push_back({20, Looking({0, 0, 1.2}, M_PI)});
    WritePosesCsv(poses_path_, poses);
  }
  static void TearDownTestSuite() { delete dir_; }

  static testing::TempDir* dir_;
  static std::string map_path_, poses_path_;
};
testing::TempDir* MeasuresCli::dir_ = nullptr;
std::string MeasuresCli::map_path_, MeasuresCli::poses_path_;

TEST_F(MeasuresCli, QualityJsonMatchesLibrary) {
  const auto r = RunAmloc("quality " + Q(map_path_) + " --poses " + Q(poses_path_) + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const Map map = ReadMap(map_path_);
  const LocalizationQuality lq(map);
  EXPECT_NEAR(j["alpha_cap"].get<double>(), lq.alpha_cap(), 1e-12);
  EXPECT_NEAR(j["s0_max"].get<double>(), lq.s0_max(), 1e-12);
  const std::vector<PoseRecord> poses = ReadPosesCsv(poses_path_);
  ASSERT_EQ(j["poses"].size(), poses.size());
  bool some_positive = false;
  for (size_t k = 0; k < poses.size(); ++k) {
    const auto& p = j["poses"][k];
    EXPECT_EQ(p["id"].get<int64_t>(), poses[k].id);
    const QualityResult expected = lq.Evaluate(poses[k].world_from_cam.Inverse());
    EXPECT_NEAR(p["quality"].get<double>(), expected.quality, 1e-12);
    ASSERT_EQ(p["levels"].size(), 4u);
    for (int l = 0; l < 4; ++l) EXPECT_NEAR(p["levels"][l].get<double>(), expected.levels[l], 1e-12);
    EXPECT_EQ(p["visible_points"].get<size_t>(), expected.visible_points);
    EXPECT_FALSE(p.contains("bins"));
    some_positive = some_positive || expected.quality > 0.05;
  }
  EXPECT_TRUE(some_positive);
}

TEST_F(MeasuresCli, QualitySinglePoseBinsAndReference) {
  const std::string pose = FormatPoseString(Looking({0, 0, 1.2}, 0.1));
  auto r = RunAmloc("quality " + Q(map_path_) + " --pose " + pose + " --bins --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["poses"].size(), 1u);
  EXPECT_EQ(j["poses"][0]["id"].get<int64_t>(), 0);
  const auto& bins = j["poses"][0]["bins"];
  ASSERT_EQ(bins.size(), 8u);
  for (const auto& row : bins) {
    ASSERT_EQ(row.size(), 8u);
    for (const auto& v : row) {
      EXPECT_GE(v.get<double>(), 0.0);
      EXPECT_LE(v.get<double>(), 1.0);
    }
  }
  // The pose as its own reference: its best bin is exactly 1.
  r = RunAmloc("quality " + Q(map_path_) + " --pose " + pose + " --reference-pose " + pose +
               " --bins --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  double best = 0;
  for (const auto& row : j["poses"][0]["bins"]) {
    for (const auto& v : row) best = std::max(best, v.get<double>());
  }
  EXPECT_EQ(best, 1.0);
  // --reference-id picks a row of the pose file; --s0-max sets the value.
  r = RunAmloc("quality " + Q(map_path_) + " --poses " + Q(poses_path_) +
               " --reference-id 12 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  const double s0 = j["s0_max"].get<double>();
  EXPECT_GT(s0, 0.0);
  r = RunAmloc("quality " + Q(map_path_) + " --poses " + Q(poses_path_) + " --s0-max " +
               std::to_string(2 * s0) + " --alpha-cap 0.05 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j2 = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j2["s0_max"].get<double>(), 2 * s0, 1e-6 * s0);
  EXPECT_EQ(j2["alpha_cap"].get<double>(), 0.05);
  // Human-readable table.
  r = RunAmloc("quality " + Q(map_path_) + " --poses " + Q(poses_path_));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("quality"), std::string::npos);
  EXPECT_NE(r.out.find("alpha_cap"), std::string::npos);
}

TEST_F(MeasuresCli, QualityRecognitionModelFile) {
  const std::string model = dir_->File("model.json");
  {
    std::ofstream out(model);
    out << R"({"format": "amloc-recognition-model", "version": 1, "angle_model": "cos_power",
              "angle_exponent": 3, "s0": [0.1, 0.2, 1.5, 2.5]})";
  }
  const std::string pose = FormatPoseString(Looking({0.3, 0.2, 1.2}, 0.4));
  auto r = RunAmloc("quality " + Q(map_path_) + " --pose " + pose + " --s0-max 1 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const double plain = nlohmann::json::parse(r.out)["poses"][0]["quality"].get<double>();
  r = RunAmloc("quality " + Q(map_path_) + " --pose " + pose +
               " --s0-max 1 --json --recognition-model " + Q(model));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const double cubed = nlohmann::json::parse(r.out)["poses"][0]["quality"].get<double>();
  EXPECT_LT(cubed, plain);  // cos^3 <= cos
  // A bad model file: one line, exit 2.
  {
    std::ofstream out(model);
    out << R"({"format": "amloc-recognition-model", "version": 1, "slope": 2})";
  }
  r = RunAmloc("quality " + Q(map_path_) + " --pose " + pose + " --recognition-model " + Q(model));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("slope"), std::string::npos) << r.err;
}

TEST_F(MeasuresCli, LikelihoodJsonAndSeedIndependence) {
  const std::string base = "likelihood " + Q(map_path_) + " --poses " + Q(poses_path_) + " --json";
  auto a = RunAmloc(base + " --seed 1 --features-per-keyframe 100000");
  auto b = RunAmloc(base + " --seed 2 --features-per-keyframe 100000");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(b.exit_code, 0) << b.err;
  EXPECT_EQ(a.out, b.out);
  const auto j = nlohmann::json::parse(a.out);
  EXPECT_GT(j["potential_points"].get<size_t>(), 0u);
  ASSERT_EQ(j["poses"].size(), 6u);
  EXPECT_EQ(j["poses"][0]["id"].get<int64_t>(), 10);
  // Equals the library.
  const Map map = ReadMap(map_path_);
  PointGenerationOptions opt;
  opt.features_per_keyframe = 100000;
  const PotentialPointMap pm(map, opt);
  EXPECT_EQ(j["potential_points"].get<size_t>(), pm.size());
  const auto poses = ReadPosesCsv(poses_path_);
  bool positive = false;
  for (size_t k = 0; k < poses.size(); ++k) {
    const double expected = pm.Likelihood(poses[k].world_from_cam.Inverse());
    EXPECT_NEAR(j["poses"][k]["likelihood"].get<double>(), expected, 1e-12 * (1 + expected));
    positive = positive || expected > 0;
  }
  EXPECT_TRUE(positive);
  // Options are honoured: fewer features, fewer potential points.
  auto c = RunAmloc(base + " --features-per-keyframe 3 --reject-threshold 1 --depth-bins 5");
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_LT(nlohmann::json::parse(c.out)["potential_points"].get<size_t>(), pm.size());
  auto t = RunAmloc("likelihood " + Q(map_path_) + " --poses " + Q(poses_path_));
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("likelihood"), std::string::npos);
}

void ExpectOneLineError(const testing::CommandResult& r) {
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("error"), std::string::npos) << r.err;
  // Exactly one line.
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST_F(MeasuresCli, BadInput) {
  const std::string m = Q(map_path_);
  for (const std::string cmd : {"quality", "likelihood"}) {
    ExpectOneLineError(RunAmloc(cmd + " " + m + " --pose 0,0,1,1,0,0,0.01"));  // norm != 1
    ExpectOneLineError(RunAmloc(cmd + " " + m + " --pose 0,nan,1,1,0,0,0"));
    ExpectOneLineError(RunAmloc(cmd + " " + m + " --pose 0,0,1,1,0,0"));
    ExpectOneLineError(RunAmloc(cmd + " " + m));  // no pose
    ExpectOneLineError(RunAmloc(cmd + " /nonexistent.amap --pose 0,0,1,1,0,0,0"));
  }
  // Empty map and map without keyframes.
  Map empty;
  empty.AddCamera(Camera::Pinhole(1, 640, 360, 500, 500, 320, 180));
  const std::string empty_path = dir_->File("empty.amap");
  WriteMap(empty, empty_path, MapFormat::kNative);
  Map no_kf = empty;
  Point3D p;
  p.xyz = Eigen::Vector3d(1, 2, 3);
  no_kf.AddPoint(p);
  const std::string no_kf_path = dir_->File("nokf.amap");
  WriteMap(no_kf, no_kf_path, MapFormat::kNative);
  for (const std::string cmd : {"quality", "likelihood"}) {
    auto r = RunAmloc(cmd + " " + Q(empty_path) + " --pose 0,0,1,1,0,0,0");
    ExpectOneLineError(r);
    r = RunAmloc(cmd + " " + Q(no_kf_path) + " --pose 0,0,1,1,0,0,0");
    ExpectOneLineError(r);
    EXPECT_NE(r.err.find("keyframes"), std::string::npos) << r.err;
  }
  // A reference view that sees nothing (outside the room, looking away).
  const std::string away = FormatPoseString(Looking({50, 0, 1.2}, 0.0));
  auto r = RunAmloc("quality " + m + " --pose 0,0,1,1,0,0,0 --reference-pose " + away);
  ExpectOneLineError(r);
  EXPECT_NE(r.err.find("reference"), std::string::npos) << r.err;
  // Conflicting reference options, bad numbers, unknown reference id.
  ExpectOneLineError(RunAmloc("quality " + m + " --pose 0,0,1,1,0,0,0 --s0-max 1 --reference-pose " +
                              away));
  ExpectOneLineError(RunAmloc("quality " + m + " --pose 0,0,1,1,0,0,0 --s0-max nan"));
  ExpectOneLineError(RunAmloc("quality " + m + " --pose 0,0,1,1,0,0,0 --alpha-cap -1"));
  ExpectOneLineError(RunAmloc("quality " + m + " --poses " + Q(poses_path_) + " --reference-id 99"));
  ExpectOneLineError(RunAmloc("quality " + m + " --pose 0,0,1,1,0,0,0 --camera 7"));
  ExpectOneLineError(RunAmloc("likelihood " + m + " --pose 0,0,1,1,0,0,0 --depth-bins 0"));
}

TEST_F(MeasuresCli, ReadsColmapFolders) {
  const std::string colmap = dir_->File("colmap");
  auto r = RunAmloc("map convert " + Q(map_path_) + " " + Q(colmap) + " --format colmap-text");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string pose = FormatPoseString(Looking({0, 0, 1.2}, 0.1));
  r = RunAmloc("quality " + Q(colmap) + " --pose " + pose + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GT(nlohmann::json::parse(r.out)["poses"][0]["visible_points"].get<size_t>(), 0u);
  r = RunAmloc("likelihood " + Q(colmap) + " --pose " + pose + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

}  // namespace
}  // namespace amloc
