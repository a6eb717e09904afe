// Internal: a bounding-volume hierarchy over a point set for view-frustum
// culling (used by LocalizationQuality and PotentialPointMap; not public API).
//
// Build: recursive median split along the longest box axis until a node holds
// at most `leaf_size` points; the points are renumbered so every node covers
// a contiguous range [begin, end) of `order()`.
// Query: the frustum of a pinhole camera (fx, fy, cx, cy, W, H) at
// cam_from_world is the intersection of four half-spaces through the camera
// centre (in camera coordinates x, y, z):
//   fx x + cx z >= 0,  (W - cx) z - fx x >= 0,
//   fy y + cy z >= 0,  (H - cy) z - fy y >= 0
// (their sum implies z > 0). A node is dropped when its box lies entirely on
// the negative side of one plane by more than a relative margin of 1e-9, so
// no point that passes the exact per-point test is ever dropped; nodes
// entirely inside all planes are emitted without testing their children.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"

namespace amloc::internal {

struct PinholeFrustumCamera {
  double fx = 1, fy = 1, cx = 0, cy = 0;
  double width = 1, height = 1;

  // The pinhole part of `camera` (distortion is ignored by the measures).
  static PinholeFrustumCamera From(const Camera& camera) {
    return {camera.FocalX(),     camera.FocalY(),
            camera.PrincipalX(), camera.PrincipalY(),
            static_cast<double>(camera.width), static_cast<double>(camera.height)};
  }
};

// The query camera of a measure: `camera_id`, or the map's camera with the
// smallest id when it is kInvalidCameraId. Throws InputError (source
// `options_name`, field camera_id) when the map has no cameras or lacks it.
const Camera& SelectQueryCamera(const Map& map, camera_t camera_id,
                                const std::string& options_name);

class FrustumIndex {
 public:
  FrustumIndex() = default;
  // `points` are not stored; order() gives the renumbering.
  void Build(const std::vector<Eigen::Vector3d>& points, int leaf_size);
  // order()[new_index] = old index.
  const std::vector<uint32_t>& order() const { return order_; }
  size_t num_points() const { return order_.size(); }

  // Appends to `ranges` the [begin, end) ranges (in the new numbering) of the
  // nodes that may hold points inside the frustum. Adjacent ranges merged.
  void Query(const Rigid3d& cam_from_world, const PinholeFrustumCamera& camera,
             std::vector<std::pair<uint32_t, uint32_t>>* ranges) const;

 private:
  struct Node {
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // axis-aligned box
    Eigen::Vector3d half = Eigen::Vector3d::Zero();
    uint32_t begin = 0, end = 0;
    int32_t left = -1, right = -1;  // children (-1 for a leaf)
  };
  std::vector<Node> nodes_;
  std::vector<uint32_t> order_;
};

}  // namespace amloc::internal
