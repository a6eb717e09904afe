// The SLAM front end on a rendered synthetic sequence (exact ground truth).
#include <cmath>

#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <optional>

#include "amloc/slam/evaluation.h"
#include "amloc/slam/slam_system.h"
#include "amloc/slam/synthetic_video.h"
#include "common/test_util.h"

namespace amloc::slam {
namespace {

struct SlamRun {
  std::vector<FrameLog> logs;
  SlamSummary summary;
  Map map;
};

SlamOptions Deterministic() {
  SlamOptions o;
  o.mapping_thread = false;
  o.orb.num_features = 1000;
  return o;
}

// `odometry` (optional): frame k's FrameOdometry.
SlamRun RunVideo(const SyntheticVideo& v, const SlamOptions& o,
                 const std::function<std::optional<FrameOdometry>(size_t)>& odometry = nullptr) {
  SlamRun r;
  SlamSystem system(v.camera, o);
  for (size_t k = 0; k < v.cams_from_world.size(); ++k) {
    const cv::Mat img = RenderSyntheticFrame(v.options, v.camera, v.cams_from_world[k], k);
    r.logs.push_back(system.ProcessFrame(img, v.timestamps_ns[k], static_cast<int64_t>(k),
                                         "f" + std::to_string(k), std::nullopt,
                                         odometry ? odometry(k) : std::nullopt));
  }
  system.Finish();
  r.summary = system.Summary();
  r.map = system.MapCopy();
  return r;
}

// ATE of the tracked frames after Sim(3) alignment, in metres.
TrajectoryErrors Ate(const SyntheticVideo& v, const SlamRun& r) {
  std::vector<TimedPose> est, gt;
  for (size_t k = 0; k < r.logs.size(); ++k) {
    gt.push_back({v.timestamps_ns[k], v.cams_from_world[k].Inverse()});
    if (r.logs[k].has_pose) est.push_back({v.timestamps_ns[k], r.logs[k].cam_from_world.Inverse()});
  }
  return EvaluateTrajectory(est, gt, EvalOptions());
}

SyntheticVideoOptions VideoOptions() {
  SyntheticVideoOptions o;
  o.num_frames = 40;
  return o;
}

TEST(SyntheticVideo, RendersTexturedFramesDeterministically) {
  const SyntheticVideo v = MakeSyntheticVideo(VideoOptions());
  ASSERT_EQ(v.cams_from_world.size(), 40u);
  const cv::Mat a = RenderSyntheticFrame(v.options, v.camera, v.cams_from_world[0]);
  const cv::Mat b = RenderSyntheticFrame(v.options, v.camera, v.cams_from_world[0]);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  cv::Scalar mean, stddev;
  cv::meanStdDev(a, mean, stddev);
  // Grey values 40 + 175 * (0.6 u1 + 0.4 u2): mean 127.5, and the two-scale
  // blocks give a standard deviation near 175 * sqrt(0.36 + 0.16) / sqrt(12)
  // = 36 before anti-aliasing.
  EXPECT_NEAR(mean[0], 127.5, 10);
  EXPECT_GT(stddev[0], 25);
  // Looking at the far wall (x = +4) from x = -1.5: the centre ray hits it at
  // 5.5 m; moving along it changes the image.
  const cv::Mat c = RenderSyntheticFrame(v.options, v.camera, v.cams_from_world[10]);
  EXPECT_GT(cv::norm(a, c, cv::NORM_L1) / a.total(), 5.0);
}

TEST(SlamSystem, InitialisesAndTracksTheSyntheticSequence) {
  const SyntheticVideo v = MakeSyntheticVideo(VideoOptions());
  const SlamRun r = RunVideo(v, Deterministic());
  ASSERT_TRUE(r.summary.initialised) << r.summary.status;
  // 3 cm per frame at 5.5 m: 1 deg of parallax needs ~10 cm, i.e. 4 frames;
  // the check allows twice that.
  EXPECT_LE(r.summary.init_frame, 8);
  EXPECT_EQ(r.summary.init_reference_frame, 0);
  EXPECT_EQ(r.summary.frames_lost, 0);
  for (int64_t k = r.summary.init_frame; k < 40; ++k) EXPECT_TRUE(r.logs[k].has_pose) << k;
  EXPECT_GE(r.summary.keyframes, 4);
  EXPECT_GT(r.summary.points, 300);
  const TrajectoryErrors e = Ate(v, r);
  // Path: 39 frames x 3 cm = 1.17 m. The bound (1 cm, < 1 % of the path) is
  // about 4x what this configuration measures.
  EXPECT_NEAR(e.truth_length_m, 0.03 * (40 - 1 - r.summary.init_frame), 1e-6);
  EXPECT_LT(e.ate_rmse, 0.01) << "ATE rmse " << e.ate_rmse;
  EXPECT_LT(e.rpe_rot_rmse_deg, 0.1);
  // The map is a valid map model with features on several pyramid levels.
  EXPECT_NO_THROW(r.map.Validate("slam"));
  int high_level = 0;
  for (const auto& [id, kf] : r.map.keyframes()) {
    for (const auto& f : kf.features) high_level += f.level > 0 && f.IsMapped();
  }
  EXPECT_GT(high_level, 50);
  Map m = r.map;
  m.UpdateReprojectionErrors();
  double mean_err = 0;
  for (const auto& [id, p] : m.points()) mean_err += p.error;
  mean_err /= static_cast<double>(m.points().size());
  EXPECT_LT(mean_err, 1.0);  // px; points survive BA culling at chi2 5.99 sigma
}

TEST(SlamSystem, DeterministicWithoutMappingThread) {
  SyntheticVideoOptions vo = VideoOptions();
  vo.num_frames = 18;
  const SyntheticVideo v = MakeSyntheticVideo(vo);
  const SlamRun a = RunVideo(v, Deterministic());
  const SlamRun b = RunVideo(v, Deterministic());
  ASSERT_EQ(a.logs.size(), b.logs.size());
  ASSERT_TRUE(a.summary.initialised);
  for (size_t k = 0; k < a.logs.size(); ++k) {
    EXPECT_EQ(a.logs[k].has_pose, b.logs[k].has_pose);
    EXPECT_EQ(a.logs[k].cam_from_world.translation, b.logs[k].cam_from_world.translation) << k;
    EXPECT_EQ(a.logs[k].cam_from_world.rotation.coeffs(), b.logs[k].cam_from_world.rotation.coeffs());
  }
  EXPECT_EQ(a.summary.points, b.summary.points);
}

TEST(SlamSystem, MetricInitialisationFixesTheBaseline) {
  SyntheticVideoOptions vo = VideoOptions();
  vo.num_frames = 12;
  const SyntheticVideo v = MakeSyntheticVideo(vo);
  SlamOptions o = Deterministic();
  o.init_baseline_m = 0.25;
  const SlamRun r = RunVideo(v, o);
  ASSERT_TRUE(r.summary.initialised);
  EXPECT_TRUE(r.summary.metric_scale);
  // At initialisation the second keyframe is exactly 0.25 m from the first
  // (the world origin); later local BAs hold only the first keyframe fixed,
  // so the scale may drift a little afterwards (4 % by frame 12 here).
  const FrameLog& init = r.logs[r.summary.init_frame];
  ASSERT_TRUE(init.initialised_here);
  EXPECT_NEAR(init.cam_from_world.CentreOfCamFromWorld().norm(), 0.25, 1e-9);
  const auto& kfs = r.map.keyframes();
  ASSERT_GE(kfs.size(), 2u);
  const double baseline = (std::next(kfs.begin())->second.Centre() - kfs.begin()->second.Centre()).norm();
  EXPECT_NEAR(baseline, 0.25, 0.025);
  EXPECT_TRUE(r.map.metadata().metric_scale);
}

// By hand: the displacement prior along the odometry's two axes with the
// random walk's and both ends' variances, the height prior, and no prior
// across segments or keyframes without odometry.
TEST(OdometryCentrePriors, DisplacementsAlongTheAxesAndHeights) {
  FrameOdometry a, b, c;
  a.axes << 1, 0, 0, 0, 0, 1;
  b.axes = a.axes;
  a.centre = Eigen::Vector3d(0, 0, 0);
  b.centre = Eigen::Vector3d(1, 2, 3);
  a.cumulative_variance = 0.1;
  b.cumulative_variance = 0.3;
  a.noise_variance = b.noise_variance = 0.01;
  b.has_height = true;
  b.up = Eigen::Vector3d(0, -1, 0);
  b.height = 2.0;
  b.height_sigma = 0.5;
  c = b;
  c.segment = 1;
  const auto priors = OdometryCentrePriors({{4, &a}, {5, &b}, {7, &c}, {8, nullptr}, {9, &c}});
  // 5 - 4 and the heights of 5, 7 and 9: none across the segments (7 - 5)
  // or a keyframe without odometry (8).
  ASSERT_EQ(priors.size(), 4u);
  EXPECT_EQ(priors[0].keyframe, 5u);
  EXPECT_EQ(priors[0].relative_to, 4u);
  EXPECT_TRUE(priors[0].value.isApprox(Eigen::Vector3d(1, 0, 3)));
  Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
  s << 1, 0, 0, 0, 0, 1, 0, 0, 0;
  EXPECT_TRUE(priors[0].sqrt_information.isApprox(s / std::sqrt(0.22)));
  EXPECT_EQ(priors[1].keyframe, 5u);
  EXPECT_EQ(priors[1].relative_to, kInvalidKeyframeId);
  EXPECT_TRUE(priors[1].value.isApprox(Eigen::Vector3d(0, -2, 0)));
  EXPECT_TRUE(priors[1].sqrt_information.row(0).isApprox(Eigen::RowVector3d(0, -2, 0)));
  EXPECT_TRUE(priors[1].sqrt_information.bottomRows<2>().isZero());
  EXPECT_EQ(priors[2].keyframe, 7u);
  EXPECT_EQ(priors[3].keyframe, 9u);
  EXPECT_EQ(priors[3].relative_to, kInvalidKeyframeId);
  EXPECT_EQ(a.Check(), "");
}

TEST(FrameOdometry, CheckNamesWhatIsWrong) {
  FrameOdometry o;
  EXPECT_EQ(o.Check(), "");
  o.axes << 1, 0, 0, 1, 0, 0;
  EXPECT_NE(o.Check().find("orthonormal"), std::string::npos);
  o = FrameOdometry();
  o.centre.x() = std::nan("");
  EXPECT_NE(o.Check(), "");
  o = FrameOdometry();
  o.has_height = true;
  o.height_sigma = 0.0;
  EXPECT_NE(o.Check().find("height_sigma"), std::string::npos);
  o.height_sigma = 0.1;
  o.up = Eigen::Vector3d(0, 0, 2);
  EXPECT_NE(o.Check().find("unit"), std::string::npos);
}

// A biased altimeter (its heights 0.1 map units above the truth, sigma
// 0.002) lifts the keyframes the local BA frees; without it they stay near
// the truth. Odometry from the ground truth in the SLAM's frame: the first
// camera's, at the metric scale of the initialisation.
TEST(SlamSystem, OdometryHeightsEnterTheLocalBundle) {
  SyntheticVideoOptions vo = VideoOptions();
  vo.num_frames = 30;
  const SyntheticVideo v = MakeSyntheticVideo(vo);
  SlamOptions o = Deterministic();
  o.init_baseline_m = 0.25;
  const SlamRun plain = RunVideo(v, o);
  ASSERT_TRUE(plain.summary.initialised);
  EXPECT_EQ(plain.summary.ba_centre_priors, 0);
  // The SLAM's frame: c_slam = s R0 (c - c0), s = 0.25 / the true baseline.
  const Rigid3d first = v.cams_from_world[plain.summary.init_reference_frame];
  const Eigen::Vector3d c0 = first.CentreOfCamFromWorld();
  const double s =
      0.25 / (v.cams_from_world[plain.summary.init_frame].CentreOfCamFromWorld() - c0).norm();
  const Eigen::Matrix3d r0 = first.rotation.toRotationMatrix();
  auto slam_centre = [&](size_t k) {
    return Eigen::Vector3d(s * r0 * (v.cams_from_world[k].CentreOfCamFromWorld() - c0));
  };
  const Eigen::Vector3d up = r0 * Eigen::Vector3d::UnitZ();
  const double bias = 0.1;
  const SlamRun lifted = RunVideo(v, o, [&](size_t k) {
    FrameOdometry f;
    f.centre = slam_centre(k);
    f.axes.row(0) = (r0 * Eigen::Vector3d::UnitX()).transpose();
    f.axes.row(1) = (r0 * Eigen::Vector3d::UnitY()).transpose();
    f.cumulative_variance = 1e-4 * static_cast<double>(k);
    f.noise_variance = 1e-6;
    f.has_height = true;
    f.up = up;
    f.height = up.dot(slam_centre(k)) + bias;
    f.height_sigma = 0.002;
    return std::optional<FrameOdometry>(f);
  });
  ASSERT_TRUE(lifted.summary.initialised);
  EXPECT_GT(lifted.summary.ba_centre_priors, 0);
  // Keyframes after the two of the initialisation: their height above the
  // truth's, by name (the frame index).
  auto height_error = [&](const SlamRun& r) {
    std::vector<double> e;
    for (const auto& [id, kf] : r.map.keyframes()) {
      if (id <= 2) continue;
      const size_t k = std::stoul(kf.name.substr(1));
      e.push_back(up.dot(kf.Centre()) - up.dot(slam_centre(k)));
    }
    return e;
  };
  const auto e_plain = height_error(plain);
  const auto e_lifted = height_error(lifted);
  ASSERT_GE(e_lifted.size(), 2u);
  for (double e : e_plain) EXPECT_LT(std::abs(e), 0.3 * bias);
  for (double e : e_lifted) EXPECT_GT(e, 0.5 * bias);
}

TEST(SlamSystem, StaticCameraNeverInitialises) {
  SyntheticVideoOptions vo = VideoOptions();
  vo.num_frames = 12;
  vo.velocity = Eigen::Vector3d(0, 0.0002, 0);  // 0.2 mm per frame
  vo.yaw_rate = 0;
  vo.noise_sigma = 2.0;
  const SyntheticVideo v = MakeSyntheticVideo(vo);
  const SlamRun r = RunVideo(v, Deterministic());
  EXPECT_FALSE(r.summary.initialised);
  EXPECT_EQ(r.summary.status, "not initialised: no parallax");
  EXPECT_EQ(r.summary.keyframes, 0);
  EXPECT_EQ(r.summary.points, 0);
  EXPECT_EQ(r.summary.frames_not_initialised, 12);
}

TEST(SlamSystem, RelocalisesAfterBlankFramesAndAJump) {
  SyntheticVideoOptions vo = VideoOptions();
  vo.num_frames = 30;
  const SyntheticVideo v = MakeSyntheticVideo(vo);
  SlamSystem system(v.camera, Deterministic());
  std::vector<FrameLog> logs;
  int64_t index = 0;
  for (size_t k = 0; k < v.cams_from_world.size(); ++k, ++index) {
    const cv::Mat img = RenderSyntheticFrame(v.options, v.camera, v.cams_from_world[k], k);
    logs.push_back(system.ProcessFrame(img, v.timestamps_ns[k], index, "f"));
  }
  ASSERT_TRUE(logs.back().has_pose);
  // Three blank frames: no features, tracking is lost.
  const cv::Mat blank(v.camera.height, v.camera.width, CV_8UC1, cv::Scalar(128));
  for (int k = 0; k < 3; ++k, ++index) {
    const FrameLog l = system.ProcessFrame(blank, v.timestamps_ns.back() + (k + 1) * 50000000LL, index, "blank");
    EXPECT_EQ(l.state, TrackingState::kLost);
    EXPECT_FALSE(l.has_pose);
  }
  // The camera reappears where frame 15 was (a jump of 45 cm back): the
  // motion model is useless, relocalisation must find it.
  const cv::Mat back = RenderSyntheticFrame(v.options, v.camera, v.cams_from_world[15], 999);
  const FrameLog l = system.ProcessFrame(back, v.timestamps_ns.back() + 200000000LL, index, "back");
  ASSERT_TRUE(l.has_pose) << "state " << TrackingStateName(l.state);
  EXPECT_TRUE(l.relocalised);
  ASSERT_TRUE(logs[15].has_pose);
  // Same true pose as frame 15: same estimated pose, up to the map's
  // refinement since then (median depth 1 = about 5.5 m, so 0.002 map units
  // are about 1 cm).
  const double d = (l.cam_from_world.CentreOfCamFromWorld() -
                    logs[15].cam_from_world.CentreOfCamFromWorld()).norm();
  EXPECT_LT(d, 0.002);
  EXPECT_LT(l.cam_from_world.rotation.angularDistance(logs[15].cam_from_world.rotation), 0.2 * M_PI / 180);
  EXPECT_EQ(system.Summary().relocalisations, 1);
}

TEST(SlamSystem, MappingThreadTracksToo) {
  const SyntheticVideo v = MakeSyntheticVideo(VideoOptions());
  SlamOptions o = Deterministic();
  o.mapping_thread = true;
  const SlamRun r = RunVideo(v, o);
  ASSERT_TRUE(r.summary.initialised);
  EXPECT_EQ(r.summary.frames_lost, 0);
  EXPECT_GT(r.summary.ba_runs, 0);
  // Timing-dependent, so a looser bound than the inline run's.
  EXPECT_LT(Ate(v, r).ate_rmse, 0.02);
}

TEST(SlamSystem, SnapshotsAreWrittenAtomicallyEveryNKeyframes) {
  testing::TempDir dir;
  const SyntheticVideo v = MakeSyntheticVideo(VideoOptions());
  SlamOptions o = Deterministic();
  o.snapshot_every = 2;
  o.snapshot_dir = dir.File("snaps");
  std::vector<std::string> written;
  int64_t keyframes = 0;
  {
    SlamSystem system(v.camera, o);
    for (size_t k = 0; k < v.cams_from_world.size(); ++k) {
      system.ProcessFrame(RenderSyntheticFrame(v.options, v.camera, v.cams_from_world[k], k),
                          v.timestamps_ns[k], static_cast<int64_t>(k), "f");
    }
    system.Finish();
    written = system.SnapshotsWritten();
    keyframes = system.Summary().keyframes;
  }
  ASSERT_GE(keyframes, 4);
  EXPECT_EQ(static_cast<int64_t>(written.size()), keyframes / 2);
  int count = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.File("snaps"))) {
    EXPECT_EQ(e.path().extension(), ".amap") << e.path();  // no temporaries left
    ++count;
  }
  EXPECT_EQ(count, static_cast<int>(written.size()));
}

}  // namespace
}  // namespace amloc::slam
