#include "amloc/criteria/fisher.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/rng.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;

Camera TestPinhole() { return Camera::Pinhole(1, 640, 480, 500.0, 520.0, 320.0, 240.0); }

Camera TestOpenCV() {
  Camera c;
  c.id = 2;
  c.model = CameraModelId::kOpenCV;
  c.width = 640;
  c.height = 480;
  c.params = {500.0, 510.0, 320.0, 240.0, -0.2, 0.05, 0.001, -0.002};
  return c;
}

Rigid3d SomePose() {
  const Eigen::Quaterniond q =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, -1.0, 0.4).normalized()));
  return Rigid3d(q, Eigen::Vector3d(0.5, -0.2, 1.0));
}

// A map with `n` points in front of `world_from_cam`, seeded.
Map PointsInFront(const Rigid3d& world_from_cam, int n, uint64_t seed, const Camera& cam) {
  Map map;
  map.AddCamera(cam);
  Rng rng(seed);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p_cam(rng.Uniform(-1.5, 1.5), rng.Uniform(-1.0, 1.0),
                                rng.Uniform(2.0, 6.0));
    Point3D p;
    p.xyz = world_from_cam * p_cam;
    map.AddPoint(p);
  }
  return map;
}

void CheckJacobiansNumerically(const Camera& camera) {
  const Rigid3d pose = SomePose();
  const Eigen::Vector3d X = pose * Eigen::Vector3d(0.4, -0.3, 3.0);
  Matrix26d J;
  Matrix23d Jp;
  const auto px = ProjectWithJacobians(camera, pose, X, &J, &Jp);
  ASSERT_TRUE(px.has_value());
  // The value agrees with the camera's own projection.
  EXPECT_MATRIX_NEAR(*px, *camera.Project(pose.Inverse() * X), 1e-9);
  const double h = 1e-6;
  Matrix26d J_num;
  for (int k = 0; k < 6; ++k) {
    Vector6d d = Vector6d::Zero();
    d(k) = h;
    const auto plus = ProjectWithJacobians(camera, PerturbWorldFromCam(pose, d), X);
    const auto minus = ProjectWithJacobians(camera, PerturbWorldFromCam(pose, -d), X);
    J_num.col(k) = (*plus - *minus) / (2 * h);
  }
  EXPECT_MATRIX_NEAR(J, J_num, 1e-4 * J.cwiseAbs().maxCoeff());
  Matrix23d Jp_num;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d(k) = h;
    Jp_num.col(k) = (*ProjectWithJacobians(camera, pose, X + d) -
                     *ProjectWithJacobians(camera, pose, X - d)) /
                    (2 * h);
  }
  EXPECT_MATRIX_NEAR(Jp, Jp_num, 1e-4 * Jp.cwiseAbs().maxCoeff());
}

TEST(ProjectWithJacobians, PinholeMatchesCentralDifferences) {
  CheckJacobiansNumerically(TestPinhole());
}

TEST(ProjectWithJacobians, OpenCVDistortionMatchesCentralDifferences) {
  CheckJacobiansNumerically(TestOpenCV());
}

TEST(ProjectWithJacobians, ClosedFormOnTheOpticalAxis) {
  // Camera at the origin, world = camera frame, point (0, 0, Z):
  //   d pix / d theta = [0 -fx 0; fy 0 0], d pix / d c = -[fx/Z 0 0; 0 fy/Z 0].
  const Camera cam = TestPinhole();
  const double Z = 4.0;
  Matrix26d J;
  Matrix23d Jp;
  const auto px = ProjectWithJacobians(cam, Rigid3d(), Eigen::Vector3d(0, 0, Z), &J, &Jp);
  ASSERT_TRUE(px.has_value());
  EXPECT_MATRIX_NEAR(*px, Eigen::Vector2d(320, 240), 1e-12);
  Matrix26d expected;
  expected << 0, -500, 0, -500 / Z, 0, 0,  //
      520, 0, 0, 0, -520 / Z, 0;
  EXPECT_MATRIX_NEAR(J, expected, 1e-12);
  Matrix23d expected_p;
  expected_p << 500 / Z, 0, 0, 0, 520 / Z, 0;
  EXPECT_MATRIX_NEAR(Jp, expected_p, 1e-12);
}

TEST(ProjectWithJacobians, BehindTheCameraIsNullopt) {
  EXPECT_FALSE(ProjectWithJacobians(TestPinhole(), Rigid3d(), Eigen::Vector3d(0, 0, -1)));
  EXPECT_FALSE(ProjectWithJacobians(TestPinhole(), Rigid3d(), Eigen::Vector3d(1, 0, 0)));
}

