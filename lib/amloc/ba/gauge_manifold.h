// The gauge of a monocular map and the manifold that fixes it.
//
// A monocular reconstruction is defined up to a similarity: 7 degrees of
// gauge freedom (3 rotation, 3 translation, 1 scale). The default gauge of
// the BA back end (BaGauge::kFirstAndBaseline) fixes the first keyframe's
// pose (6 dof) and the distance between the first two keyframe centres (1
// dof): the paper's metric initialisation from a known baseline (Mostegel et
// al., ICRA 2014, Sec. III-A) stays exactly as initialised. It does so
// exactly, not with a prior: the second keyframe's pose lives on the
// 5-dimensional manifold
//   { (R, t) : |c(R, t) - c0| = r },  c(R, t) = -R^T t  (camera centre),
// with c0 the (constant) first keyframe centre and r the initial baseline.
//
// BaselineGaugeManifold: ambient = the 7-vector pose (qx, qy, qz, qw, tx, ty,
// tz) of cam_from_world (see reprojection.h), tangent = 5-vector
//   [d_rot (3): Ceres' EigenQuaternionManifold tangent, i.e. HALF the left
//               rotation vector, q <- Exp(2 d_rot) q;
//    d_s   (2): arc-length step (map units) of the centre on the sphere of
//               radius r around c0, along the basis B(n) of the plane
//               orthogonal to n = (c - c0)/r].
// Plus: R' = Exp(2 d_rot) R, c' = c0 + r (cos(|a|/r) n + sin(|a|/r) a/|a|)
// with a = B d_s, and t' = -R' c'. The camera keeps its orientation change and
// its centre slides on the sphere. Plus Jacobian at d = 0:
//   d q'/d d_rot = EigenQuaternionManifold::PlusJacobian (4x3)
//   d t'/d d_rot = -2 [t]x,   d t'/d d_s = -R B,   d q'/d d_s = 0.
// Minus is the exact inverse (quaternion log, sphere log). MinusJacobian is
// computed by central differences of Minus (Ceres does not call it while
// solving or computing covariances; it is there for completeness and for
// ceres' manifold invariant tests).
#pragma once

#include <Eigen/Core>
#include <ceres/manifold.h>

namespace amloc {

class BaselineGaugeManifold final : public ceres::Manifold {
 public:
  // `anchor_centre`: the first keyframe's centre c0 (world frame), held fixed.
  explicit BaselineGaugeManifold(const Eigen::Vector3d& anchor_centre)
      : anchor_(anchor_centre) {}

  int AmbientSize() const override { return 7; }
  int TangentSize() const override { return 5; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;

  // The linear map from this manifold's tangent (5) to the pose manifold's
  // tangent [d_rot (half rotation vector), d_t] (6) at x, so that a 5x5
  // covariance C gives the 6x6 pose covariance P C P^T:
  //   P = [I 0; -2 [t]x  -R B].
  Eigen::Matrix<double, 6, 5> TangentToPoseTangent(const double* x) const;

  const Eigen::Vector3d& anchor() const { return anchor_; }

 private:
  Eigen::Vector3d anchor_;
};

// An orthonormal basis (3x2, columns) of the plane orthogonal to unit `n`,
// a deterministic function of n.
Eigen::Matrix<double, 3, 2> OrthogonalBasis(const Eigen::Vector3d& n);

}  // namespace amloc
