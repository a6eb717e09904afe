#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/rng.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/geometry/triangulation.h"
#include "common/test_util.h"

namespace amloc {
namespace {

TEST(Rigid3d, ComposeInverseAndCentre) {
  // 90 degrees about z: x -> y, y -> -x.
  const Eigen::Quaterniond rz(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  const Rigid3d cam_from_world(rz, Eigen::Vector3d(1, 0, 0));
  EXPECT_MATRIX_NEAR(cam_from_world * Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(1, 1, 0), 1e-12);
  // Centre c satisfies R c + t = 0: R c = (-1, 0, 0) -> c = R^T (-1, 0, 0) = (0, 1, 0).
  EXPECT_MATRIX_NEAR(cam_from_world.CentreOfCamFromWorld(), Eigen::Vector3d(0, 1, 0), 1e-12);
  const Rigid3d id = cam_from_world * cam_from_world.Inverse();
  EXPECT_MATRIX_NEAR(id.translation, Eigen::Vector3d::Zero(), 1e-12);
  EXPECT_NEAR(RotationAngleBetween(id.rotation, Eigen::Quaterniond::Identity()), 0.0, 1e-7);
  const Rigid3d m = Rigid3d::FromMatrix(cam_from_world.ToMatrix());
  EXPECT_MATRIX_NEAR(m.translation, cam_from_world.translation, 1e-15);
  EXPECT_NEAR(RotationAngleBetween(m.rotation, rz), 0.0, 1e-7);
}

TEST(Rigid3d, RotationAngle) {
  const Eigen::Quaterniond a(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()));
  const Eigen::Quaterniond b(Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitX()));
  EXPECT_NEAR(RotationAngleBetween(a, b), 0.5, 1e-12);
}

TEST(Rigid3d, LookAtPointsOpticalAxisAtTarget) {
  const Eigen::Vector3d eye(1, 2, 1.5), target(5, 2, 1.5);
  const Rigid3d cam_from_world = LookAt(eye, target, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d t = cam_from_world * target;
  EXPECT_NEAR(t.x(), 0, 1e-12);
  EXPECT_NEAR(t.y(), 0, 1e-12);
  EXPECT_NEAR(t.z(), 4, 1e-12);
  // A point above the target appears above the image centre (negative y).
  EXPECT_LT((cam_from_world * Eigen::Vector3d(5, 2, 2.5)).y(), 0);
  EXPECT_MATRIX_NEAR(cam_from_world.CentreOfCamFromWorld(), eye, 1e-12);
}

TEST(Camera, PinholeProjectionByHand) {
  const Camera c = Camera::Pinhole(1, 640, 360, 500, 400, 320, 180);
  const auto px = c.Project(Eigen::Vector3d(1, -0.5, 2));
  ASSERT_TRUE(px.has_value());
  EXPECT_NEAR(px->x(), 500 * 0.5 + 320, 1e-12);
  EXPECT_NEAR(px->y(), 400 * -0.25 + 180, 1e-12);
  EXPECT_FALSE(c.Project(Eigen::Vector3d(0, 0, -1)).has_value());
  EXPECT_FALSE(c.Project(Eigen::Vector3d(0, 0, 0)).has_value());
  EXPECT_TRUE(c.InImage({0, 0}));
  EXPECT_FALSE(c.InImage({640, 10}));
  EXPECT_FALSE(c.InImage({10, -0.001}));
}

TEST(Camera, OpenCVDistortionByHand) {
  Camera c;
  c.id = 2;
  c.model = CameraModelId::kOpenCV;
  c.width = 752;
  c.height = 480;
  const double fx = 458.654, fy = 457.296, cx = 367.215, cy = 248.375;
  const double k1 = -0.28340811, k2 = 0.07395907, p1 = 0.00019359, p2 = 1.76187114e-05;
  c.params = {fx, fy, cx, cy, k1, k2, p1, p2};
  const double u = 0.3, v = -0.2;
  const double r2 = u * u + v * v;
  const double radial = 1 + k1 * r2 + k2 * r2 * r2;
  const double xd = u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u);
  const double yd = v * radial + p1 * (r2 + 2 * v * v) + 2 * p2 * u * v;
  const Eigen::Vector2d px = c.ImgFromCam({u, v});
  EXPECT_NEAR(px.x(), fx * xd + cx, 1e-10);
  EXPECT_NEAR(px.y(), fy * yd + cy, 1e-10);
  const Eigen::Vector2d back = c.CamFromImg(px);
  EXPECT_NEAR(back.x(), u, 1e-10);
  EXPECT_NEAR(back.y(), v, 1e-10);
}

TEST(Camera, RadialModelsRoundTrip) {
  Rng rng(3);
  for (CameraModelId m : {CameraModelId::kSimplePinhole, CameraModelId::kSimpleRadial,
                          CameraModelId::kRadial}) {
    Camera c;
    c.id = 1;
    c.model = m;
    c.width = 640;
    c.height = 480;
    c.params = {500, 320, 240};
    if (m == CameraModelId::kSimpleRadial) c.params.push_back(-0.1);
    if (m == CameraModelId::kRadial) c.params.insert(c.params.end(), {-0.1, 0.02});
    EXPECT_EQ(c.Check(), "");
    for (int i = 0; i < 20; ++i) {
      const Eigen::Vector2d n(rng.Uniform(-0.5, 0.5), rng.Uniform(-0.4, 0.4));
      const Eigen::Vector2d back = c.CamFromImg(c.ImgFromCam(n));
      EXPECT_NEAR((back - n).norm(), 0, 1e-9);
    }
    EXPECT_DOUBLE_EQ(c.FocalX(), 500);
    EXPECT_DOUBLE_EQ(c.FocalY(), 500);
    EXPECT_DOUBLE_EQ(c.PrincipalY(), 240);
  }
}

TEST(Camera, CheckNamesTheBadField) {
  Camera c = Camera::Pinhole(1, 640, 360, 500, 500, 320, 180);
  std::string field;
  EXPECT_EQ(c.Check(&field), "");
  c.params[0] = 0;
  EXPECT_NE(c.Check(&field), "");
  EXPECT_EQ(field, "params");
  c.params[0] = 500;
  c.width = 0;
  EXPECT_NE(c.Check(&field), "");
  EXPECT_EQ(field, "width");
  c.width = 640;
  c.params.pop_back();
  EXPECT_NE(c.Check(&field), "");
  EXPECT_EQ(field, "params");
}

TEST(CameraModel, NamesAndColmapIds) {
  EXPECT_EQ(CameraModelName(CameraModelId::kOpenCV), "OPENCV");
  EXPECT_EQ(*CameraModelFromName("SIMPLE_RADIAL"), CameraModelId::kSimpleRadial);
  EXPECT_FALSE(CameraModelFromName("FISHEYE").has_value());
  // COLMAP: SIMPLE_PINHOLE=0, PINHOLE=1, SIMPLE_RADIAL=2, RADIAL=3, OPENCV=4.
  EXPECT_EQ(CameraModelColmapId(CameraModelId::kRadial), 3);
  EXPECT_EQ(*CameraModelFromColmapId(4), CameraModelId::kOpenCV);
  EXPECT_FALSE(CameraModelFromColmapId(5).has_value());
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kOpenCV), 8u);
}