TEST(CriteriaFromInformation, DiagonalInformationClosedForm) {
  Vector6d diag;
  diag << 1, 2, 3, 4, 5, 6;
  const FisherCriteria c = CriteriaFromInformation(diag.asDiagonal(), 10, FisherOptions());
  EXPECT_EQ(c.status, FisherStatus::kOk);
  EXPECT_NEAR(c.d_opt, std::log(720.0), 1e-12);
  EXPECT_NEAR(c.e_opt, 1.0, 1e-12);
  EXPECT_NEAR(c.t_opt, 1 + 1 / 2. + 1 / 3. + 1 / 4. + 1 / 5. + 1 / 6., 1e-12);
  EXPECT_NEAR(c.t_opt_rotation, 1 + 1 / 2. + 1 / 3., 1e-12);
  EXPECT_NEAR(c.t_opt_position, 1 / 4. + 1 / 5. + 1 / 6., 1e-12);
  ASSERT_TRUE(c.covariance.has_value());
  EXPECT_MATRIX_NEAR(*c.covariance, Matrix6d(diag.cwiseInverse().asDiagonal()), 1e-12);
  EXPECT_EQ(c.visible_points, 10u);
}

TEST(CriteriaFromInformation, SingularIsReportedNotGarbage) {
  Vector6d diag;
  diag << 1, 2, 3, 4, 5, 0;
  const FisherCriteria c = CriteriaFromInformation(diag.asDiagonal(), 2, FisherOptions());
  EXPECT_EQ(c.status, FisherStatus::kSingular);
  EXPECT_EQ(FisherStatusName(c.status), "singular");
  EXPECT_TRUE(std::isinf(c.d_opt) && c.d_opt < 0);
  EXPECT_TRUE(std::isinf(c.t_opt) && c.t_opt > 0);
  EXPECT_FALSE(c.covariance.has_value());
  EXPECT_NEAR(c.e_opt, 0.0, 1e-15);
  const FisherCriteria zero = CriteriaFromInformation(Matrix6d::Zero(), 0, FisherOptions());
  EXPECT_EQ(zero.status, FisherStatus::kSingular);
}

TEST(FisherInformation, TwoPointsAreSingularSixAreNot) {
  const Rigid3d pose = SomePose();
  const Camera cam = TestPinhole();
  // Two points give rank 4 at most: singular.
  const FisherCriteria two =
      ComputeFisherCriteria(PointsInFront(pose, 2, 3, cam), cam, pose, FisherOptions());
  EXPECT_EQ(two.visible_points, 2u);
  EXPECT_EQ(two.status, FisherStatus::kSingular);
  const FisherCriteria many =
      ComputeFisherCriteria(PointsInFront(pose, 30, 3, cam), cam, pose, FisherOptions());
  EXPECT_EQ(many.visible_points, 30u);
  EXPECT_EQ(many.status, FisherStatus::kOk);
  EXPECT_GT(many.e_opt, 0.0);
}

TEST(FisherInformation, SumOfOuterProductsOverVisiblePointsOnly) {
  const Rigid3d pose = SomePose();
  const Camera cam = TestPinhole();
  Map map = PointsInFront(pose, 20, 5, cam);
  // Independent sum: J from central differences, J^T J / sigma^2.
  const double sigma = 2.0;
  Matrix6d expected = Matrix6d::Zero();
  for (const auto& [id, p] : map.points()) {
    Matrix26d Jn;
    for (int k = 0; k < 6; ++k) {
      Vector6d d = Vector6d::Zero();
      d(k) = 1e-6;
      Jn.col(k) = (*cam.Project(PerturbWorldFromCam(pose, d).Inverse() * p.xyz) -
                   *cam.Project(PerturbWorldFromCam(pose, -d).Inverse() * p.xyz)) /
                  2e-6;
    }
    expected += Jn.transpose() * Jn / (sigma * sigma);
  }
  // Points behind the camera or outside the image add nothing.
  Point3D behind;
  behind.xyz = pose * Eigen::Vector3d(0, 0, -3);
  map.AddPoint(behind);
  Point3D outside;
  outside.xyz = pose * Eigen::Vector3d(50, 0, 3);
  map.AddPoint(outside);
  FisherOptions opts;
  opts.pixel_sigma = sigma;
  size_t visible = 0;
  const Matrix6d info = FisherInformation(map, cam, pose, opts, {}, &visible);
  EXPECT_EQ(visible, 20u);
  EXPECT_MATRIX_NEAR(info, expected, 1e-5 * expected.cwiseAbs().maxCoeff());
}

