#include "amloc/geometry/rigid3.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/check.h"

namespace amloc {

Eigen::Matrix<double, 3, 4> Rigid3d::ToMatrix() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Rigid3d Rigid3d::FromMatrix(const Eigen::Matrix<double, 3, 4>& m) {
  return Rigid3d(Eigen::Quaterniond(Eigen::Matrix3d(m.leftCols<3>())).normalized(),
                 m.col(3));
}

double RotationAngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const double d = std::abs(a.normalized().dot(b.normalized()));
  return 2.0 * std::acos(std::min(1.0, d));
}

Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
               const Eigen::Vector3d& world_up) {
  Eigen::Vector3d z = target - eye;
  THROW_CHECK_GT(z.norm(), 0.0);
  z.normalize();
  Eigen::Vector3d x = (-world_up.normalized()).cross(z);
  THROW_CHECK_MSG(x.norm() > 1e-9, "viewing direction parallel to up");
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = x;
  world_from_cam.col(1) = y;
  world_from_cam.col(2) = z;
  const Eigen::Quaterniond q(world_from_cam);
  return Rigid3d(q.normalized(), eye).Inverse();
}

std::ostream& operator<<(std::ostream& os, const Rigid3d& t) {
  os << "Rigid3d(q_wxyz=[" << t.rotation.w() << ", " << t.rotation.x() << ", "
     << t.rotation.y() << ", " << t.rotation.z() << "], t=[" << t.translation.x() << ", "
     << t.translation.y() << ", " << t.translation.z() << "])";
  return os;
}

}  // namespace amloc
