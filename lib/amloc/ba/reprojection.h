// Reprojection residuals for keyframe bundle adjustment: analytic Jacobians
// (the default) and an automatic-differentiation variant of the same residual
// (option and benchmark baseline).
//
// Parameter blocks (all double arrays):
//   pose[7]   cam_from_world as (qx, qy, qz, qw, tx, ty, tz): Eigen's quaternion
//             coefficient storage order (x, y, z, w), then the translation.
//             Manifold: ceres::EigenQuaternionManifold x EuclideanManifold<3>
//             (PoseManifold() below). Ceres perturbs the quaternion on the left,
//             q <- [sin|d| d/|d|, cos|d|] * q, i.e. its tangent coordinate is
//             HALF the rotation vector (a tangent step d rotates by 2|d|).
//   point[3]  world position of the map point (m).
//   params[N] camera intrinsics in COLMAP order (geometry/camera.h).
//
// Residual (px), for an observation `observed` (pixel) of point p by a
// keyframe with cam_from_world (R(q), t) and camera model pi:
//   X = R(q) p + t                       (point in the camera frame)
//   (u, v) = (X_x / X_z, X_y / X_z)        (normalised image coordinates)
//   r = pi(u, v; params) - observed      (2-vector, pixels)
// The reprojection error of the paper's BA back end (Mostegel et al., ICRA
// 2014, Sec. III: keyframe poses and points are refined by minimising the sum
// of squared reprojection errors, rho(|r|^2) with an optional robust rho).
//
// R(q) p is evaluated with Eigen's formula p + 2w (v x p) + 2 v x (v x p),
// v = (qx, qy, qz), so the ambient Jacobians below are exact for that formula
// also slightly off the unit sphere (which is what a numerical check in the
// ambient space sees):
//   dX/dw = 2 (v x p)
//   dX/dv = 2 (-w [p]x + v p^T + (v.p) I - 2 p v^T)
//   dX/dt = I,  dX/dp = R(q)
//   d(u,v)/dX = [1/Z 0 -X/Z^2; 0 1/Z -Y/Z^2]
// followed by the distortion Jacobian of each model and the focal lengths.
// The residual is invalid (the functions return false, Ceres rejects the
// step) when X_z < kMinDepth.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>
#include <ceres/cost_function.h>
#include <ceres/evaluation_callback.h>
#include <ceres/manifold.h>

#include "amloc/geometry/camera.h"

namespace amloc {

// Points closer than this to the camera plane (in camera z, map units) make
// the residual invalid.
inline constexpr double kBaMinDepth = 1e-8;

// Evaluates the residual of one observation, with optional Jacobians in the
// ambient parameterisation, row-major (Ceres layout):
//   d_res_d_pose   2x7 (qx, qy, qz, qw, tx, ty, tz)
//   d_res_d_point  2x3
//   d_res_d_params 2xN (N = CameraModelNumParams(model))
// Returns false (outputs unspecified) if the point is behind the camera.
bool EvaluateReprojection(CameraModelId model, const double* pose,
                          const double* point, const double* params,
                          const Eigen::Vector2d& observed, double* residual,
                          double* d_res_d_pose = nullptr,
                          double* d_res_d_point = nullptr,
                          double* d_res_d_params = nullptr);

// Ceres cost function with blocks (pose[7], point[3], params[N]) and 2
// residuals. `analytic` chooses the hand-derived Jacobians (default) or
// ceres::AutoDiffCostFunction on a templated functor of the same formula.
std::unique_ptr<ceres::CostFunction> CreateReprojectionCost(CameraModelId model,
                                                            const Eigen::Vector2d& observed,
                                                            bool analytic = true);

// The same residual with the pose and the intrinsics in ONE block
// (pose_and_params[7 + N] = pose[7] then params[N]) and the point: blocks
// (pose_and_params, point[3]). Used when a refined camera belongs to exactly
// one keyframe (BAL): every camera block then has the same tangent size, so
// Ceres' Schur eliminator uses its template specialisation (<2, 3, 9> for
// RADIAL with f, k1, k2 refined) instead of the dynamic-size path.
std::unique_ptr<ceres::CostFunction> CreateReprojectionCostWithIntrinsics(
    CameraModelId model, const Eigen::Vector2d& observed, bool analytic = true);

// The pose manifold: ProductManifold<EigenQuaternionManifold,
// EuclideanManifold<3>>, tangent order [d_rot (half rotation vector, left), d_t].
std::unique_ptr<ceres::Manifold> CreatePoseManifold();

// Parameters of `model` that are focal lengths / principal point /
// distortion (indices into Camera::params).
std::vector<int> FocalParamIndices(CameraModelId model);
std::vector<int> PrincipalPointParamIndices(CameraModelId model);
std::vector<int> DistortionParamIndices(CameraModelId model);

// ---------------------------------------------------------------------------
// Rotation-vector camera block (the fast path of BundleAdjust for a refined
// camera owned by one keyframe, e.g. BAL).
//
// One Euclidean parameter block x = [w (3), t (3), c (V)] per keyframe, with
// no Ceres manifold:
//   R = Exp(w) R0    cam_from_world rotation; w a rotation vector applied on
//                    the left of the fixed R0 (the keyframe's rotation when
//                    the block was created, so w starts at 0);
//   t                the translation of cam_from_world;
//   c                the refined intrinsics, c_i = params[varying[i]]; the
//                    other params (e.g. the principal point) are constants.
// Residual as above with X = R p + t. Jacobians (exact):
//   dX/dw = -[R p]x J_l(w),  dX/dt = I,  dX/dp = R,
//   J_l(w) = I + (1 - cos a)/a^2 [w]x + (a - sin a)/a^3 [w]x^2,  a = |w|
// (the left Jacobian of SO(3): Exp(w + dw) = Exp(J_l(w) dw) Exp(w) to first
// order, so a covariance of w maps to the left rotation vector by J_l).
// Why: Ceres multiplies every residual block's ambient Jacobian by its
// manifold's PlusJacobian (a dynamic-size 2x12 by 12x9 product per
// observation for [quaternion | t | f, cx, cy, k1, k2] on a product/subset
// manifold) and calls the manifold's Plus per block per step; a Euclidean
// block of exactly the tangent size skips both, and R, J_l are computed
// once per camera per evaluation point (RotationVectorCache, a
// ceres::EvaluationCallback) instead of once per observation.
struct RotationVectorCamera {
  CameraModelId model = CameraModelId::kSimplePinhole;
  Eigen::Matrix3d rotation0 = Eigen::Matrix3d::Identity();  // R0
  std::vector<double> params;  // all N params; varying entries come from x
  std::vector<int> varying;    // indices into params, block order
  int BlockSize() const { return 6 + static_cast<int>(varying.size()); }

