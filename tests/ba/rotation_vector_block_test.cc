// The rotation-vector camera block of reprojection.h (BundleAdjust's fast
// path for a refined camera owned by one keyframe): Exp and J_l against
// Eigen's AngleAxis and central differences, the residual against
// Camera::Project, the Jacobians against central differences and
// ceres::GradientChecker, the cache against the uncached evaluation, and
// BundleAdjust with it against the quaternion block (same solution, same
// covariances), plus the automatic linear solver choice.
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <ceres/gradient_checker.h>
#include <gtest/gtest.h>

#include "amloc/ba/bundle_adjustment.h"
#include "amloc/ba/reprojection.h"
#include "amloc/core/rng.h"
#include "amloc/geometry/camera.h"
#include "amloc/map/map_io.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

const CameraModelId kModels[] = {CameraModelId::kSimplePinhole, CameraModelId::kPinhole,
                                 CameraModelId::kSimpleRadial, CameraModelId::kRadial,
                                 CameraModelId::kOpenCV};

std::vector<double> Params(CameraModelId model) {
  switch (model) {
    case CameraModelId::kSimplePinhole: return {500, 320, 240};
    case CameraModelId::kPinhole: return {500, 520, 320, 240};
    case CameraModelId::kSimpleRadial: return {500, 320, 240, -0.1};
    case CameraModelId::kRadial: return {500, 320, 240, -0.1, 0.02};
    case CameraModelId::kOpenCV: return {500, 520, 320, 240, -0.1, 0.02, 1e-3, -2e-3};
  }
  return {};
}

