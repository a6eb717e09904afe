// Triangulation and triangulation angles.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "amloc/geometry/rigid3.h"

namespace amloc {

// Linear (DLT) triangulation of one point from N >= 2 views, each given by
// cam_from_world and the normalised image coordinates (x/z, y/z) of the
// observation. Returns nullopt if the system is degenerate or the point ends
// behind any camera.
std::optional<Eigen::Vector3d> TriangulatePoint(
    const std::vector<Rigid3d>& cams_from_world,
    const std::vector<Eigen::Vector2d>& normalized_points);

// The angle at `point` between the rays to the camera centres c1 and c2,
// in radians [0, pi].
double TriangulationAngle(const Eigen::Vector3d& c1, const Eigen::Vector3d& c2,
                          const Eigen::Vector3d& point);

}  // namespace amloc
