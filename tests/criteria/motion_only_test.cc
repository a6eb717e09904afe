#include "amloc/criteria/motion_only.h"

#include <gtest/gtest.h>

#include "amloc/core/rng.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

struct View {
  Map map;
  Camera camera;
  Rigid3d world_from_cam;
};

View SparseRoomView(uint64_t seed) {
  SynthOptions so;
  so.seed = seed;
  so.texture = TextureDensity::kSparse;
  SynthScene scene = SynthesizeRoom(so);
  View v;
  const Keyframe& kf = scene.map.keyframes().rbegin()->second;
  v.camera = scene.map.camera(kf.camera_id);
  v.world_from_cam = kf.cam_from_world.Inverse();
  v.map = std::move(scene.map);
  return v;
}

TEST(MotionOnlyCovariance, CeresEqualsInverseAnalyticFisher) {
  const View v = SparseRoomView(2);
  const FisherOptions fo;
  const FisherCriteria analytic = ComputeFisherCriteria(v.map, v.camera, v.world_from_cam, fo);
  ASSERT_EQ(analytic.status, FisherStatus::kOk);
  const auto obs = VisibleObservations(v.map, v.camera, v.world_from_cam, fo);
  EXPECT_EQ(obs.size(), analytic.visible_points);
  const auto cov = MotionOnlyCovariance(v.camera, v.world_from_cam, obs);
  ASSERT_TRUE(cov.has_value());
  EXPECT_MATRIX_NEAR(*cov, *analytic.covariance, 1e-7 * analytic.covariance->cwiseAbs().maxCoeff());
  MotionOnlyCovarianceOptions sparse;
  sparse.dense_svd = false;
  const auto cov_qr = MotionOnlyCovariance(v.camera, v.world_from_cam, obs, sparse);
  ASSERT_TRUE(cov_qr.has_value());
  EXPECT_MATRIX_NEAR(*cov_qr, *analytic.covariance,
                     1e-7 * analytic.covariance->cwiseAbs().maxCoeff());
}

TEST(MotionOnlyCovariance, EqualsAnalyticWithDistortionPointCovarianceAndWeights) {
  View v = SparseRoomView(3);
  Camera cam;
  cam.id = v.camera.id;
  cam.model = CameraModelId::kRadial;
  cam.width = v.camera.width;
  cam.height = v.camera.height;
  cam.params = {v.camera.FocalX(), v.camera.PrincipalX(), v.camera.PrincipalY(), -0.1, 0.02};
  Rng rng(7);
  for (auto& [id, p] : v.map.mutable_points()) {
    const Eigen::Matrix3d A = Eigen::Matrix3d::Random() * 0.01;
    p.covariance = A * A.transpose() + 1e-5 * Eigen::Matrix3d::Identity();
  }
  const PointWeightFn weight = [](const Point3D& p) { return 0.3 + 0.7 * ((p.id % 3) / 2.0); };
  FisherOptions fo;
  fo.pixel_sigma = 0.7;
  const FisherCriteria analytic =
      ComputeFisherCriteria(v.map, cam, v.world_from_cam, fo, weight);
  ASSERT_EQ(analytic.status, FisherStatus::kOk);
  const auto cov = MotionOnlyCovariance(
      cam, v.world_from_cam, VisibleObservations(v.map, cam, v.world_from_cam, fo, weight));
  ASSERT_TRUE(cov.has_value());
  EXPECT_MATRIX_NEAR(*cov, *analytic.covariance,
                     1e-7 * analytic.covariance->cwiseAbs().maxCoeff());
}

TEST(MotionOnlyCovariance, RankDeficientIsNullopt) {
  const Camera cam = Camera::Pinhole(1, 640, 480, 500, 500, 320, 240);
  std::vector<PoseObservation> obs;
  for (double x : {-0.5, 0.5}) {
    PoseObservation o;
    o.point_in_world = Eigen::Vector3d(x, 0.1, 3.0);
    o.pixel = *cam.Project(o.point_in_world);
    obs.push_back(o);
  }
  EXPECT_FALSE(MotionOnlyCovariance(cam, Rigid3d(), obs).has_value());
  EXPECT_FALSE(MotionOnlyCovariance(cam, Rigid3d(), {}).has_value());
  // Four observations of one and the same point: rank 2 of 6.
  std::vector<PoseObservation> same(4, obs[0]);
  EXPECT_FALSE(MotionOnlyCovariance(cam, Rigid3d(), same).has_value());
}

TEST(RefinePoseMotionOnly, RecoversTruthFromPerturbedStart) {
  const View v = SparseRoomView(5);
  const auto obs = VisibleObservations(v.map, v.camera, v.world_from_cam, FisherOptions());
  ASSERT_GT(obs.size(), 20u);
  Eigen::Matrix<double, 6, 1> xi;
  xi << 0.02, -0.015, 0.01, 0.05, -0.04, 0.03;
  Rigid3d estimate = PerturbWorldFromCam(v.world_from_cam, xi);
  const MotionOnlyRefineSummary s =
      RefinePoseMotionOnly(v.camera, obs, MotionOnlyRefineOptions(), &estimate);
  EXPECT_TRUE(s.converged);
  EXPECT_GT(s.initial_cost, s.final_cost);
  EXPECT_LT((estimate.translation - v.world_from_cam.translation).norm(), 1e-7);
  EXPECT_LT(RotationAngleBetween(estimate.rotation, v.world_from_cam.rotation), 1e-8);
}

}  // namespace
}  // namespace amloc
