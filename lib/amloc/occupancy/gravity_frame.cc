#include "amloc/occupancy/gravity_frame.h"

#include <cmath>

#include "amloc/core/check.h"

namespace amloc {

GravityFrame::GravityFrame(const Eigen::Vector3d& up) {
  THROW_CHECK_MSG(up.allFinite() && up.norm() > 1e-12, "up = " << up.transpose());
  up_ = up.normalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - up_.x() * up_;
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitY() - up_.y() * up_;
  x.normalize();
  const Eigen::Vector3d y = up_.cross(x);
  world_from_gravity_.col(0) = x;
  world_from_gravity_.col(1) = y;
  world_from_gravity_.col(2) = up_;
}

double GravityFrame::YawOf(const Rigid3d& world_from_cam) const {
  const Eigen::Vector3d f = ToGravity(world_from_cam.rotation * Eigen::Vector3d::UnitZ());
  if (std::hypot(f.x(), f.y()) > 1e-9) return std::atan2(f.y(), f.x());
  const Eigen::Vector3d r = ToGravity(world_from_cam.rotation * Eigen::Vector3d::UnitX());
  // x_cam = (-up) x f, i.e. f rotated by -pi/2 about up: yaw(f) = yaw(x_cam) + pi/2.
  return WrapAngle(std::atan2(r.y(), r.x()) + M_PI / 2);
}

Rigid3d GravityFrame::HorizontalPose(const Eigen::Vector3d& centre_world, double yaw) const {
  const Eigen::Vector3d f(std::cos(yaw), std::sin(yaw), 0.0);
  const Eigen::Vector3d down(0.0, 0.0, -1.0);
  Eigen::Matrix3d gravity_from_cam;
  gravity_from_cam.col(0) = down.cross(f);
  gravity_from_cam.col(1) = down;
  gravity_from_cam.col(2) = f;
  const Eigen::Matrix3d world_from_cam = world_from_gravity_ * gravity_from_cam;
  return Rigid3d(Eigen::Quaterniond(world_from_cam).normalized(), centre_world);
}

double WrapAngle(double angle) {
  double a = std::fmod(angle, 2 * M_PI);
  if (a <= -M_PI) a += 2 * M_PI;
  if (a > M_PI) a -= 2 * M_PI;
  return a;
}

}  // namespace amloc