TEST(Triangulation, RecoversPointFromTwoViews) {
  const Eigen::Vector3d X(0.3, -0.2, 4.0);
  const Rigid3d c1;  // identity
  const Rigid3d c2(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY())),
                   Eigen::Vector3d(-0.5, 0, 0));
  std::vector<Eigen::Vector2d> obs;
  for (const Rigid3d& c : {c1, c2}) {
    const Eigen::Vector3d p = c * X;
    obs.emplace_back(p.x() / p.z(), p.y() / p.z());
  }
  const auto est = TriangulatePoint({c1, c2}, obs);
  ASSERT_TRUE(est.has_value());
  EXPECT_MATRIX_NEAR(*est, X, 1e-9);
  // Same camera twice: degenerate (no baseline) -> point at infinity or garbage rejected.
  EXPECT_FALSE(TriangulatePoint({c1}, {obs[0]}).has_value());
}

TEST(Triangulation, AngleOfRightIsoscelesTriangle) {
  // Rays from (0,0,0) to (1,0,0) and (0,1,0): 90 degrees.
  EXPECT_NEAR(TriangulationAngle({1, 0, 0}, {0, 1, 0}, {0, 0, 0}), M_PI / 2, 1e-12);
  // Baseline 2 at distance 1: each half-angle 45 deg -> 90 deg.
  EXPECT_NEAR(TriangulationAngle({-1, 0, 0}, {1, 0, 0}, {0, 1, 0}), M_PI / 2, 1e-12);
  // Tiny angle: baseline 1e-6 at distance 1.
  EXPECT_NEAR(TriangulationAngle({0, 0, 0}, {1e-6, 0, 0}, {0, 0, 1}), 1e-6, 1e-15);
}

}  // namespace
}  // namespace amloc
