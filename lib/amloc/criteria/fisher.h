// Covariance-based criteria of a candidate camera pose: the 6x6 Fisher
// information of the pose from the map points it sees, and the classical
// optimal-design scalarisations D-, E- and T-optimality (the baselines the
// paper's localization quality is compared against, issue 5).
//
// Pose and tangent space. A candidate pose is world_from_cam (R, c): R the
// camera-to-world rotation (Eigen quaternion, storage x, y, z, w), c the camera
// centre in world (m). The pose perturbation is the 6-vector
//
//   xi = [delta_theta (rad, world frame), delta_c (m, world frame)],
//   R <- Exp(delta_theta) * R   (left perturbation, as Ceres' quaternion
//                                manifolds),  c <- c + delta_c.
//
// Projection of a world point X: p = R^T (X - c) (camera frame, x right,
// y down, z forward), (u, v) = (p_x / p_z, p_y / p_z), pixel = K(u, v) with the
// camera model of geometry/camera.h (distortion included). Jacobians
//
//   d p / d delta_theta = R^T [X - c]_x        d p / d delta_c = -R^T
//   d p / d X           = R^T
//   d (u, v) / d p      = [1/z 0 -x/z^2; 0 1/z -y/z^2]
//   d pixel / d (u, v)  = diag(fx, fy) for pinhole models (else the
//                         derivative of the distortion model)
//
// so J_f = d pixel / d xi is 2x6 (the tangent order above) and
// J_point = d pixel / d X is 2x3.
//
// Fisher information (Gaussian pixel noise, one observation per visible
// point f; the Cramer-Rao bound of the pose is its inverse):
//
//   I = sum_f w_f J_f^T Sigma_f^-1 J_f,
//   Sigma_f = sigma^2 I_2 + J_point Sigma_point J_point^T   (px^2),
//
// where Sigma_point (m^2, world) is the point's BA covariance when the map
// carries one (and the option is on), and w_f is 1 or, for the "expected
// information" variant, the recognition probability p_f of the point at the
// pose (paper Eq. 5, 6). A point counts when it is in front of the camera
// (p_z > min_depth) and its pixel lies inside the image [0, W) x [0, H).
//
// Scalar criteria (lambda_i the eigenvalues of I, ascending):
//   D-opt = log det I = sum_i log lambda_i            (larger is better)
//   E-opt = lambda_min(I)                              (larger is better)
//   T-opt = tr(I^-1) (mixed units rad^2 + m^2; A-optimality in the design
//           literature, "T" in the issue)              (smaller is better)
//   T-opt position = tr of the delta_c block of I^-1   (m^2)
//   T-opt rotation = tr of the delta_theta block of I^-1 (rad^2)
// I is singular (fewer than 3 points, or collinear configurations) when
// lambda_min <= singular_tolerance * lambda_max (or lambda_max == 0): then
// status is kSingular, d_opt = -inf, t_opt* = +inf and no covariance; e_opt
// is still the (tiny) smallest eigenvalue.
#pragma once

#include <cstddef>
#include <functional>
#include <limits>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"

namespace amloc {

using Matrix26d = Eigen::Matrix<double, 2, 6>;
using Matrix23d = Eigen::Matrix<double, 2, 3>;

// Projects `point_in_world` into `camera` at pose `world_from_cam`. nullopt if
// the point is not in front (p_z <= min_depth). Optional outputs: the 2x6
// Jacobian with respect to xi = [delta_theta, delta_c] (left perturbation, see
// above) and the 2x3 Jacobian with respect to the point (px / m).
std::optional<Eigen::Vector2d> ProjectWithJacobians(const Camera& camera,
                                                    const Rigid3d& world_from_cam,
                                                    const Eigen::Vector3d& point_in_world,
                                                    Matrix26d* d_pixel_d_pose = nullptr,
                                                    Matrix23d* d_pixel_d_point = nullptr,
                                                    double min_depth = 1e-6);

// Applies the tangent perturbation xi = [delta_theta, delta_c] to a
// world_from_cam pose: R <- Exp(delta_theta) R, c <- c + delta_c.
Rigid3d PerturbWorldFromCam(const Rigid3d& world_from_cam,
                            const Eigen::Matrix<double, 6, 1>& xi);

struct FisherOptions {
  // Pixel noise standard deviation sigma (px) of every observation.
  double pixel_sigma = 1.0;
  // Add J_point Sigma_point J_point^T to Sigma_f for points that carry a BA
  // covariance (Point3D::covariance).
  bool use_point_covariance = true;
  // A point counts only if its camera-frame depth exceeds this (m).
  double min_depth = 1e-6;
  // And, if > 0, only if its depth is at most this (m); 0 = unlimited.
  double max_depth = 0.0;
  // Relative eigenvalue threshold below which I counts as singular.
  double singular_tolerance = 1e-12;

  // Human-readable problems ("" if fine).
  std::string Check() const;
};

enum class FisherStatus { kOk, kSingular };
std::string FisherStatusName(FisherStatus status);  // "ok", "singular"

// Per-point weight w_f for the expected-information variant (e.g. the
// recognition probability p_f at the pose). Called only for visible points.
using PointWeightFn = std::function<double(const Point3D& point)>;

struct FisherCriteria {
  Matrix6d information = Matrix6d::Zero();  // I, tangent order [theta, c]
  size_t visible_points = 0;                // points that contributed
  FisherStatus status = FisherStatus::kSingular;
  double d_opt = -std::numeric_limits<double>::infinity();
  double e_opt = 0.0;
  double t_opt = std::numeric_limits<double>::infinity();
  double t_opt_position = std::numeric_limits<double>::infinity();
  double t_opt_rotation = std::numeric_limits<double>::infinity();
  // I^-1 when status == kOk.
  std::optional<Matrix6d> covariance;
};

// I = sum_f w_f J_f^T Sigma_f^-1 J_f over the points of `map` visible from
// `world_from_cam` in `camera`. `weight` may be empty (w_f = 1).
// `visible_points` (optional) receives the number of contributing points.
Matrix6d FisherInformation(const Map& map, const Camera& camera,
                           const Rigid3d& world_from_cam, const FisherOptions& options,
                           const PointWeightFn& weight = {},
                           size_t* visible_points = nullptr);

// D/E/T criteria of a given information matrix (see the header comment).
FisherCriteria CriteriaFromInformation(const Matrix6d& information, size_t visible_points,
                                       const FisherOptions& options);

// FisherInformation followed by CriteriaFromInformation.
FisherCriteria ComputeFisherCriteria(const Map& map, const Camera& camera,
                                     const Rigid3d& world_from_cam,
                                     const FisherOptions& options,
                                     const PointWeightFn& weight = {});

}  // namespace amloc