TEST(FisherInformation, PointCovarianceInflatesSigmaOnTheAxis) {
  // Point on the optical axis at depth Z with covariance s^2 I: J_point Sigma
  // J_point^T = diag((fx s / Z)^2, (fy s / Z)^2), so each row of J is scaled by
  // sigma^2 / (sigma^2 + (f s / Z)^2).
  const Camera cam = TestPinhole();
  const double Z = 4.0, s = 0.01, sigma = 1.0;
  Map map;
  map.AddCamera(cam);
  Point3D p;
  p.xyz = Eigen::Vector3d(0, 0, Z);
  p.covariance = s * s * Eigen::Matrix3d::Identity();
  map.AddPoint(p);
  FisherOptions with;
  with.pixel_sigma = sigma;
  FisherOptions without = with;
  without.use_point_covariance = false;
  const Matrix6d I_with = FisherInformation(map, cam, Rigid3d(), with);
  const Matrix6d I_without = FisherInformation(map, cam, Rigid3d(), without);
  Matrix26d J;
  ProjectWithJacobians(cam, Rigid3d(), p.xyz, &J);
  Eigen::Matrix2d w;
  w << 1 / (sigma * sigma + std::pow(500 * s / Z, 2)), 0, 0,
      1 / (sigma * sigma + std::pow(520 * s / Z, 2));
  EXPECT_MATRIX_NEAR(I_with, (J.transpose() * w * J).eval(), 1e-9);
  EXPECT_MATRIX_NEAR(I_without, (J.transpose() * J).eval(), 1e-9);
}

TEST(FisherInformation, WeightsScaleContributions) {
  const Rigid3d pose = SomePose();
  const Camera cam = TestPinhole();
  const Map map = PointsInFront(pose, 25, 9, cam);
  const Matrix6d full = FisherInformation(map, cam, pose, FisherOptions());
  const Matrix6d half =
      FisherInformation(map, cam, pose, FisherOptions(), [](const Point3D&) { return 0.5; });
  EXPECT_MATRIX_NEAR(half, (0.5 * full).eval(), 1e-9 * full.cwiseAbs().maxCoeff());
  // D-opt of a scaled information: log det(0.5 I) = log det I + 6 log 0.5.
  const FisherCriteria a = CriteriaFromInformation(full, 25, FisherOptions());
  const FisherCriteria b = CriteriaFromInformation(half, 25, FisherOptions());
  EXPECT_NEAR(b.d_opt, a.d_opt + 6 * std::log(0.5), 1e-9);
  EXPECT_NEAR(b.t_opt, 2 * a.t_opt, 1e-9 * a.t_opt);
}

TEST(FisherInformation, MaxDepthCullsFarPoints) {
  const Camera cam = TestPinhole();
  Map map;
  map.AddCamera(cam);
  for (double z : {2.0, 3.0, 9.0}) {
    Point3D p;
    p.xyz = Eigen::Vector3d(0.1, 0.0, z);
    map.AddPoint(p);
  }
  FisherOptions opts;
  opts.max_depth = 5.0;
  size_t visible = 0;
  FisherInformation(map, cam, Rigid3d(), opts, {}, &visible);
  EXPECT_EQ(visible, 2u);
  opts.pixel_sigma = -1;
  EXPECT_FALSE(opts.Check().empty());
}

TEST(FisherInformation, SynthRoomKeyframeIsWellConditioned) {
  SynthOptions so;
  so.seed = 4;
  so.texture = TextureDensity::kSparse;
  const SynthScene scene = SynthesizeRoom(so);
  const Keyframe& kf = scene.map.keyframes().begin()->second;
  const FisherCriteria c = ComputeFisherCriteria(
      scene.map, scene.map.camera(kf.camera_id), kf.cam_from_world.Inverse(), FisherOptions());
  EXPECT_EQ(c.status, FisherStatus::kOk);
  EXPECT_GT(c.visible_points, 20u);
  EXPECT_GT(c.t_opt, c.t_opt_position);
  EXPECT_NEAR(c.t_opt, c.t_opt_position + c.t_opt_rotation, 1e-9 * c.t_opt);
}

}  // namespace
}  // namespace amloc
