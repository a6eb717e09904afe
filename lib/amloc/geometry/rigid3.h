// Rigid transforms, named target_from_source (COLMAP's convention):
//   point_in_cam = cam_from_world * point_in_world
//   cam_from_world = cam_from_body * body_from_world
//
// Rotation is an Eigen::Quaterniond, whose coefficient storage order is
// (x, y, z, w). Text formats in this project (COLMAP, the CLI, pose CSV) write
// quaternions as (w, x, y, z); conversion happens only in the readers/writers.
// Ceres' rotation.h is (w, x, y, z) too: convert explicitly when calling it.
//
// Perturbations (for Jacobians, BA manifolds): left multiplication,
//   R <- Exp(delta_theta) * R,
// matching Ceres' EigenQuaternionManifold / QuaternionManifold plus.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <ostream>

namespace amloc {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : rotation(r), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return rotation * x + translation;
  }
  Rigid3d operator*(const Rigid3d& other) const {
    return Rigid3d(rotation * other.rotation, rotation * other.translation + translation);
  }
  Rigid3d Inverse() const {
    const Eigen::Quaterniond inv = rotation.inverse();
    return Rigid3d(inv, -(inv * translation));
  }
  // 3x4 matrix [R | t].
  Eigen::Matrix<double, 3, 4> ToMatrix() const;
  static Rigid3d FromMatrix(const Eigen::Matrix<double, 3, 4>& m);

  // For a cam_from_world transform: the camera centre in world coordinates,
  // c = -R^T t.
  Eigen::Vector3d CentreOfCamFromWorld() const {
    return -(rotation.inverse() * translation);
  }
};

// world_from_cam given the camera centre and the camera-to-world rotation.
inline Rigid3d WorldFromCamFromCentre(const Eigen::Vector3d& centre,
                                      const Eigen::Quaterniond& world_from_cam_rot) {
  return Rigid3d(world_from_cam_rot, centre);
}

// The angle of the relative rotation between a and b, in radians [0, pi].
double RotationAngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

// A rotation that turns the camera (z forward, x right, y down) to look from
// `eye` at `target`, with the image's "up" (-y) as close as possible to
// `world_up`. Returns cam_from_world. Requires eye != target and the viewing
// direction not parallel to world_up.
Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
               const Eigen::Vector3d& world_up);

std::ostream& operator<<(std::ostream& os, const Rigid3d& t);

}  // namespace amloc
