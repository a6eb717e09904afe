#include "amloc/recognition/planar_target.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/recognition/homography.h"
#include "common/test_util.h"

namespace amloc::recognition {
namespace {

TEST(PlanarTarget, AxisViewProjectsCornersByPinholeClosedForm) {
  const VirtualCamera cam;  // 640x360, f = 560, principal point (319.5, 179.5)
  const Eigen::Matrix3d H = ImageFromTargetPlane(cam, AxisView(2.0));
  const Eigen::Vector2d centre = ApplyHomography(H, {0, 0});
  EXPECT_NEAR(centre.x(), 319.5, 1e-12);
  EXPECT_NEAR(centre.y(), 179.5, 1e-12);
  // u = cx + f x / d, v = cy + f y / d.
  const Eigen::Vector2d corner = ApplyHomography(H, {0.5, 0.25});
  EXPECT_NEAR(corner.x(), 319.5 + 560 * 0.5 / 2, 1e-12);
  EXPECT_NEAR(corner.y(), 179.5 + 560 * 0.25 / 2, 1e-12);
}

TEST(PlanarTarget, ArcViewGeometry) {
  const VirtualCamera cam;
  const double a = 0.6, r = 2.0;
  const Rigid3d pose = ArcView(a, r);
  EXPECT_MATRIX_NEAR(pose.CentreOfCamFromWorld(), Eigen::Vector3d(r * std::sin(a), 0, -r * std::cos(a)), 1e-12);
  const Eigen::Matrix3d H = ImageFromTargetPlane(cam, pose);
  const Eigen::Vector2d centre = ApplyHomography(H, {0, 0});
  EXPECT_NEAR(centre.x(), 319.5, 1e-9);
  EXPECT_NEAR(centre.y(), 179.5, 1e-9);
  // Point (x, 0, 0): x_cam = x cos a, z_cam = r - x sin a.
  const double x = 0.3;
  const Eigen::Vector2d p = ApplyHomography(H, {x, 0});
  EXPECT_NEAR(p.x(), 319.5 + 560 * x * std::cos(a) / (r - x * std::sin(a)), 1e-9);
  EXPECT_NEAR(p.y(), 179.5, 1e-9);
}

TEST(PlanarTarget, TextureMapping) {
  const PlanarTarget target;  // 1 m x 0.5 m
  const Eigen::Matrix3d T = TargetPlaneFromTexture(target, 200, 100);
  // Texel (0, 0) centre is 0.5 texel = 2.5 mm inside the top-left corner.
  const Eigen::Vector2d p = ApplyHomography(T, {0, 0});
  EXPECT_NEAR(p.x(), -0.5 + 0.0025, 1e-12);
  EXPECT_NEAR(p.y(), -0.25 + 0.0025, 1e-12);
  const Eigen::Vector2d c = ApplyHomography(T, {99.5, 49.5});
  EXPECT_NEAR(c.norm(), 0.0, 1e-12);
}

TEST(RenderTarget, BlockLandsWhereTheHomographySays) {
  // Black texture with a white 20x20-texel block centred on the target
  // centre: 0.1 m = 28 px wide at 2 m with f = 560.
  GrayImage tex(200, 100, 0);
  for (int y = 40; y < 60; ++y)
    for (int x = 90; x < 110; ++x) tex.at(x, y) = 255;
  RenderOptions ro;
  ro.noise_sigma = 0;
  ro.mipmap = false;
  double visible = 0;
  const GrayImage img = RenderTarget(tex, PlanarTarget{}, VirtualCamera{}, AxisView(2.0), ro, 1, &visible);
  ASSERT_EQ(img.width, 640);
  ASSERT_EQ(img.height, 360);
  EXPECT_NEAR(visible, 1.0, 1e-12);
  EXPECT_EQ(img.at(319, 179), 255);
  EXPECT_EQ(img.at(319 + 10, 179 - 10), 255);  // inside the 28 px block
  EXPECT_EQ(img.at(319 + 20, 179), 0);         // outside the block, on the target
  EXPECT_EQ(img.at(10, 10), 128);              // background
  // Block edge: u = 319.5 + 560 * 0.05 / 2 = 333.5; pixels 333 / 334 straddle it.
  EXPECT_GT(img.at(332, 179), 200);
  EXPECT_LT(img.at(335, 179), 55);
}

TEST(RenderTarget, NoiseIsSeeded) {
  const GrayImage tex(64, 32, 100);
  const RenderOptions ro;  // noise 2 grey levels
  const GrayImage a = RenderTarget(tex, PlanarTarget{}, VirtualCamera{}, AxisView(2.0), ro, 5);
  const GrayImage b = RenderTarget(tex, PlanarTarget{}, VirtualCamera{}, AxisView(2.0), ro, 5);
  const GrayImage c = RenderTarget(tex, PlanarTarget{}, VirtualCamera{}, AxisView(2.0), ro, 6);
  EXPECT_EQ(a.data, b.data);
  EXPECT_NE(a.data, c.data);
}

TEST(TargetVisibleFraction, BehindAndTooClose) {
  const PlanarTarget target;
  const VirtualCamera cam;
  EXPECT_NEAR(TargetVisibleFraction(target, cam, AxisView(2.0)), 1.0, 1e-12);
  // Target behind the camera (camera at z = +1 looking along +z).
  EXPECT_EQ(TargetVisibleFraction(target, cam, AxisView(-1.0)), 0.0);
  // 1 cm away only the very centre is inside the image.
  EXPECT_LT(TargetVisibleFraction(target, cam, AxisView(0.01)), 0.05);
}

TEST(CropToAspect, CentralCrop) {
  GrayImage img(100, 100, 0);
  img.at(50, 50) = 7;
  const GrayImage c = CropToAspect(img, 2.0);
  EXPECT_EQ(c.width, 100);
  EXPECT_EQ(c.height, 50);
  EXPECT_EQ(c.at(50, 25), 7);  // offset (0, 25)
}

}  // namespace
}  // namespace amloc::recognition
