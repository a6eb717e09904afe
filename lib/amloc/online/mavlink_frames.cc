#include "amloc/online/mavlink_frames.h"

#include <algorithm>
#include <cmath>

namespace amloc::online {
namespace {

// Axis swap matrices (each its own inverse).
Eigen::Matrix3d NedFromEnuMatrix() {
  Eigen::Matrix3d m;
  m << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return m;
}
Eigen::Matrix3d FrdFromFluMatrix() { return Eigen::Vector3d(1, -1, -1).asDiagonal(); }

// R_ned_from_w: columns are the world axes in NED.
Eigen::Matrix3d NedFromWorldMatrix(double yaw0) {
  const double c = std::cos(yaw0), s = std::sin(yaw0);
  Eigen::Matrix3d m;
  m << c, s, 0, s, -c, 0, 0, 0, -1;
  return m;
}

}  // namespace

Eigen::Vector3d NedFromEnu(const Eigen::Vector3d& enu) { return {enu.y(), enu.x(), -enu.z()}; }
Eigen::Vector3d EnuFromNed(const Eigen::Vector3d& ned) { return {ned.y(), ned.x(), -ned.z()}; }
Eigen::Vector3d FrdFromFlu(const Eigen::Vector3d& flu) { return {flu.x(), -flu.y(), -flu.z()}; }
Eigen::Vector3d FluFromFrd(const Eigen::Vector3d& frd) { return {frd.x(), -frd.y(), -frd.z()}; }

Eigen::Matrix3d NedFrdFromEnuFlu(const Eigen::Matrix3d& enu_from_flu) {
  return NedFromEnuMatrix() * enu_from_flu * FrdFromFluMatrix();
}
Eigen::Matrix3d EnuFluFromNedFrd(const Eigen::Matrix3d& ned_from_frd) {
  return NedFromEnuMatrix() * ned_from_frd * FrdFromFluMatrix();
}

Eigen::Vector3d RollPitchYawFromRotation(const Eigen::Matrix3d& r) {
  // R = Rz(yaw) Ry(pitch) Rx(roll).
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  return {roll, pitch, yaw};
}

Eigen::Matrix3d RotationFromRollPitchYaw(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d LevelFluFromBodyFrd(const Eigen::Vector3d& v_frd, double roll, double pitch) {
  const Eigen::Matrix3d level_from_frd = RotationFromRollPitchYaw(roll, pitch, 0.0);
  return FluFromFrd(level_from_frd * v_frd);
}

Eigen::Vector3d TakeoffFrame::NedFromWorld(const Eigen::Vector3d& p_world) const {
  return origin_ned + NedFromWorldMatrix(yaw0_ned) * p_world;
}
Eigen::Vector3d TakeoffFrame::WorldFromNed(const Eigen::Vector3d& p_ned) const {
  return NedFromWorldMatrix(yaw0_ned).transpose() * (p_ned - origin_ned);
}
Eigen::Vector3d TakeoffFrame::NedFromWorldDirection(const Eigen::Vector3d& v) const {
  return NedFromWorldMatrix(yaw0_ned) * v;
}
Eigen::Vector3d TakeoffFrame::WorldFromNedDirection(const Eigen::Vector3d& v) const {
  return NedFromWorldMatrix(yaw0_ned).transpose() * v;
}
double TakeoffFrame::WorldYawFromNedYaw(double yaw_ned) const {
  return std::remainder(yaw0_ned - yaw_ned, 2 * M_PI);
}
double TakeoffFrame::NedYawFromWorldYaw(double yaw_world) const {
  return std::remainder(yaw0_ned - yaw_world, 2 * M_PI);
}
Eigen::Matrix3d TakeoffFrame::NedFrdFromWorldFlu(const Eigen::Matrix3d& world_from_flu) const {
  return NedFromWorldMatrix(yaw0_ned) * world_from_flu * FrdFromFluMatrix();
}
Eigen::Matrix3d TakeoffFrame::WorldFluFromNedFrd(const Eigen::Matrix3d& ned_from_frd) const {
  return NedFromWorldMatrix(yaw0_ned).transpose() * ned_from_frd * FrdFromFluMatrix();
}

}  // namespace amloc::online
