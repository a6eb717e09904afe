// Poses as the CLI and pose files speak them: world_from_cam, i.e. the camera
// centre (tx, ty, tz) in world coordinates and the camera-to-world rotation as
// a unit quaternion (qw, qx, qy, qz). Map files store cam_from_world
// (COLMAP's convention); convert with Rigid3d::Inverse().
//
// Pose CSV files have the header `id,tx,ty,tz,qw,qx,qy,qz` and one pose per
// row. A quaternion whose norm differs from 1 by more than 1e-6 is rejected
// (it is normalised otherwise; one whose norm is 1 to within 4 machine
// epsilons is kept bit for bit, so a file written and read back is the same).
#pragma once

#include <cstdint>
#include <istream>
#include <string>
#include <vector>

#include "amloc/geometry/rigid3.h"

namespace amloc {

struct PoseRecord {
  int64_t id = 0;
  Rigid3d world_from_cam;
};

// Parses "tx,ty,tz,qw,qx,qy,qz". `source` names the option for errors
// (e.g. "--pose").
Rigid3d ParsePoseString(const std::string& text, const std::string& source);
// Formats as "tx,ty,tz,qw,qx,qy,qz" with 17 significant digits.
std::string FormatPoseString(const Rigid3d& world_from_cam);

std::vector<PoseRecord> ReadPosesCsv(std::istream& in, const std::string& source);
std::vector<PoseRecord> ReadPosesCsv(const std::string& path);
// Writes atomically.
void WritePosesCsv(const std::string& path, const std::vector<PoseRecord>& poses);
void WritePosesCsv(std::ostream& out, const std::vector<PoseRecord>& poses);

// Builds a unit quaternion from (w, x, y, z) text values, rejecting a norm
// that differs from 1 by more than `tolerance` (and zero quaternions).
Eigen::Quaterniond CheckedQuaternion(double w, double x, double y, double z,
                                     const std::string& source, const std::string& record,
                                     double tolerance = 1e-6);

}  // namespace amloc
