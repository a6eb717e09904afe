// The gravity-aligned frame the planner works in (paper Sec. V): z along the
// map's up direction (MapMetadata::up, opposite of gravity), x and y
// horizontal. The horizontal basis is fixed by the world axes, so the frame
// does not depend on any pose:
//   x_g = normalise(e_x - (e_x . up) up)   (e_y instead if e_x is parallel to up)
//   y_g = up x x_g,  z_g = up.
// world_from_gravity = [x_g y_g z_g] (rotation only; both frames share the
// world origin and unit).
//
// The vehicle's camera looks horizontally; its pose is the camera centre and
// a yaw psi about up, measured in the gravity frame from x_g towards y_g. The
// camera axes (x right, y down, z forward, the project's convention) are then
//   z_cam = f = cos(psi) x_g + sin(psi) y_g,  y_cam = -up,  x_cam = y_cam x z_cam,
// which for up = +z and psi = 0 is the synthetic room's yaw-0 camera (looking
// along +x, x right = -y, y down = -z).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "amloc/geometry/rigid3.h"

namespace amloc {

class GravityFrame {
 public:
  // `up` need not be unit length; it must be non-zero and finite (checked).
  explicit GravityFrame(const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());

  const Eigen::Matrix3d& world_from_gravity() const { return world_from_gravity_; }
  const Eigen::Vector3d& up() const { return up_; }

  Eigen::Vector3d ToGravity(const Eigen::Vector3d& world) const {
    return world_from_gravity_.transpose() * world;
  }
  Eigen::Vector3d ToWorld(const Eigen::Vector3d& gravity) const {
    return world_from_gravity_ * gravity;
  }

  // Yaw (rad, in (-pi, pi]) of the horizontal projection of the camera's
  // optical axis R * e_z of a world_from_cam pose; if the optical axis is
  // (nearly) vertical, the heading of the camera's x axis minus pi/2 is used.
  double YawOf(const Rigid3d& world_from_cam) const;

  // world_from_cam of a horizontally looking camera at `centre_world` with
  // yaw `yaw` (rad), as in the header comment.
  Rigid3d HorizontalPose(const Eigen::Vector3d& centre_world, double yaw) const;

 private:
  Eigen::Matrix3d world_from_gravity_;
  Eigen::Vector3d up_;
};

// Wraps an angle to (-pi, pi].
double WrapAngle(double angle);

}  // namespace amloc
