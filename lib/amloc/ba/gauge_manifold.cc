#include "amloc/ba/gauge_manifold.h"

#include <cmath>

#include <Eigen/Geometry>

namespace amloc {
namespace {

Eigen::Matrix3d Hat(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Vector3d CentreOf(const double* x) {
  const Eigen::Map<const Eigen::Quaterniond> q(x);
  const Eigen::Map<const Eigen::Vector3d> t(x + 4);
  return -(q.conjugate() * t);
}

}  // namespace

Eigen::Matrix<double, 3, 2> OrthogonalBasis(const Eigen::Vector3d& n) {
  int axis = 0;
  n.cwiseAbs().minCoeff(&axis);
  const Eigen::Vector3d b1 = n.cross(Eigen::Vector3d::Unit(axis)).normalized();
  Eigen::Matrix<double, 3, 2> b;
  b.col(0) = b1;
  b.col(1) = n.cross(b1);
  return b;
}

bool BaselineGaugeManifold::Plus(const double* x, const double* delta,
                                 double* x_plus_delta) const {
  const ceres::EigenQuaternionManifold rot;
  if (!rot.Plus(x, delta, x_plus_delta)) return false;
  const Eigen::Vector3d d = CentreOf(x) - anchor_;
  const double r = d.norm();
  if (!(r > 0)) return false;
  const Eigen::Vector3d n = d / r;
  const Eigen::Vector3d a = OrthogonalBasis(n) * Eigen::Vector2d(delta[3], delta[4]);
  const double na = a.norm();
  Eigen::Vector3d c_new;
  if (na < 1e-12 * r) {
    c_new = anchor_ + r * (n + a / r).normalized();
  } else {
    c_new = anchor_ + r * (std::cos(na / r) * n + std::sin(na / r) * (a / na));
  }
  const Eigen::Map<const Eigen::Quaterniond> q_new(x_plus_delta);
  Eigen::Map<Eigen::Vector3d>(x_plus_delta + 4) = -(q_new * c_new);
  return true;
}

bool BaselineGaugeManifold::PlusJacobian(const double* x, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 7, 5, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  Eigen::Matrix<double, 4, 3, Eigen::RowMajor> jq;
  const ceres::EigenQuaternionManifold rot;
  if (!rot.PlusJacobian(x, jq.data())) return false;
  J.block<4, 3>(0, 0) = jq;
  J.block<3, 5>(4, 0) = TangentToPoseTangent(x).bottomRows<3>();
  return true;
}

Eigen::Matrix<double, 6, 5> BaselineGaugeManifold::TangentToPoseTangent(
    const double* x) const {
  const Eigen::Map<const Eigen::Quaterniond> q(x);
  const Eigen::Map<const Eigen::Vector3d> t(x + 4);
  const Eigen::Vector3d d = CentreOf(x) - anchor_;
  const Eigen::Matrix<double, 3, 2> B = OrthogonalBasis(d.normalized());
  Eigen::Matrix<double, 6, 5> P = Eigen::Matrix<double, 6, 5>::Zero();
  P.block<3, 3>(0, 0).setIdentity();
  P.block<3, 3>(3, 0) = -2.0 * Hat(t);
  P.block<3, 2>(3, 3) = -(q.toRotationMatrix() * B);
  return P;
}

bool BaselineGaugeManifold::Minus(const double* y, const double* x,
                                  double* y_minus_x) const {
  const ceres::EigenQuaternionManifold rot;
  if (!rot.Minus(y, x, y_minus_x)) return false;
  const Eigen::Vector3d dx = CentreOf(x) - anchor_;
  const Eigen::Vector3d dy = CentreOf(y) - anchor_;
  const double r = dx.norm();
  if (!(r > 0) || !(dy.norm() > 0)) return false;
  const Eigen::Vector3d nx = dx / r, ny = dy.normalized();
  const double angle = std::atan2(nx.cross(ny).norm(), nx.dot(ny));
  const Eigen::Vector3d m = ny - nx.dot(ny) * nx;
  Eigen::Vector2d s = Eigen::Vector2d::Zero();
  if (m.norm() > 0) s = r * angle * OrthogonalBasis(nx).transpose() * m.normalized();
  y_minus_x[3] = s.x();
  y_minus_x[4] = s.y();
  return true;
}

bool BaselineGaugeManifold::MinusJacobian(const double* x, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 5, 7, Eigen::RowMajor>> J(jacobian);
  constexpr double kStep = 1e-6;
  for (int k = 0; k < 7; ++k) {
    double yp[7], ym[7];
    for (int i = 0; i < 7; ++i) yp[i] = ym[i] = x[i];
    yp[k] += kStep;
    ym[k] -= kStep;
    double dp[5], dm[5];
    if (!Minus(yp, x, dp) || !Minus(ym, x, dm)) return false;
    for (int i = 0; i < 5; ++i) J(i, k) = (dp[i] - dm[i]) / (2 * kStep);
  }
  return true;
}

}  // namespace amloc