// The refined subsets exercised: focal + distortion (BAL), focal only, all.
std::vector<std::vector<int>> VaryingSets(CameraModelId model) {
  std::vector<int> fd = FocalParamIndices(model);
  for (int i : DistortionParamIndices(model)) fd.push_back(i);
  std::vector<int> all(Params(model).size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  return {fd, FocalParamIndices(model), all};
}

Eigen::Matrix3d AngleAxis(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a == 0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

struct Case {
  RotationVectorCamera camera;
  std::vector<double> block;
  Eigen::Vector3d point;
  Eigen::Vector2d observed;
};

// A random camera (R0, t, w) and a point in front of it.
Case RandomCase(CameraModelId model, const std::vector<int>& varying, Rng* rng) {
  Case c;
  c.camera.model = model;
  c.camera.rotation0 = AngleAxis(rng->NormalVector3(1.0));
  c.camera.params = Params(model);
  c.camera.varying = varying;
  c.block = c.camera.InitialBlock(rng->NormalVector3(0.5));
  const Eigen::Vector3d w = rng->NormalVector3(0.3);
  for (int i = 0; i < 3; ++i) c.block[i] = w[i];
  // Perturb the refined intrinsics so that they differ from the constants.
  for (size_t i = 0; i < varying.size(); ++i) c.block[6 + i] *= 1.0 + 0.01 * rng->Normal();
  const Eigen::Matrix3d R = AngleAxis(w) * c.camera.rotation0;
  const Eigen::Vector3d t(c.block[3], c.block[4], c.block[5]);
  const Eigen::Vector3d in_cam(rng->Uniform(-1, 1), rng->Uniform(-0.8, 0.8), rng->Uniform(2, 5));
  c.point = R.transpose() * (in_cam - t);
  c.observed = Eigen::Vector2d(rng->Uniform(0, 640), rng->Uniform(0, 480));
  return c;
}

TEST(RotationVectorBlock, ExpIsRodriguesAndLeftJacobianIsItsDerivative) {
  Rng rng(21);
  for (int k = 0; k < 40; ++k) {
    // Angles from 1e-9 (the Taylor branch) to ~3 rad.
    const Eigen::Vector3d dir = rng.NormalVector3(1.0).normalized();
    const double angle = k < 5 ? std::pow(10.0, -9 + k) : rng.Uniform(1e-3, 3.0);
    const Eigen::Vector3d w = angle * dir;
    Eigen::Matrix3d R, Jl;
    So3ExpAndLeftJacobian(w.data(), &R, &Jl);
    EXPECT_MATRIX_NEAR(R, AngleAxis(w), 1e-14);
    // Exp(w + h e_i) Exp(w)^T = Exp(h J_l e_i) + O(h^2): its central
    // derivative at h = 0 is [J_l e_i]x.
    const double h = 1e-6;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d e = Eigen::Vector3d::Unit(i);
      const Eigen::Matrix3d D =
          (AngleAxis(w + h * e) - AngleAxis(w - h * e)) / (2 * h) * AngleAxis(w).transpose();
      const Eigen::Vector3d vee(D(2, 1), D(0, 2), D(1, 0));
      SCOPED_TRACE("angle " + std::to_string(angle) + " column " + std::to_string(i));
      EXPECT_MATRIX_NEAR(Jl.col(i), vee, 1e-8);
    }
  }
}

TEST(RotationVectorBlock, ResidualMatchesCameraProject) {
  Rng rng(22);
  for (CameraModelId model : kModels) {
    for (const std::vector<int>& varying : VaryingSets(model)) {
      for (int k = 0; k < 10; ++k) {
        const Case c = RandomCase(model, varying, &rng);
        Camera cam;
        cam.model = model;
        cam.width = 640;
        cam.height = 480;
        cam.params = c.camera.params;
        for (size_t i = 0; i < varying.size(); ++i) cam.params[varying[i]] = c.block[6 + i];
        const Eigen::Matrix3d R =
            AngleAxis(Eigen::Vector3d(c.block[0], c.block[1], c.block[2])) * c.camera.rotation0;
        const Eigen::Vector3d X = R * c.point + Eigen::Vector3d(c.block[3], c.block[4], c.block[5]);
        const auto px = cam.Project(X);
        ASSERT_TRUE(px.has_value());
        Eigen::Vector2d r;
        ASSERT_TRUE(EvaluateRotationVectorReprojection(c.camera, c.block.data(), c.point.data(),
                                                       c.observed, r.data()));
        EXPECT_MATRIX_NEAR(r, *px - c.observed, 1e-9);
        EXPECT_EQ(c.camera.Params(c.block.data()), cam.params);
        EXPECT_MATRIX_NEAR(c.camera.Rotation(c.block.data()), R, 1e-14);
      }
    }
  }
}

TEST(RotationVectorBlock, BehindTheCameraIsInvalid) {
  RotationVectorCamera cam;
  cam.model = CameraModelId::kRadial;
  cam.params = Params(cam.model);
  cam.varying = {0, 3, 4};
  const std::vector<double> x = cam.InitialBlock(Eigen::Vector3d::Zero());
  const Eigen::Vector3d behind(0.1, 0.2, -1.0);
  Eigen::Vector2d r;
  EXPECT_FALSE(EvaluateRotationVectorReprojection(cam, x.data(), behind.data(),
                                                  Eigen::Vector2d(1, 2), r.data()));
}

TEST(RotationVectorBlock, AnalyticJacobiansMatchCentralDifferences) {
  Rng rng(23);
  for (CameraModelId model : kModels) {
    for (const std::vector<int>& varying : VaryingSets(model)) {
      for (int k = 0; k < 5; ++k) {
        Case c = RandomCase(model, varying, &rng);
        const int n = c.camera.BlockSize();
        std::vector<double> J_block(2 * n), J_point(6);
        Eigen::Vector2d r;
        // Uncached (the cache holds w = 0, the block has w != 0).
        ASSERT_TRUE(EvaluateRotationVectorReprojection(c.camera, c.block.data(), c.point.data(),
                                                       c.observed, r.data(), J_block.data(),
                                                       J_point.data()));
        auto residual = [&](const std::vector<double>& x, const Eigen::Vector3d& p) {
          Eigen::Vector2d out;
          EXPECT_TRUE(EvaluateRotationVectorReprojection(c.camera, x.data(), p.data(), c.observed,
                                                         out.data()));
          return out;
        };
        for (int j = 0; j < n; ++j) {
          const double h = 1e-6 * std::max(1.0, std::abs(c.block[j]));
          std::vector<double> xp = c.block, xm = c.block;
          xp[j] += h;
          xm[j] -= h;
          const Eigen::Vector2d d = (residual(xp, c.point) - residual(xm, c.point)) / (2 * h);
          for (int i = 0; i < 2; ++i) {
            EXPECT_NEAR(J_block[i * n + j], d[i], 1e-5 * std::max(1.0, std::abs(d[i])))
                << "model " << static_cast<int>(model) << " block column " << j;
          }
        }
        for (int j = 0; j < 3; ++j) {
          const double h = 1e-6;
          Eigen::Vector3d pp = c.point, pm = c.point;
          pp[j] += h;
          pm[j] -= h;
          const Eigen::Vector2d d = (residual(c.block, pp) - residual(c.block, pm)) / (2 * h);
          for (int i = 0; i < 2; ++i) {
            EXPECT_NEAR(J_point[i * 3 + j], d[i], 1e-5 * std::max(1.0, std::abs(d[i])));
          }
        }
        // Cached (what Ceres uses inside Solve): the same numbers.
        c.camera.UpdateCache(c.block.data());
        std::vector<double> J_block_cached(2 * n), J_point_cached(6);
        Eigen::Vector2d r_cached;
        ASSERT_TRUE(EvaluateRotationVectorReprojection(
            c.camera, c.block.data(), c.point.data(), c.observed, r_cached.data(),
            J_block_cached.data(), J_point_cached.data()));
        EXPECT_MATRIX_NEAR(r_cached, r, 1e-12);
        for (int i = 0; i < 2 * n; ++i) EXPECT_NEAR(J_block_cached[i], J_block[i], 1e-9);
        for (int i = 0; i < 6; ++i) EXPECT_NEAR(J_point_cached[i], J_point[i], 1e-12);
      }
    }
  }
}

TEST(RotationVectorBlock, GradientCheckerPasses) {
  Rng rng(24);
  for (CameraModelId model : kModels) {
    for (const std::vector<int>& varying : VaryingSets(model)) {
      Case c = RandomCase(model, varying, &rng);
      const auto cost = CreateRotationVectorReprojectionCost(&c.camera, c.observed);
      ASSERT_EQ(cost->parameter_block_sizes()[0], c.camera.BlockSize());
      ceres::NumericDiffOptions nd;
      nd.ridders_relative_initial_step_size = 1e-4;
      const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
      ceres::GradientChecker checker(cost.get(), no_manifolds, nd);
      ceres::GradientChecker::ProbeResults results;
      const double* params[2] = {c.block.data(), c.point.data()};
      EXPECT_TRUE(checker.Probe(params, 1e-7, &results))
          << "model " << static_cast<int>(model) << ": " << results.error_log;
    }
  }
}

// A synthetic room whose keyframes each own a RADIAL camera (BAL's shape):
// f and principal point of the room's pinhole, zero distortion (the truth's);
// the first two keyframes at their true poses.
SynthScene MakeBalLikeScene(int landmarks, int keyframes, uint64_t seed) {
  SynthOptions o;
  o.seed = seed;
  o.num_landmarks = landmarks;
  o.num_keyframes = keyframes;
  o.pixel_noise = 0.3;
  o.point_noise = 0.05;
  o.pose_noise_translation = 0.05;
  o.pose_noise_rotation = 0.01;
  SynthScene s = SynthesizeRoom(o);
  // The two lowest-id keyframes (held by the gauge) carry their true poses.
  auto it = s.truth.keyframes().begin();
  for (int i = 0; i < 2; ++i, ++it) s.map.keyframe(it->first).cam_from_world = it->second.cam_from_world;
  const Camera base = s.map.cameras().begin()->second;
  camera_t next = 100;
  for (auto& [id, kf] : s.map.mutable_keyframes()) {
    Camera c;
    c.id = next++;
    c.model = CameraModelId::kRadial;
    c.width = base.width;
    c.height = base.height;
    c.params = {base.params[0], base.params[2], base.params[3], 0.0, 0.0};
    s.map.AddCamera(c);
    kf.camera_id = c.id;
  }
  return s;
}

TEST(BundleAdjustment, RotationVectorBlocksGiveTheQuaternionBlockSolution) {
  // k1, k2 refined per keyframe (the focal of one keyframe of this room is
  // barely observable: with it the Jacobian is rank deficient by one).
  const SynthScene scene = MakeBalLikeScene(1500, 5, 31);
  BundleAdjustmentOptions options;
  options.refine_distortion = true;
  options.gauge = BaGauge::kFixTwoKeyframes;
  options.linear_solver = BaLinearSolver::kDenseSchur;
  options.covariance = BaCovariance::kPoses;
  options.function_tolerance = options.gradient_tolerance = options.parameter_tolerance = 1e-16;
  options.max_iterations = 30;
  Map fast = scene.map, quat = scene.map;
  options.rotation_vector_camera_blocks = true;
  const auto s_fast = BundleAdjust(options, BundleAdjustmentConfig::Global(fast), &fast);
  options.rotation_vector_camera_blocks = false;
  const auto s_quat = BundleAdjust(options, BundleAdjustmentConfig::Global(quat), &quat);
  ASSERT_TRUE(s_fast.success) << s_fast.BriefReport();
  ASSERT_TRUE(s_quat.success) << s_quat.BriefReport();
  // Both converge (tolerances 1e-16 stop them at the minimum, ~25
  // iterations). Same problem: 3 free keyframes x 8 (6 pose + k1, k2) + 3 per point,
  // ambient 8 per camera block instead of 12 (quaternion, t, 5 params).
  const int points3 = 3 * static_cast<int>(fast.points().size());
  EXPECT_EQ(s_fast.num_effective_parameters, 3 * 8 + points3);
  EXPECT_EQ(s_quat.num_effective_parameters, 3 * 8 + points3);
  EXPECT_EQ(s_fast.num_parameters, 3 * 8 + points3);
  EXPECT_EQ(s_quat.num_parameters, 3 * 12 + points3);
  EXPECT_NEAR(s_fast.initial_cost, s_quat.initial_cost, 1e-12 * s_quat.initial_cost);
  EXPECT_NEAR(s_fast.final_cost, s_quat.final_cost, 1e-9 * s_quat.final_cost);
  EXPECT_LT(s_fast.final_rmse_px, 0.35);
  for (const auto& [id, kf] : fast.keyframes()) {
    const Keyframe& q = quat.keyframe(id);
    EXPECT_LT(kf.cam_from_world.rotation.angularDistance(q.cam_from_world.rotation), 1e-8);
    EXPECT_MATRIX_NEAR(kf.cam_from_world.translation, q.cam_from_world.translation, 1e-8);
    const auto& pf = fast.camera(kf.camera_id).params;
    const auto& pq = quat.camera(q.camera_id).params;
    ASSERT_EQ(pf.size(), pq.size());
    for (size_t i = 0; i < pf.size(); ++i) EXPECT_NEAR(pf[i], pq[i], 1e-6 * std::abs(pq[i]) + 1e-9);
    // Focal length and principal point are constant.
    EXPECT_EQ(pf[0], scene.map.camera(kf.camera_id).params[0]);
    EXPECT_EQ(pf[1], scene.map.camera(kf.camera_id).params[1]);
    EXPECT_EQ(pf[2], scene.map.camera(kf.camera_id).params[2]);
  }
  // The pose covariances (left rotation vector, translation) agree: the
  // J_l(w) mapping of the rotation-vector block against Ceres' quaternion
  // tangent scaled by 2.
  ASSERT_EQ(s_fast.covariance_status, CovarianceStatus::kOk) << s_fast.covariance_message;
  ASSERT_EQ(s_quat.covariance_status, CovarianceStatus::kOk) << s_quat.covariance_message;
  int compared = 0;
  for (const auto& [id, kf] : fast.keyframes()) {
    ASSERT_TRUE(kf.pose_covariance.has_value());
    const Matrix6d& cf = *kf.pose_covariance;
    const Matrix6d& cq = *quat.keyframe(id).pose_covariance;
    if (cq.norm() == 0) {
      EXPECT_EQ(cf.norm(), 0);  // gauge-fixed
      continue;
    }
    EXPECT_LE((cf - cq).norm(), 1e-5 * cq.norm()) << "keyframe " << id;
    ++compared;
  }
  EXPECT_EQ(compared, 3);
}

TEST(BundleAdjustment, AutoLinearSolverIsDenseSchurForFewCameras) {
  EXPECT_EQ(BaLinearSolverFromName("auto"), BaLinearSolver::kAuto);
  EXPECT_EQ(BaLinearSolverName(BaLinearSolver::kAuto), "AUTO");
  BundleAdjustmentOptions options;
  options.linear_solver = BaLinearSolver::kAuto;
  options.gauge = BaGauge::kFixTwoKeyframes;
  options.max_iterations = 2;
  {
    SynthScene s = MakeBalLikeScene(400, 6, 32);
    const auto sum = BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
    ASSERT_TRUE(sum.success) << sum.BriefReport();
    EXPECT_EQ(sum.linear_solver, "DENSE_SCHUR");  // 4 variable pose blocks
  }
  {
    // 103 variable pose blocks > kBaDenseSchurMaxBlocks.
    SynthScene s = MakeBalLikeScene(600, kBaDenseSchurMaxBlocks + 5, 33);
    const auto sum = BundleAdjust(options, BundleAdjustmentConfig::Global(s.map), &s.map);
    ASSERT_TRUE(sum.success) << sum.BriefReport();
    EXPECT_EQ(sum.num_variable_keyframes, kBaDenseSchurMaxBlocks + 3);
    EXPECT_EQ(sum.linear_solver, "SPARSE_SCHUR");
  }
}

TEST(BundleAdjustment, BalRotationVectorBlocksGiveTheQuaternionBlockCost) {
  AMLOC_REQUIRE_DATASET(path, "bal/problem-49-7776-pre.txt");
  const Map map = ReadBal(path);
  BundleAdjustmentOptions options;
  options.refine_focal = true;
  options.refine_distortion = true;
  options.gauge = BaGauge::kNone;
  options.linear_solver = BaLinearSolver::kDenseSchur;
  options.max_iterations = 5;
  options.function_tolerance = options.gradient_tolerance = options.parameter_tolerance = 1e-16;
  Map fast = map, quat = map;
  options.rotation_vector_camera_blocks = true;
  const auto s_fast = BundleAdjust(options, BundleAdjustmentConfig::Global(fast), &fast);
  options.rotation_vector_camera_blocks = false;
  const auto s_quat = BundleAdjust(options, BundleAdjustmentConfig::Global(quat), &quat);
  ASSERT_TRUE(s_fast.success && s_quat.success);
  EXPECT_EQ(s_fast.iterations, 5);
  EXPECT_EQ(s_fast.num_residual_blocks, s_quat.num_residual_blocks);
  EXPECT_NEAR(s_fast.initial_cost, s_quat.initial_cost, 1e-12 * s_quat.initial_cost);
  // Both take the same LM steps up to rounding; five steps reduce the cost
  // from 8.5e5 to ~1.3e4 (measured) in both.
  EXPECT_NEAR(s_fast.final_cost, s_quat.final_cost, 1e-6 * s_quat.final_cost);
  EXPECT_LT(s_fast.final_cost, 0.05 * s_fast.initial_cost);
}

}  // namespace
}  // namespace amloc