  // Per-evaluation-point cache (RotationVectorCache::PrepareForEvaluation):
  // R and J_l at w = cached_w. A cost function evaluated at another w (a
  // GradientChecker, Problem::Evaluate after the solve) computes them itself.
  double cached_w[3] = {0, 0, 0};
  Eigen::Matrix3d cached_rotation = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d cached_left_jacobian = Eigen::Matrix3d::Identity();
  // Sets the cache from the block's current w.
  void UpdateCache(const double* block);

  // The initial block [0, 0, 0, t, params[varying]].
  std::vector<double> InitialBlock(const Eigen::Vector3d& translation) const;
  // cam_from_world rotation and the full intrinsics of a block.
  Eigen::Matrix3d Rotation(const double* block) const;
  std::vector<double> Params(const double* block) const;
};

// R = Exp(w) (Rodrigues) and, if left_jacobian, J_l(w); Taylor terms below
// |w| = 1e-6.
void So3ExpAndLeftJacobian(const double* w, Eigen::Matrix3d* rotation,
                           Eigen::Matrix3d* left_jacobian = nullptr);

// Residual of one observation with a rotation-vector camera block, optional
// Jacobians row-major: d_res_d_block 2 x BlockSize(), d_res_d_point 2x3.
// Returns false if the point is behind the camera (X_z < kBaMinDepth).
bool EvaluateRotationVectorReprojection(const RotationVectorCamera& camera,
                                        const double* block, const double* point,
                                        const Eigen::Vector2d& observed, double* residual,
                                        double* d_res_d_block = nullptr,
                                        double* d_res_d_point = nullptr);

// Ceres cost with blocks (x[BlockSize()], point[3]), 2 residuals, analytic
// Jacobians; reads `camera` (not owned; must outlive the cost) and its cache.
std::unique_ptr<ceres::CostFunction> CreateRotationVectorReprojectionCost(
    const RotationVectorCamera* camera, const Eigen::Vector2d& observed);

// Fills the caches of the cameras from their blocks before Ceres evaluates
// at a new point (Problem::Options::evaluation_callback).
class RotationVectorCache : public ceres::EvaluationCallback {
 public:
  // Neither is owned.
  void Add(RotationVectorCamera* camera, const double* block) {
    entries_.push_back({camera, block});
  }
  bool empty() const { return entries_.empty(); }
  void PrepareForEvaluation(bool evaluate_jacobians, bool new_evaluation_point) override;
  void UpdateAll();

 private:
  struct Entry {
    RotationVectorCamera* camera;
    const double* block;
  };
  std::vector<Entry> entries_;
};

}  // namespace amloc
