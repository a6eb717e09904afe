// The SLAM front end on the shared real sequences (skipped when absent).
// Bounds are derived from measured values (docs/slam.md) with margin.
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <gtest/gtest.h>

#include "amloc/slam/evaluation.h"
#include "amloc/slam/sequence.h"
#include "amloc/slam/slam_system.h"
#include "common/test_util.h"

namespace amloc::slam {
namespace {

struct RealRun {
  std::vector<FrameLog> logs;
  SlamSummary summary;
  std::vector<TimedPose> trajectory;  // world_from_cam of frames with a pose
};

RealRun RunSequence(const std::string& path, int max_frames = 0) {
  const Sequence seq = OpenSequence(path, {});
  SlamOptions o;
  o.mapping_thread = false;  // deterministic
  RealRun r;
  SlamSystem system(seq.camera, o);
  FrameReader reader(seq);
  while (auto f = reader.Next()) {
    r.logs.push_back(system.ProcessFrame(f->gray, f->timestamp_ns, f->index, f->name));
    if (r.logs.back().has_pose) {
      r.trajectory.push_back({f->timestamp_ns, r.logs.back().cam_from_world.Inverse()});
    }
    if (max_frames > 0 && static_cast<int>(r.logs.size()) >= max_frames) break;
  }
  system.Finish();
  r.summary = system.Summary();
  if (std::getenv("AMLOC_SLAM_DEBUG")) {
    for (const auto& l : r.logs) {
      const Eigen::Vector3d c = l.cam_from_world.CentreOfCamFromWorld();
      std::fprintf(stderr, "%3lld %-8s feat %4d att %4d trk %4d kf %d reloc %d c %.3f %.3f %.3f ms %.1f/%.1f/%.1f %s\n",
                   static_cast<long long>(l.index), TrackingStateName(l.state).c_str(),
                   l.num_features, l.attempted, l.tracked, l.keyframe, l.relocalised, c.x(), c.y(), c.z(),
                   l.ms_features, l.ms_track, l.ms_mapping_inline, l.note.c_str());
    }
  }
  return r;
}

double TrackedShare(const RealRun& r) {
  return static_cast<double>(r.summary.frames_good + r.summary.frames_poor) /
         static_cast<double>(r.logs.size());
}

TEST(SlamRealData, EurocAtRestNeverInitialises) {
  AMLOC_REQUIRE_DATASET(path, "euroc-v1-01-micro");
  const RealRun r = RunSequence(path);
  EXPECT_EQ(r.logs.size(), 95u);
  EXPECT_FALSE(r.summary.initialised);
  EXPECT_EQ(r.summary.status, "not initialised: no parallax");
  EXPECT_EQ(r.summary.keyframes, 0);
  EXPECT_EQ(r.summary.points, 0);
  EXPECT_TRUE(r.trajectory.empty());
}

TEST(SlamRealData, EcdSliderTracksWithSmallError) {
  AMLOC_REQUIRE_DATASET(path, "ecd-slider-depth");
  const RealRun r = RunSequence(path);
  ASSERT_TRUE(r.summary.initialised) << r.summary.status;
  const auto gt = ReadTumTrajectory(path + "/groundtruth.txt");
  const TrajectoryErrors e = EvaluateTrajectory(r.trajectory, gt, EvalOptions());
  std::printf("ecd: init %lld, tracked %.3f, kf %lld, pts %lld, ATE %.4f m over %.3f m, RPE %.4f m %.3f deg\n",
              static_cast<long long>(r.summary.init_frame), TrackedShare(r),
              static_cast<long long>(r.summary.keyframes), static_cast<long long>(r.summary.points),
              e.ate_rmse, e.truth_length_m, e.rpe_trans_rmse, e.rpe_rot_rmse_deg);
  // Measured (docs/slam.md): initialised at frame 3, 80 % of the frames
  // tracked (lost at frame 72 when near objects fill the view), ATE 0.047 m
  // over 0.85 m of slider travel after Sim(3). Bounds with margin:
  EXPECT_LE(r.summary.init_frame, 10);
  EXPECT_GE(TrackedShare(r), 0.65);
  EXPECT_GT(e.truth_length_m, 0.6);
  EXPECT_LT(e.ate_rmse, 0.08);
}

TEST(SlamRealData, KittiFirst200TracksWithBoundedError) {
  AMLOC_REQUIRE_DATASET(path, "kitti-00-first200");
  const RealRun r = RunSequence(path);
  ASSERT_TRUE(r.summary.initialised) << r.summary.status;
  const auto gt = ReadTumTrajectory(path + "/groundtruth_tum.txt");
  const TrajectoryErrors e = EvaluateTrajectory(r.trajectory, gt, EvalOptions());
  std::printf("kitti: init %lld, tracked %.3f, kf %lld, pts %lld, ATE %.4f m over %.3f m, RPE %.4f m %.3f deg\n",
              static_cast<long long>(r.summary.init_frame), TrackedShare(r),
              static_cast<long long>(r.summary.keyframes), static_cast<long long>(r.summary.points),
              e.ate_rmse, e.truth_length_m, e.rpe_trans_rmse, e.rpe_rot_rmse_deg);
  // Measured (docs/slam.md): initialised at frame 3, 98.5 % tracked,
  // ATE 0.56 m over 142 m after Sim(3) (0.4 % of the path). Bounds with
  // margin: 90 % tracked, ATE below 1.5 % of the path.
  EXPECT_LE(r.summary.init_frame, 10);
  EXPECT_GE(TrackedShare(r), 0.9);
  EXPECT_GT(e.truth_length_m, 120.0);
  EXPECT_LT(e.ate_rmse, 0.015 * e.truth_length_m);
}

}  // namespace
}  // namespace amloc::slam
