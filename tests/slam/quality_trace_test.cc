// Trajectory files of every kind (sequence.h ReadTrajectoryFile) and the
// quality-along-a-trajectory helpers (quality_trace.h).
#include "amloc/slam/quality_trace.h"

#include <cmath>
#include <fstream>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/map/map_io.h"
#include "amloc/map/synthetic.h"
#include "amloc/slam/sequence.h"
#include "common/test_util.h"

namespace amloc::slam {
namespace {

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

TEST(TrajectoryFile, ReadsKittiPosesByHand) {
  testing::TempDir dir;
  // Identity, then a 90 deg turn about z (x -> y) with t = (1, 2, 3).
  WriteText(dir.File("poses.txt"),
            "1 0 0 0 0 1 0 0 0 0 1 0\n"
            "0 -1 0 1 1 0 0 2 0 0 1 3\n");
  TrajectoryFormat f = TrajectoryFormat::kTum;
  const auto poses = ReadTrajectoryFile(dir.File("poses.txt"), &f);
  EXPECT_EQ(f, TrajectoryFormat::kKitti);
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(poses[1].id, 1);
  EXPECT_FALSE(poses[1].has_timestamp);
  EXPECT_EQ(poses[1].world_from_cam.translation, Eigen::Vector3d(1, 2, 3));
  const Eigen::Quaterniond q = poses[1].world_from_cam.rotation;
  EXPECT_NEAR(std::abs(q.w()), std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(std::abs(q.z()), std::sqrt(0.5), 1e-12);
  EXPECT_NEAR((q * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0, 1e-12);
  // Not a rotation (scaled): rejected with the line.
  WriteText(dir.File("bad.txt"), "2 0 0 0 0 2 0 0 0 0 2 0\n");
  try {
    ReadTrajectoryFile(dir.File("bad.txt"));
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("line 1"), std::string::npos) << e.what();
  }
}

TEST(TrajectoryFile, DetectsTumAndPoseCsvAndRejectsOthers) {
  testing::TempDir dir;
  WriteText(dir.File("t.txt"), "# header\n1.5 1 2 3 0 0 0 1\n2.0 4 5 6 0 0 0 1\n");
  TrajectoryFormat f = TrajectoryFormat::kKitti;
  const auto tum = ReadTrajectoryFile(dir.File("t.txt"), &f);
  EXPECT_EQ(f, TrajectoryFormat::kTum);
  ASSERT_EQ(tum.size(), 2u);
  EXPECT_EQ(tum[0].id, 0);
  EXPECT_TRUE(tum[1].has_timestamp);
  EXPECT_EQ(tum[1].timestamp_ns, 2000000000);
  EXPECT_EQ(tum[1].world_from_cam.translation, Eigen::Vector3d(4, 5, 6));
  WriteText(dir.File("p.csv"), "id,tx,ty,tz,qw,qx,qy,qz\n7,1,2,3,1,0,0,0\n");
  const auto csv = ReadTrajectoryFile(dir.File("p.csv"), &f);
  EXPECT_EQ(f, TrajectoryFormat::kPoseCsv);
  ASSERT_EQ(csv.size(), 1u);
  EXPECT_EQ(csv[0].id, 7);
  WriteText(dir.File("five.txt"), "1 2 3 4 5\n");
  EXPECT_THROW(ReadTrajectoryFile(dir.File("five.txt")), InputError);
  WriteText(dir.File("empty.txt"), "# nothing\n");
  EXPECT_THROW(ReadTrajectoryFile(dir.File("empty.txt")), InputError);
  EXPECT_THROW(ReadTrajectoryFile(dir.File("missing.txt")), InputError);
}

// A synthetic room whose keyframe k (1-based order) has timestamp k s, cut
// down to its first `keep` keyframes.
Map RoomUpTo(int keep) {
  SynthOptions o;
  o.seed = 5;
  o.num_landmarks = 600;
  o.num_keyframes = 4;
  Map map = SynthesizeRoom(o).map;
  int k = 0;
  std::vector<keyframe_t> drop;
  for (auto& [id, kf] : map.mutable_keyframes()) {
    ++k;
    kf.timestamp_ns = static_cast<timestamp_t>(k) * 1000000000;
    if (k > keep) drop.push_back(id);
  }
  for (keyframe_t id : drop) map.DeleteKeyframe(id);
  std::vector<point3D_t> empty;
  for (const auto& [pid, p] : map.points()) {
    if (p.track.empty()) empty.push_back(pid);
  }
  for (point3D_t pid : empty) map.DeletePoint(pid);
  return map;
}

TEST(SnapshotSeries, PicksTheSnapshotThatExistedAtEachTime) {
  testing::TempDir dir;
  // File names out of time order on purpose.
  WriteNativeMap(RoomUpTo(4), dir.File("a.amap"));  // newest keyframe at 4 s
  WriteNativeMap(RoomUpTo(3), dir.File("b.amap"));  // 3 s
  WriteNativeMap(RoomUpTo(2), dir.File("c.amap"));  // 2 s
  WriteText(dir.File("notes.txt"), "ignored\n");
  const SnapshotSeries series(dir.path());
  EXPECT_EQ(series.size(), 3u);
  EXPECT_EQ(series.At(1500000000), nullptr);
  EXPECT_EQ(series.At(2000000000), nullptr);  // written after the 2 s frame
  const std::pair<timestamp_t, std::string> expected[] = {
      {2500000000, "c.amap"}, {3500000000, "b.amap"}, {9000000000, "a.amap"}};
  const Map full = RoomUpTo(4);
  const Rigid3d query = full.keyframes().rbegin()->second.cam_from_world;
  for (const auto& [t, name] : expected) {
    const LiveQuality* lq = series.At(t);
    ASSERT_NE(lq, nullptr) << t;
    QualityTraceRow row;
    lq->Evaluate(query, &row);
    EXPECT_EQ(row.map_name, name);
    EXPECT_TRUE(row.evaluated);
    EXPECT_GE(row.quality, 0.0);
    EXPECT_LE(row.quality, 1.0);
  }
  testing::TempDir none;
  EXPECT_THROW(SnapshotSeries(none.path()), InputError);
}

TEST(LiveQuality, NotReadyOnAMapWithoutPoints) {
  LiveQuality lq;
  Map empty;
  lq.Update(empty);
  EXPECT_FALSE(lq.ready());
  QualityTraceRow row;
  lq.Evaluate(Rigid3d(), &row);
  EXPECT_FALSE(row.evaluated);
  EXPECT_EQ(row.map_keyframes, 0);
}

TEST(QualityTrace, StatsAndCsvByHand) {
  std::vector<QualityTraceRow> rows(5);
  // quality = 0.5 * ratio + 0.1 on four evaluated rows: correlation 1.
  const double ratio[] = {0.2, 0.4, 0.6, 0.8};
  for (int i = 0; i < 4; ++i) {
    rows[i].id = i;
    rows[i].evaluated = true;
    rows[i].attempted = 100;
    rows[i].tracked = static_cast<int>(std::lround(100 * ratio[i]));
    rows[i].quality = 0.5 * ratio[i] + 0.1;
    rows[i].levels = {rows[i].quality, 0, 0, 0};
    rows[i].state = i < 2 ? "poor" : "good";
  }
  rows[4].id = 4;
  rows[4].state = "lost";
  const QualityTraceStats s = SummariseQualityTrace(rows);
  EXPECT_EQ(s.rows, 5);
  EXPECT_EQ(s.evaluated, 4);
  EXPECT_NEAR(s.quality_mean, 0.35, 1e-12);
  EXPECT_NEAR(s.quality_min, 0.2, 1e-12);
  EXPECT_NEAR(s.quality_max, 0.5, 1e-12);
  EXPECT_NEAR(s.corr_quality_tracked_ratio, 1.0, 1e-12);
  EXPECT_EQ(s.corr_rows, 4);
  ASSERT_EQ(s.mean_by_state.size(), 2u);  // "good", "poor" (lost is not evaluated)
  EXPECT_EQ(s.mean_by_state[0].first, "good");
  EXPECT_NEAR(s.mean_by_state[0].second, 0.45, 1e-12);
  EXPECT_NEAR(s.mean_by_state[1].second, 0.25, 1e-12);
  testing::TempDir dir;
  WriteQualityTraceCsv(dir.File("q.csv"), rows);
  std::ifstream in(dir.File("q.csv"));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("id,timestamp_s,state,attempted,tracked,evaluated,quality,", 0), 0u);
  int n = 0;
  std::string last;
  while (std::getline(in, line)) {
    ++n;
    last = line;
  }
  EXPECT_EQ(n, 5);
  EXPECT_EQ(last.rfind("4,,lost,,,0,,", 0), 0u) << last;
}

}  // namespace
}  // namespace amloc::slam
