// Frame conventions between amloc's link frames and MAVLink's, explicit.
//
//   ENU  local: x east, y north, z up          (ROS REP 103 world)
//   NED  local: x north, y east, z down        (MAVLink LOCAL_NED)
//   FLU  body:  x forward, y left, z up        (amloc body, ROS base_link)
//   FRD  body:  x forward, y right, z down     (MAVLink / aeronautical body)
//
//   NedFromEnu(x, y, z) = (y, x, -z)   (its own inverse)
//   FrdFromFlu(x, y, z) = (x, -y, -z)  (its own inverse)
//   rotations: R_ned_from_frd = M * R_enu_from_flu * M' with M the axis
//   swaps above (M_enu_ned and M_flu_frd).
//
// The link's world frame (drone_link.h) is the take-off frame W: origin at
// the take-off point, x along the heading at take-off, z up. With the NED
// take-off position o and NED heading psi0 (clockwise from north):
//   p_ned = o + Rz_ned(psi0) * FrdFromFlu(p_w)
//   north = o_n + cos(psi0) x_w + sin(psi0) y_w
//   east  = o_e + sin(psi0) x_w - cos(psi0) y_w
//   down  = o_d - z_w
// and a world yaw (counter-clockwise, rad) theta is the NED yaw
// psi = psi0 - theta. psi0 = pi/2 makes W the ENU frame.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace amloc::online {

Eigen::Vector3d NedFromEnu(const Eigen::Vector3d& enu);
Eigen::Vector3d EnuFromNed(const Eigen::Vector3d& ned);
Eigen::Vector3d FrdFromFlu(const Eigen::Vector3d& flu);
Eigen::Vector3d FluFromFrd(const Eigen::Vector3d& frd);
// R_ned_from_frd of a body whose R_enu_from_flu is given, and back.
Eigen::Matrix3d NedFrdFromEnuFlu(const Eigen::Matrix3d& enu_from_flu);
Eigen::Matrix3d EnuFluFromNedFrd(const Eigen::Matrix3d& ned_from_frd);

// Z-Y-X (yaw, pitch, roll) Euler angles of R_ned_from_frd, as MAVLink's
// ATTITUDE / VISION_POSITION_ESTIMATE give them, and back.
Eigen::Vector3d RollPitchYawFromRotation(const Eigen::Matrix3d& ned_from_frd);
Eigen::Matrix3d RotationFromRollPitchYaw(double roll, double pitch, double yaw);

// A body-frame vector (FRD: an IMU's specific force or angular velocity, as
// HIGHRES_IMU gives them) in the level body frame FLU of amloc's links
// (drone_link.h: x forward along the heading, z up): the tilt (roll, pitch
// of ATTITUDE, rad) taken out, the yaw kept,
//   v_level_flu = FluFromFrd(Ry(pitch) Rx(roll) v_frd).
// At rest the specific force R' (0, 0, -g)_ned becomes (0, 0, +g). For the
// angular velocity the z component is then the rate about the vertical,
// d(yaw)/dt - d(roll)/dt sin(pitch) (the Euler yaw rate for small pitch).
Eigen::Vector3d LevelFluFromBodyFrd(const Eigen::Vector3d& v_frd, double roll, double pitch);

struct TakeoffFrame {
  Eigen::Vector3d origin_ned = Eigen::Vector3d::Zero();
  double yaw0_ned = 0.0;  // heading at take-off, rad, clockwise from north

  Eigen::Vector3d NedFromWorld(const Eigen::Vector3d& p_world) const;
  Eigen::Vector3d WorldFromNed(const Eigen::Vector3d& p_ned) const;
  // Directions (velocities): the same without the origin.
  Eigen::Vector3d NedFromWorldDirection(const Eigen::Vector3d& v_world) const;
  Eigen::Vector3d WorldFromNedDirection(const Eigen::Vector3d& v_ned) const;
  double WorldYawFromNedYaw(double yaw_ned) const;
  double NedYawFromWorldYaw(double yaw_world) const;
  // R_ned_from_frd of a body with R_world_from_flu, and back.
  Eigen::Matrix3d NedFrdFromWorldFlu(const Eigen::Matrix3d& world_from_flu) const;
  Eigen::Matrix3d WorldFluFromNedFrd(const Eigen::Matrix3d& ned_from_frd) const;
};

}  // namespace amloc::online
