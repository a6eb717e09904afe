#include "amloc/geometry/triangulation.h"

#include <cmath>

#include <Eigen/SVD>

#include "amloc/core/check.h"

namespace amloc {

std::optional<Eigen::Vector3d> TriangulatePoint(
    const std::vector<Rigid3d>& cams_from_world,
    const std::vector<Eigen::Vector2d>& normalized_points) {
  THROW_CHECK_EQ(cams_from_world.size(), normalized_points.size());
  const size_t n = cams_from_world.size();
  if (n < 2) return std::nullopt;
  Eigen::MatrixXd A(2 * n, 4);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Matrix<double, 3, 4> P = cams_from_world[i].ToMatrix();
    A.row(2 * i) = normalized_points[i].x() * P.row(2) - P.row(0);
    A.row(2 * i + 1) = normalized_points[i].y() * P.row(2) - P.row(1);
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d X = svd.matrixV().col(3);
  if (std::abs(X[3]) < 1e-12) return std::nullopt;
  const Eigen::Vector3d point = X.head<3>() / X[3];
  if (!point.allFinite()) return std::nullopt;
  for (const Rigid3d& c : cams_from_world) {
    if ((c * point).z() <= 0) return std::nullopt;
  }
  return point;
}

double TriangulationAngle(const Eigen::Vector3d& c1, const Eigen::Vector3d& c2,
                          const Eigen::Vector3d& point) {
  const Eigen::Vector3d a = c1 - point;
  const Eigen::Vector3d b = c2 - point;
  const double na = a.norm(), nb = b.norm();
  if (na == 0 || nb == 0) return 0.0;
  // atan2 of |a x b| and a.b is accurate for small and large angles alike.
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace amloc
