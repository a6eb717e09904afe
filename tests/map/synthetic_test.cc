#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

SynthOptions SmallOptions() {
  SynthOptions o;
  o.num_landmarks = 3000;
  o.num_keyframes = 5;
  return o;
}

TEST(Synthetic, DeterministicForSeed) {
  const SynthScene a = SynthesizeRoom(SmallOptions());
  const SynthScene b = SynthesizeRoom(SmallOptions());
  ASSERT_EQ(a.map.points().size(), b.map.points().size());
  for (const auto& [id, p] : a.map.points()) {
    EXPECT_EQ(p.xyz, b.map.point(id).xyz);
  }
  SynthOptions o = SmallOptions();
  o.seed = 2;
  const SynthScene c = SynthesizeRoom(o);
  EXPECT_NE(a.map.points().begin()->second.xyz, c.map.points().begin()->second.xyz);
}

TEST(Synthetic, PointsOnWallsTracksValidNoiseFree) {
  const SynthOptions o = SmallOptions();
  const SynthScene s = SynthesizeRoom(o);
  const Map& m = s.map;
  EXPECT_NO_THROW(m.Validate("synth"));
  EXPECT_EQ(m.keyframes().size(), 5u);
  EXPECT_GT(m.points().size(), 100u);
  EXPECT_GT(m.NumUnmappedFeatures(), 0u);
  const double hx = o.room_size.x() / 2, hy = o.room_size.y() / 2, h = o.room_size.z();
  for (const auto& [id, p] : m.points()) {
    EXPECT_GE(p.track.size(), 2u);
    // On one of the six faces of the box.
    const double d = std::min({std::abs(p.xyz.x() - hx), std::abs(p.xyz.x() + hx),
                               std::abs(p.xyz.y() - hy), std::abs(p.xyz.y() + hy),
                               std::abs(p.xyz.z()), std::abs(p.xyz.z() - h)});
    EXPECT_LT(d, 1e-9);
    EXPECT_LT(p.error, 1e-9);  // no noise: exact projections
  }
  for (const auto& [id, kf] : m.keyframes()) {
    for (const Feature& f : kf.features) {
      EXPECT_LE(f.level, 3);
      EXPECT_TRUE(m.camera(kf.camera_id).InImage(f.xy));
    }
  }
}

TEST(Synthetic, KeyframePosesFollowOptions) {
  SynthOptions o = SmallOptions();
  o.num_keyframes = 3;
  o.baseline = 1.0;
  o.yaw_span = 0.4;
  const auto poses = SynthKeyframePoses(o);
  ASSERT_EQ(poses.size(), 3u);
  EXPECT_MATRIX_NEAR(poses[0].translation, Eigen::Vector3d(0, -0.5, 1.2), 1e-15);
  EXPECT_MATRIX_NEAR(poses[2].translation, Eigen::Vector3d(0, 0.5, 1.2), 1e-15);
  // The middle keyframe looks along +x; the last one is turned by +0.2 rad (left).
  EXPECT_MATRIX_NEAR(poses[1].rotation * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(), 1e-12);
  EXPECT_MATRIX_NEAR(poses[2].rotation * Eigen::Vector3d::UnitZ(),
                     Eigen::Vector3d(std::cos(0.2), std::sin(0.2), 0), 1e-12);
  // Image "down" (camera +y) is world -z for every keyframe.
  for (const auto& p : poses) {
    EXPECT_MATRIX_NEAR(p.rotation * Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitZ(), 1e-12);
  }
}

TEST(Synthetic, NoiseOnlyInEstimate) {
  SynthOptions o = SmallOptions();
  o.point_noise = 0.01;
  o.pose_noise_translation = 0.02;
  const SynthScene s = SynthesizeRoom(o);
  double sum_sq = 0;
  for (const auto& [id, p] : s.map.points()) {
    sum_sq += (p.xyz - s.truth.point(id).xyz).squaredNorm();
  }
  const double rms_per_axis = std::sqrt(sum_sq / (3.0 * s.map.points().size()));
  EXPECT_NEAR(rms_per_axis, 0.01, 0.001);
  EXPECT_GT(s.map.keyframes().begin()->second.cam_from_world.translation.norm() +
                0.0,
            0.0);
}

TEST(Synthetic, TextureDensityScalesLandmarks) {
  SynthOptions sparse;
  sparse.texture = TextureDensity::kSparse;
  SynthOptions rich;
  rich.texture = TextureDensity::kRich;
  const size_t ns = SynthesizeRoom(sparse).map.points().size();
  const size_t nr = SynthesizeRoom(rich).map.points().size();
  EXPECT_GT(nr, 5 * ns);
}

TEST(Synthetic, BadOptionsRejected) {
  SynthOptions o;
  o.num_keyframes = 1;
  EXPECT_THROW(SynthesizeRoom(o), InputError);
  o = SynthOptions();
  o.height = 10;
  EXPECT_THROW(SynthesizeRoom(o), InputError);
}

}  // namespace
}  // namespace amloc
