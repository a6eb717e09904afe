#include "amloc/sim/features.h"
#include "amloc/sim/texture.h"

#include <cmath>
#include <map>

#include <gtest/gtest.h>

#include "amloc/sim/vehicle.h"
#include "common/test_util.h"

namespace amloc::sim {
namespace {

// A wall at x = 5 facing -x (u = -y, v = +z; y in [-3, 3], z in [-2, 4])
// carrying marks at known world points (5, y, z): texture a = 3 - y, b = z + 2.
World MarkedWall(const std::vector<Eigen::Vector2d>& yz, double radius = 0.05) {
  World w;
  TextureSpec spec;
  spec.type = TextureType::kMarks;
  spec.base = 0.8;
  for (const auto& p : yz) spec.marks.push_back(Eigen::Vector3d(3 - p.x(), p.y() + 2, radius));
  w.AddTexture("marks", spec);
  w.AddPlane("wall", Eigen::Vector3d(5, 3, -2), Eigen::Vector3d(0, -6, 0),
             Eigen::Vector3d(0, 0, 6), 0);
  return w;
}

Rigid3d LookingPlusX(const Eigen::Vector3d& position) {
  return ForwardCamFromBody() * WorldFromBody(position, 0.0).Inverse();
}

TEST(Landmarks, FromMarksBlobsAndCheckers) {
  World w = MarkedWall({{0, 1}, {1, 2}});
  auto lms = SampleLandmarks(w);
  ASSERT_EQ(lms.size(), 2u);
  EXPECT_EQ(lms[0].id, 0u);
  EXPECT_EQ(lms[1].id, 1u);
  EXPECT_MATRIX_NEAR(lms[0].position, Eigen::Vector3d(5, 0, 1), 1e-12);
  EXPECT_MATRIX_NEAR(lms[1].position, Eigen::Vector3d(5, 1, 2), 1e-12);
  EXPECT_MATRIX_NEAR(lms[0].normal, Eigen::Vector3d(-1, 0, 0), 1e-12);
  // A 1 x 1 m checker with 0.25 m cells has 3 x 3 inner corners.
  TextureSpec checker;
  checker.type = TextureType::kChecker;
  checker.cell = 0.25;
  const int t = w.AddTexture("c", checker);
  w.AddPlane("board", Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0),
             Eigen::Vector3d(0, 1, 0), t);
  // Blobs: round(density * area) marks.
  TextureSpec blobs;
  blobs.type = TextureType::kBlobs;
  blobs.density = 7.3;
  const int tb = w.AddTexture("b", blobs);
  w.AddPlane("blobs", Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(2, 0, 0),
             Eigen::Vector3d(0, 1.5, 0), tb);
  lms = SampleLandmarks(w);
  ASSERT_GE(lms.size(), 2u + 9u + 22u);  // 7.3 * 3 = 21.9 -> 22 marks
  EXPECT_MATRIX_NEAR(lms[2].position, Eigen::Vector3d(0.25, 0.25, 0), 1e-12);
  EXPECT_MATRIX_NEAR(lms[10].position, Eigen::Vector3d(0.75, 0.75, 0), 1e-12);
  // The blob plane: 22 mark centres (size in the radius range), and for each
  // square mark up to four corners (size = radius / 2) at radius * sqrt(2)
  // from its centre, inside the 2 x 1.5 m plane.
  const auto marks = GenerateBlobs(blobs, w.surfaces.back(), int(w.surfaces.size()) - 1);
  ASSERT_EQ(marks.size(), 22u);
  size_t squares = 0, centres = 0, corners = 0;
  for (const Blob& b : marks) squares += b.square ? 1 : 0;
  ASSERT_GT(squares, 0u);  // the default shapes are mixed
  for (size_t i = 11; i < lms.size(); ++i) {
    EXPECT_NEAR(lms[i].position.z(), 3.0, 1e-12);
    EXPECT_GE(lms[i].position.x(), -1e-12);
    EXPECT_LE(lms[i].position.x(), 2.0 + 1e-12);
    EXPECT_GE(lms[i].position.y(), -1e-12);
    EXPECT_LE(lms[i].position.y(), 1.5 + 1e-12);
    bool is_centre = false, is_corner = false;
    for (const Blob& b : marks) {
      const Eigen::Vector3d centre(b.a, b.b, 3.0);
      const double d = (lms[i].position - centre).norm();
      if (d < 1e-9 && std::abs(lms[i].size - b.radius) < 1e-12) is_centre = true;
      if (b.square && std::abs(d - std::sqrt(2.0) * b.radius) < 1e-9 &&
          std::abs(lms[i].size - 0.5 * b.radius) < 1e-12)
        is_corner = true;
    }
    EXPECT_TRUE(is_centre || is_corner) << "landmark " << i;
    centres += is_centre ? 1 : 0;
    corners += is_corner ? 1 : 0;
  }
  EXPECT_EQ(centres, 22u);
  EXPECT_EQ(centres + corners, lms.size() - 11);
  EXPECT_LE(corners, 4 * squares);
  EXPECT_GT(corners, 0u);
}

TEST(FeatureSimulator, VisibilityAndOcclusionByConstruction) {
  // Marks at z = 1 (camera height) for y = -2 .. 2; a box at x in [2, 2.5],
  // y in [-0.5, 0.5], z in [0, 2] hides exactly the marks whose ray from
  // (0, 0, 1) enters its -x face (|y| * 2 / 5 <= 0.5, |y| <= 1.25) or leaves
  // through its +x face (|y| * 2.5 / 5 <= 0.5, |y| <= 1); the rays of
  // |y| = 1.5 cross the planes y = +-0.5 at x = 1.67 < 2, beside the box.
  // So y = -1, 0, 1 are hidden and y = -2, -1.5, 1.5, 2 visible.
  const std::vector<double> ys = {-2, -1.5, -1, 0, 1, 1.5, 2};
  std::vector<Eigen::Vector2d> yz;
  for (double y : ys) yz.emplace_back(y, 1.0);
  // 2.9 m to the side at 5 m: x_n = -0.58 < -320 / 560 -> outside the image.
  yz.emplace_back(2.9, 1.0);
  World w = MarkedWall(yz);
  const int plain = w.AddTexture("plain", TextureSpec{});  // no landmarks
  w.AddBox("box", Eigen::Vector3d(2, -0.5, 0), Eigen::Vector3d(2.5, 0.5, 2), plain);
  const FeatureSimulator sim(w);
  const Camera cam = Camera::Pinhole(0, 640, 360, 560, 560, 320, 180);
  FeatureOptions o;
  o.use_recognition = false;
  o.pixel_noise = 0.0;
  const Rigid3d pose = LookingPlusX(Eigen::Vector3d(0, 0, 1));
  const FeatureFrame f = sim.Observe(cam, pose, 0, o);
  std::vector<point3D_t> seen;
  for (const auto& feat : f.features) seen.push_back(feat.landmark_id);
  EXPECT_EQ(seen, (std::vector<point3D_t>{0, 1, 5, 6}));
  EXPECT_EQ(f.summary.num_landmarks, 8u);
  EXPECT_EQ(f.summary.num_in_image, 7u);
  EXPECT_EQ(f.summary.num_occluded, 3u);
  EXPECT_EQ(f.summary.num_detected, 4u);
  for (const auto& feat : f.features) {
    const auto px = cam.Project(pose * sim.landmarks()[feat.landmark_id].position);
    ASSERT_TRUE(px);
    EXPECT_MATRIX_NEAR(feat.xy_true, *px, 1e-9);
    EXPECT_MATRIX_NEAR(feat.xy, *px, 0.0);
    EXPECT_NEAR(feat.depth, 5.0, 1e-12);
  }
  // Without occlusion checks all 7 in the image count.
  o.check_occlusion = false;
  EXPECT_EQ(sim.Observe(cam, pose, 0, o).features.size(), 7u);
  // Facing away: nothing.
  const Rigid3d away = ForwardCamFromBody() * WorldFromBody(Eigen::Vector3d(0, 0, 1), M_PI).Inverse();
  EXPECT_EQ(sim.Observe(cam, away, 0, o).summary.num_in_image, 0u);
}

TEST(FeatureSimulator, RecognitionProbabilityClosedForm) {
  // One mark of radius 5 cm at (5, 0, 1). f = 560, reference 4 px:
  // d_ref = 0.05 * 560 / 4 = 7 m.
  const World w = MarkedWall({{0, 1}}, 0.05);
  const FeatureSimulator sim(w);
  const Camera cam = Camera::Pinhole(0, 640, 360, 560, 560, 320, 180);
  FeatureOptions o;
  o.pixel_noise = 0.0;
  // Frontal at 5 m: s = 5 / 7 in [0.25, 2] -> p = 1.
  auto f = sim.Observe(cam, LookingPlusX(Eigen::Vector3d(0, 0, 1)), 0, o);
  ASSERT_EQ(f.features.size(), 1u);
  EXPECT_NEAR(f.features[0].probability, 1.0, 1e-12);
  // From (0, 3, 1): alpha with cos = 5 / sqrt(34); distance sqrt(34) = 5.83,
  // s = 0.833 -> p = cos alpha.
  const Rigid3d oblique = LookAt(Eigen::Vector3d(0, 3, 1), Eigen::Vector3d(5, 0, 1),
                                 Eigen::Vector3d(0, 0, 1));
  o.use_recognition = true;
  double p = -1;
  for (uint64_t k = 0; k < 50 && p < 0; ++k) {
    f = sim.Observe(cam, oblique, k, o);
    if (!f.features.empty()) p = f.features[0].probability;
  }
  EXPECT_NEAR(p, 5.0 / std::sqrt(34.0), 1e-12);
  // Very close: at 1.2 m, s = 0.171 on the rising ramp [0.125, 0.25]:
  // p = (0.171 - 0.125) / 0.125; the empirical detection rate matches.
  const double d = 1.2, s = d / 7.0, expect = (s - 0.125) / 0.125;
  EXPECT_NEAR(ScaleTerm(s, o.scale_breakpoints), expect, 1e-12);
  int detected = 0;
  const int n = 4000;
  for (int k = 0; k < n; ++k)
    detected += static_cast<int>(
        sim.Observe(cam, LookingPlusX(Eigen::Vector3d(5 - d, 0, 1)), k, o).features.size());
  EXPECT_NEAR(static_cast<double>(detected) / n, expect, 4 * std::sqrt(expect * (1 - expect) / n));
  // Far: at 30 m, s = 4.3 > 4 -> never.
  EXPECT_EQ(ScaleTerm(30.0 / 7.0, o.scale_breakpoints), 0.0);
  EXPECT_NEAR(ScaleTerm(3.0, o.scale_breakpoints), 0.5, 1e-12);
}

TEST(FeatureSimulator, SeededNoiseAndLevels) {
  const World w = MarkedWall({{0, 1}, {0.5, 1.5}, {-0.5, 0.5}}, 0.05);
  const FeatureSimulator sim(w);
  const Camera cam = Camera::Pinhole(0, 640, 360, 560, 560, 320, 180);
  FeatureOptions o;
  o.pixel_noise = 1.0;
  o.use_recognition = false;
  const Rigid3d pose = LookingPlusX(Eigen::Vector3d(0, 0, 1));
  const auto a = sim.Observe(cam, pose, 3, o), b = sim.Observe(cam, pose, 3, o);
  const auto c = sim.Observe(cam, pose, 4, o);
  ASSERT_EQ(a.features.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(a.features[i].xy, b.features[i].xy);
    EXPECT_NE(a.features[i].xy, c.features[i].xy);
    // Apparent radius 0.05 * 560 / 5 = 5.6 px: log2(5.6 / 4) = 0.49 -> level 0.
    EXPECT_EQ(a.features[i].level, 0);
  }
  // At 1 m: 28 px, log2(7) = 2.8 -> level 3.
  const auto near = sim.Observe(cam, LookingPlusX(Eigen::Vector3d(4, 0, 1)), 0, o);
  ASSERT_FALSE(near.features.empty());
  EXPECT_EQ(near.features[0].level, 3);
}

}  // namespace
}  // namespace amloc::sim
