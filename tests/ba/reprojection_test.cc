// Reprojection residual: value against geometry/camera.h, analytic Jacobians
// against central differences and against ceres::GradientChecker, the
// autodiff variant against the analytic one, and the gauge manifold.
#include "amloc/ba/reprojection.h"

#include <cmath>
#include <vector>

#include <Eigen/Geometry>
#include <ceres/gradient_checker.h>
#include <ceres/manifold_test_utils.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "amloc/ba/gauge_manifold.h"
#include "amloc/core/rng.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "common/test_util.h"

namespace amloc {
namespace {

const CameraModelId kModels[] = {CameraModelId::kSimplePinhole, CameraModelId::kPinhole,
                                 CameraModelId::kSimpleRadial, CameraModelId::kRadial,
                                 CameraModelId::kOpenCV};

Camera MakeCamera(CameraModelId model) {
  Camera c;
  c.model = model;
  c.width = 640;
  c.height = 480;
  switch (model) {
    case CameraModelId::kSimplePinhole: c.params = {500, 320, 240}; break;
    case CameraModelId::kPinhole: c.params = {500, 520, 320, 240}; break;
    case CameraModelId::kSimpleRadial: c.params = {500, 320, 240, -0.1}; break;
    case CameraModelId::kRadial: c.params = {500, 320, 240, -0.1, 0.02}; break;
    case CameraModelId::kOpenCV: c.params = {500, 520, 320, 240, -0.1, 0.02, 1e-3, -2e-3}; break;
  }
  return c;
}

struct Sample {
  std::array<double, 7> pose;
  Eigen::Vector3d point;
  Eigen::Vector2d observed;
};

Sample RandomSample(Rng* rng) {
  Sample s;
  Eigen::Quaterniond q(rng->Normal(), rng->Normal(), rng->Normal(), rng->Normal());
  q.normalize();
  const Eigen::Vector3d t = rng->NormalVector3(0.5);
  s.pose = {q.x(), q.y(), q.z(), q.w(), t.x(), t.y(), t.z()};
  // A point in front of the camera: choose it in the camera frame.
  const Eigen::Vector3d in_cam(rng->Uniform(-1, 1), rng->Uniform(-0.8, 0.8), rng->Uniform(2, 5));
  s.point = q.inverse() * (in_cam - t);
  s.observed = Eigen::Vector2d(rng->Uniform(0, 640), rng->Uniform(0, 480));
  return s;
}

TEST(Reprojection, ResidualMatchesCameraProject) {
  Rng rng(11);
  for (CameraModelId model : kModels) {
    const Camera cam = MakeCamera(model);
    for (int i = 0; i < 20; ++i) {
      const Sample s = RandomSample(&rng);
      const Rigid3d cam_from_world(
          Eigen::Quaterniond(s.pose[3], s.pose[0], s.pose[1], s.pose[2]),
          Eigen::Vector3d(s.pose[4], s.pose[5], s.pose[6]));
      const auto px = cam.Project(cam_from_world * s.point);
      ASSERT_TRUE(px.has_value());
      Eigen::Vector2d r;
      ASSERT_TRUE(EvaluateReprojection(model, s.pose.data(), s.point.data(), cam.params.data(),
                                       s.observed, r.data()));
      EXPECT_MATRIX_NEAR(r, *px - s.observed, 1e-9);
    }
  }
}

TEST(Reprojection, BehindCameraIsInvalid) {
  const Camera cam = MakeCamera(CameraModelId::kPinhole);
  const std::array<double, 7> pose = {0, 0, 0, 1, 0, 0, 0};
  const Eigen::Vector3d behind(0.1, 0.2, -1.0);
  double r[2];
  EXPECT_FALSE(EvaluateReprojection(cam.model, pose.data(), behind.data(), cam.params.data(),
                                    Eigen::Vector2d(1, 1), r));
}

// Central differences of the residual in the ambient parameterisation.
TEST(Reprojection, AnalyticJacobiansMatchCentralDifferences) {
  Rng rng(12);
  for (CameraModelId model : kModels) {
    const Camera cam = MakeCamera(model);
    const int n = static_cast<int>(cam.params.size());
    for (int i = 0; i < 10; ++i) {
      Sample s = RandomSample(&rng);
      std::vector<double> params = cam.params;
      Eigen::Vector2d r;
      Eigen::Matrix<double, 2, 7, Eigen::RowMajor> j_pose;
      Eigen::Matrix<double, 2, 3, Eigen::RowMajor> j_point;
      Eigen::Matrix<double, 2, Eigen::Dynamic, Eigen::RowMajor> j_params(2, n);
      ASSERT_TRUE(EvaluateReprojection(model, s.pose.data(), s.point.data(), params.data(),
                                       s.observed, r.data(), j_pose.data(), j_point.data(),
                                       j_params.data()));
      auto numeric = [&](double* x, int size) {
        Eigen::MatrixXd J(2, size);
        for (int k = 0; k < size; ++k) {
          const double h = 1e-6 * std::max(1.0, std::abs(x[k]));
          const double saved = x[k];
          Eigen::Vector2d rp, rm;
          x[k] = saved + h;
          EvaluateReprojection(model, s.pose.data(), s.point.data(), params.data(), s.observed,
                               rp.data());
          x[k] = saved - h;
          EvaluateReprojection(model, s.pose.data(), s.point.data(), params.data(), s.observed,
                               rm.data());
          x[k] = saved;
          J.col(k) = (rp - rm) / (2 * h);
        }
        return J;
      };
      // Relative tolerance: entries reach ~1e3 px per unit.
      EXPECT_MATRIX_NEAR(Eigen::MatrixXd(j_pose), numeric(s.pose.data(), 7), 1e-4);
      EXPECT_MATRIX_NEAR(Eigen::MatrixXd(j_point), numeric(s.point.data(), 3), 1e-4);
      EXPECT_MATRIX_NEAR(Eigen::MatrixXd(j_params), numeric(params.data(), n), 1e-4);
    }
  }
}

TEST(Reprojection, AutodiffEqualsAnalytic) {
  Rng rng(13);
  for (CameraModelId model : kModels) {
    const Camera cam = MakeCamera(model);
    const int n = static_cast<int>(cam.params.size());
    for (int i = 0; i < 5; ++i) {
      const Sample s = RandomSample(&rng);
      const auto analytic = CreateReprojectionCost(model, s.observed, true);
      const auto autodiff = CreateReprojectionCost(model, s.observed, false);
      const double* params[3] = {s.pose.data(), s.point.data(), cam.params.data()};
      double ra[2], rd[2];
      std::vector<double> ja0(14), ja1(6), ja2(2 * n), jd0(14), jd1(6), jd2(2 * n);
      double* ja[3] = {ja0.data(), ja1.data(), ja2.data()};
      double* jd[3] = {jd0.data(), jd1.data(), jd2.data()};
      ASSERT_TRUE(analytic->Evaluate(params, ra, ja));
      ASSERT_TRUE(autodiff->Evaluate(params, rd, jd));
      EXPECT_NEAR(ra[0], rd[0], 1e-9);
      EXPECT_NEAR(ra[1], rd[1], 1e-9);
      for (int k = 0; k < 14; ++k) EXPECT_NEAR(ja0[k], jd0[k], 1e-8 * (1 + std::abs(jd0[k])));
      for (int k = 0; k < 6; ++k) EXPECT_NEAR(ja1[k], jd1[k], 1e-8 * (1 + std::abs(jd1[k])));
      for (int k = 0; k < 2 * n; ++k) EXPECT_NEAR(ja2[k], jd2[k], 1e-8 * (1 + std::abs(jd2[k])));
    }
  }
}

TEST(Reprojection, CombinedBlockEqualsSeparateBlocks) {
  Rng rng(15);
  for (CameraModelId model : kModels) {
    const Camera cam = MakeCamera(model);
    const int n = static_cast<int>(cam.params.size());
    const Sample s = RandomSample(&rng);
    std::vector<double> combined(s.pose.begin(), s.pose.end());
    combined.insert(combined.end(), cam.params.begin(), cam.params.end());
    const double* sep_params[3] = {s.pose.data(), s.point.data(), cam.params.data()};
    const double* comb_params[2] = {combined.data(), s.point.data()};
    std::vector<double> j0(14), j1(6), j2(2 * n), c0(2 * (7 + n)), c1(6);
    double* sep_j[3] = {j0.data(), j1.data(), j2.data()};
    double* comb_j[2] = {c0.data(), c1.data()};
    double rs[2], rc[2];
    for (bool analytic : {true, false}) {
      ASSERT_TRUE(CreateReprojectionCost(model, s.observed, true)->Evaluate(sep_params, rs, sep_j));
      ASSERT_TRUE(CreateReprojectionCostWithIntrinsics(model, s.observed, analytic)
                      ->Evaluate(comb_params, rc, comb_j));
      EXPECT_NEAR(rs[0], rc[0], 1e-9);
      EXPECT_NEAR(rs[1], rc[1], 1e-9);
      for (int r = 0; r < 2; ++r) {
        for (int k = 0; k < 7; ++k) EXPECT_NEAR(c0[r * (7 + n) + k], j0[r * 7 + k], 1e-8 * (1 + std::abs(j0[r * 7 + k])));
        for (int k = 0; k < n; ++k) EXPECT_NEAR(c0[r * (7 + n) + 7 + k], j2[r * n + k], 1e-8 * (1 + std::abs(j2[r * n + k])));
      }
      for (int k = 0; k < 6; ++k) EXPECT_NEAR(c1[k], j1[k], 1e-8 * (1 + std::abs(j1[k])));
    }
  }
}

TEST(Reprojection, GradientCheckerWithPoseManifold) {
  Rng rng(14);
  const auto pose_manifold = CreatePoseManifold();
  for (CameraModelId model : kModels) {
    const Camera cam = MakeCamera(model);
    for (int i = 0; i < 5; ++i) {
      const Sample s = RandomSample(&rng);
      const auto cost = CreateReprojectionCost(model, s.observed, true);
      std::vector<const ceres::Manifold*> manifolds = {pose_manifold.get(), nullptr, nullptr};
      // GradientChecker differentiates with Ridders' method; its default
      // initial step (1e-2 relative, then grown) can push the point behind
      // the camera, so start smaller.
      ceres::NumericDiffOptions nd;
      nd.ridders_relative_initial_step_size = 1e-4;
      ceres::GradientChecker checker(cost.get(), &manifolds, nd);
      ceres::GradientChecker::ProbeResults results;
      const double* params[3] = {s.pose.data(), s.point.data(), cam.params.data()};
      EXPECT_TRUE(checker.Probe(params, 1e-6, &results))
          << CameraModelName(model) << ": " << results.error_log;
      // The tangent-space Jacobian of the pose has 6 columns.
      EXPECT_EQ(results.local_jacobians[0].cols(), 6);
    }
  }
}

// A unit-quaternion pose whose centre is at distance r from the anchor.
std::array<double, 7> PoseWithCentre(const Eigen::Quaterniond& q, const Eigen::Vector3d& c) {
  const Eigen::Vector3d t = -(q * c);
  return {q.x(), q.y(), q.z(), q.w(), t.x(), t.y(), t.z()};
}

Eigen::Vector3d CentreOfPose(const double* x) {
  const Eigen::Quaterniond q(x[3], x[0], x[1], x[2]);
  return -(q.conjugate() * Eigen::Vector3d(x[4], x[5], x[6]));
}

TEST(BaselineGaugeManifold, PlusKeepsTheBaseline) {
  const Eigen::Vector3d anchor(0.3, -0.2, 1.0);
  const BaselineGaugeManifold m(anchor);
  const Eigen::Quaterniond q = Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2).normalized();
  const Eigen::Vector3d c = anchor + Eigen::Vector3d(1.2, 0.5, -0.1);
  const auto x = PoseWithCentre(q, c);
  const double r = (c - anchor).norm();
  const double delta[5] = {0.05, -0.02, 0.1, 0.3, -0.4};
  double y[7];
  ASSERT_TRUE(m.Plus(x.data(), delta, y));
  EXPECT_NEAR((CentreOfPose(y) - anchor).norm(), r, 1e-12);
  // The centre moved by the arc length |d_s| = 0.5 along the sphere:
  // chord = 2 r sin(0.5 / (2 r)).
  EXPECT_NEAR((CentreOfPose(y) - c).norm(), 2 * r * std::sin(0.5 / (2 * r)), 1e-12);
  // Rotation: Ceres' half-angle convention, angle = 2 |d_rot|.
  const Eigen::Quaterniond qy(y[3], y[0], y[1], y[2]);
  EXPECT_NEAR(RotationAngleBetween(qy, q),
              2 * Eigen::Vector3d(delta[0], delta[1], delta[2]).norm(), 1e-12);
}

TEST(BaselineGaugeManifold, CeresManifoldInvariants) {
  using namespace ceres;  // NOLINT: the invariant macro uses unqualified names
  const Eigen::Vector3d anchor(0.3, -0.2, 1.0);
  const BaselineGaugeManifold manifold(anchor);
  const Eigen::Quaterniond q = Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2).normalized();
  const Eigen::Vector3d c = anchor + Eigen::Vector3d(1.2, 0.5, -0.1);
  const auto xa = PoseWithCentre(q, c);
  Vector x = Eigen::Map<const Eigen::Matrix<double, 7, 1>>(xa.data());
  Vector delta(5);
  delta << 0.05, -0.02, 0.1, 0.3, -0.4;
  Vector y(7);
  const double d2[5] = {-0.1, 0.2, 0.05, -0.2, 0.1};
  ASSERT_TRUE(manifold.Plus(x.data(), d2, y.data()));
  constexpr double kTolerance = 1e-6;
  EXPECT_THAT_MANIFOLD_INVARIANTS_HOLD(manifold, x, delta, y, kTolerance);
}

