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

#include <Eigen/Core>
#include <ceres/cost_function.h>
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

}  // namespace amloc
