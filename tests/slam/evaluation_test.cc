#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/rng.h"
#include "amloc/slam/evaluation.h"

namespace amloc::slam {
namespace {

std::vector<TimedPose> Circle(int n, double radius) {
  std::vector<TimedPose> out;
  for (int i = 0; i < n; ++i) {
    const double a = 0.1 * i;
    TimedPose p;
    p.timestamp_ns = 100000000LL * i;
    p.world_from_cam.translation = Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 0.05 * i);
    p.world_from_cam.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()));
    out.push_back(p);
  }
  return out;
}

TEST(Umeyama, RecoversAKnownSimilarity) {
  Rng rng(3);
  std::vector<Eigen::Vector3d> src, dst;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(0.5, -2, 4);
  const double s = 2.5;
  for (int i = 0; i < 20; ++i) {
    src.push_back(rng.NormalVector3(1.0));
    dst.push_back(s * R * src.back() + t);
  }
  const auto a = UmeyamaAlignment(src, dst, true);
  ASSERT_TRUE(a);
  EXPECT_NEAR(a->scale, s, 1e-12);
  EXPECT_LE((a->rotation - R).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LE((a->translation - t).cwiseAbs().maxCoeff(), 1e-11);
  const auto b = UmeyamaAlignment(src, dst, false);
  ASSERT_TRUE(b);
  EXPECT_EQ(b->scale, 1.0);
  EXPECT_LE((b->rotation - R).cwiseAbs().maxCoeff(), 1e-9);  // rotation still exact
  EXPECT_FALSE(UmeyamaAlignment({src[0], src[0], src[0]}, {dst[0], dst[1], dst[2]}, true));
}

TEST(EvaluateTrajectory, SimilarityCopyHasZeroError) {
  const auto gt = Circle(30, 2.0);
  std::vector<TimedPose> est;
  const Eigen::Quaterniond R(Eigen::AngleAxisd(-1.1, Eigen::Vector3d::UnitX()));
  const double s = 0.3;
  for (const auto& p : gt) {
    TimedPose e = p;
    e.world_from_cam.translation = s * (R * p.world_from_cam.translation) + Eigen::Vector3d(1, 1, 1);
    e.world_from_cam.rotation = R * p.world_from_cam.rotation;
    est.push_back(e);
  }
  EvalOptions o;
  const auto e = EvaluateTrajectory(est, gt, o);
  EXPECT_EQ(e.num_poses, 30);
  EXPECT_NEAR(e.alignment.scale, 1.0 / s, 1e-9);
  EXPECT_LT(e.ate_rmse, 1e-9);
  EXPECT_LT(e.rpe_trans_rmse, 1e-9);
  EXPECT_LT(e.rpe_rot_rmse_deg, 1e-6);
  // SE(3) cannot absorb the scale: errors are the scale mismatch.
  o.with_scale = false;
  EXPECT_GT(EvaluateTrajectory(est, gt, o).ate_rmse, 0.1);
}

TEST(EvaluateTrajectory, ConstantOffsetAlongOneAxisGivesKnownAte) {
  // Estimated positions = truth + (+d or -d) along z alternately: the best
  // rigid alignment is the identity (the offsets cancel) and every error is d.
  const auto gt = Circle(40, 3.0);
  std::vector<TimedPose> est = gt;
  const double d = 0.05;
  for (size_t i = 0; i < est.size(); ++i) {
    est[i].world_from_cam.translation.z() += (i % 2 == 0 ? d : -d);
  }
  EvalOptions o;
  o.with_scale = false;
  const auto e = EvaluateTrajectory(est, gt, o);
  EXPECT_NEAR(e.ate_rmse, d, 2e-3);
  // Consecutive relative motions differ by 2d along z, rotated into the
  // camera frame: |trans error| = 2d.
  EXPECT_NEAR(e.rpe_trans_rmse, 2 * d, 5e-3);
}

TEST(EvaluateTrajectory, InterpolatesGroundTruthBetweenSamples) {
  std::vector<TimedPose> gt(2);
  gt[0].timestamp_ns = 0;
  gt[1].timestamp_ns = 100000000;
  gt[1].world_from_cam.translation = Eigen::Vector3d(1, 0, 0);
  std::vector<TimedPose> gt_dense;
  for (int k = 0; k < 3; ++k) {
    TimedPose p = gt[0];
    p.timestamp_ns = 100000000LL * k;
    p.world_from_cam.translation = Eigen::Vector3d(k, k * k, 0);
    gt_dense.push_back(p);
  }
  // Estimates at the midpoints: truth (0.5, 0.5) and (1.5, 2.5), and at t=0.
  std::vector<TimedPose> est(3);
  est[0].timestamp_ns = 0;
  est[1].timestamp_ns = 50000000;
  est[1].world_from_cam.translation = Eigen::Vector3d(0.5, 0.5, 0);
  est[2].timestamp_ns = 150000000;
  est[2].world_from_cam.translation = Eigen::Vector3d(1.5, 2.5, 0);
  EvalOptions o;
  o.with_scale = false;
  const auto e = EvaluateTrajectory(est, gt_dense, o);
  EXPECT_EQ(e.num_poses, 3);
  EXPECT_LT(e.ate_max, 1e-9);
}

}  // namespace
}  // namespace amloc::slam
