#include "amloc/criteria/trials.h"

#include "amloc/core/error.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

SynthScene RichRoom(uint64_t seed) {
  SynthOptions so;
  so.seed = seed;
  so.texture = TextureDensity::kRich;
  so.rich_density = 15.0;
  return SynthesizeRoom(so);
}

Rigid3d KeyframePose(const Map& map, keyframe_t id) {
  return map.keyframe(id).cam_from_world.Inverse();
}

TEST(TrialScene, RecognitionProbabilityHandValues) {
  // One point at the origin seen by keyframe 1 from (0, 0, -2) at level 0.
  Map map;
  map.AddCamera(Camera::Pinhole(1, 640, 480, 500, 500, 320, 240));
  for (keyframe_t id : {1u, 2u}) {
    Keyframe kf;
    kf.id = id;
    kf.camera_id = 1;
    kf.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(),
                                Eigen::Vector3d(id == 1 ? 0.0 : 0.5, 0, 2.0));
    Feature f;
    f.xy = Eigen::Vector2d(320, 240);
    f.level = 0;
    kf.features.push_back(f);
    map.AddKeyframe(kf);
  }
  Point3D p;
  p.xyz = Eigen::Vector3d::Zero();
  const point3D_t pid = map.AddPoint(p);
  map.AddObservation(pid, {2, 0});
  map.AddObservation(pid, {1, 0});
  const TrialScene scene(map, map, RecognitionModel());
  ASSERT_EQ(scene.points().size(), 1u);
  EXPECT_TRUE(scene.points()[0].has_source);
  // Source = keyframe 1 (smallest id), centre (0, 0, -2).
  EXPECT_MATRIX_NEAR(scene.points()[0].source_centre, Eigen::Vector3d(0, 0, -2), 1e-12);
  // At the source centre: cos = 1, s = 1 in [0.2, 1.5] -> p = 1.
  EXPECT_NEAR(scene.RecognitionProbability(0, Eigen::Vector3d(0, 0, -2)), 1.0, 1e-12);
  // Twice as far on the same ray: s = 2 -> (2.5 - 2) / (2.5 - 1.5) = 0.5.
  EXPECT_NEAR(scene.RecognitionProbability(0, Eigen::Vector3d(0, 0, -4)), 0.5, 1e-12);
  // 60 degrees off the normal at the same distance: cos = 0.5, s = 1.
  EXPECT_NEAR(scene.RecognitionProbability(
                  0, Eigen::Vector3d(2 * std::sin(M_PI / 3), 0, -2 * std::cos(M_PI / 3))),
              0.5, 1e-12);
  // From behind: 0.
  EXPECT_EQ(scene.RecognitionProbability(0, Eigen::Vector3d(0, 0, 2)), 0.0);
}

TEST(TrialScene, KeyframePoseLocalizesFacingAwayDoesNot) {
  const SynthScene room = RichRoom(11);
  const TrialScene scene(room.truth, room.map, RecognitionModel());
  TrialOptions opts;
  opts.repetitions = 4;
  const Rigid3d pose = KeyframePose(room.truth, 3);
  const TrialSummary good = scene.RunTrials(pose, std::nullopt, opts);
  EXPECT_EQ(good.repetitions, 4);
  EXPECT_EQ(good.successes, 4);
  EXPECT_DOUBLE_EQ(good.success_rate, 1.0);
  EXPECT_GT(good.mean_inliers, opts.min_inliers);
  EXPECT_LT(good.median_position_error, opts.max_position_error);
  EXPECT_LT(good.median_rotation_error_deg, opts.max_rotation_error_deg);

  // Turned by 180 degrees about the vertical: it sees the opposite wall, whose
  // points were all observed from the other side (p_alpha = 0).
  Rigid3d away = pose;
  away.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ())) *
                  pose.rotation;
  const TrialSummary bad = scene.RunTrials(away, std::nullopt, opts);
  EXPECT_EQ(bad.successes, 0);
  EXPECT_EQ(bad.mean_recognised, 0.0);
}

TEST(TrialScene, OutlierShareAndDeterminism) {
  const SynthScene room = RichRoom(12);
  const TrialScene scene(room.truth, room.map, RecognitionModel());
  TrialOptions opts;
  opts.outlier_share = 0.25;  // outliers = round(n_in * 1/3)
  const Rigid3d pose = KeyframePose(room.truth, 2);
  const TrialOutcome a = scene.RunTrial(pose, std::nullopt, opts, 99);
  const TrialOutcome b = scene.RunTrial(pose, std::nullopt, opts, 99);
  EXPECT_EQ(a.matches, a.recognised + static_cast<int>(std::lround(a.recognised / 3.0)));
  EXPECT_GT(a.recognised, 0);
  EXPECT_LE(a.recognised, a.visible_points);
  EXPECT_EQ(a.success, b.success);
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.position_error, b.position_error);
  EXPECT_TRUE(a.success);
  // Inliers: at most the recognised matches plus a few lucky outliers.
  EXPECT_LE(a.inliers, a.matches);
}

TEST(TrialScene, MotionPriorStartAndThresholds) {
  const SynthScene room = RichRoom(13);
  const TrialScene scene(room.truth, room.map, RecognitionModel());
  TrialOptions opts;
  opts.repetitions = 3;
  opts.use_motion_prior = true;
  const Rigid3d pose = KeyframePose(room.truth, 4);
  EXPECT_EQ(scene.RunTrials(pose, std::nullopt, opts).successes, 3);
  // An impossible position threshold fails every repetition.
  opts.max_position_error = 1e-9;
  EXPECT_EQ(scene.RunTrials(pose, pose, opts).successes, 0);
  // Too many required inliers fails too.
  opts.max_position_error = 0.05;
  opts.min_inliers = 100000;
  EXPECT_EQ(scene.RunTrials(pose, pose, opts).successes, 0);
  opts.outlier_share = 1.0;
  EXPECT_FALSE(opts.Check().empty());
  EXPECT_THROW(scene.RunTrial(pose, pose, opts, 1), InputError);
}

TEST(MixSeed, DistinctKeysGiveDistinctSeeds) {
  EXPECT_NE(MixSeed(1, 0), MixSeed(1, 1));
  EXPECT_NE(MixSeed(1, 0), MixSeed(2, 0));
  EXPECT_EQ(MixSeed(5, 7), MixSeed(5, 7));
}

}  // namespace
}  // namespace amloc