TEST(BaselineGaugeManifold, TangentToPoseTangentMatchesPlus) {
  // P maps a gauge tangent step to the pose-manifold tangent step with the
  // same first-order effect: check against finite differences of Plus.
  const Eigen::Vector3d anchor(0, 0, 0);
  const BaselineGaugeManifold m(anchor);
  const Eigen::Quaterniond q = Eigen::Quaterniond(0.7, -0.2, 0.1, 0.4).normalized();
  const auto x = PoseWithCentre(q, Eigen::Vector3d(0.5, 1.0, 0.2));
  const Eigen::Matrix<double, 6, 5> P = m.TangentToPoseTangent(x.data());
  const auto pose_manifold = CreatePoseManifold();
  for (int k = 0; k < 5; ++k) {
    double d[5] = {0, 0, 0, 0, 0};
    const double h = 1e-6;
    double yp[7], ym[7];
    d[k] = h;
    m.Plus(x.data(), d, yp);
    d[k] = -h;
    m.Plus(x.data(), d, ym);
    Eigen::Matrix<double, 6, 1> mp, mm;
    pose_manifold->Minus(yp, x.data(), mp.data());
    pose_manifold->Minus(ym, x.data(), mm.data());
    EXPECT_MATRIX_NEAR(Eigen::VectorXd((mp - mm) / (2 * h)), Eigen::VectorXd(P.col(k)), 1e-7);
  }
}

}  // namespace
}  // namespace amloc
