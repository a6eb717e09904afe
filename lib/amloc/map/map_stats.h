// Summary statistics of a map (what `amloc map info` and `amloc demo` print).
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "amloc/map/map.h"

namespace amloc {

struct KeyframeStats {
  keyframe_t id = kInvalidKeyframeId;
  std::string name;
  size_t num_features = 0;
  size_t num_mapped = 0;  // features observing a map point ("visible points")
};

struct MapStats {
  size_t num_cameras = 0, num_keyframes = 0, num_points = 0;
  size_t num_observations = 0, num_unmapped_features = 0;
  // Axis-aligned bounding box of the points (zero if there are none).
  Eigen::Vector3d bbox_min = Eigen::Vector3d::Zero(), bbox_max = Eigen::Vector3d::Zero();
  double mean_track_length = 0;  // observations / points
  // Reprojection errors of all observations recomputed from the geometry
  // (px): root mean square, median and maximum. Observations behind their
  // camera are counted in `num_behind` and left out of the statistics.
  double reprojection_rmse_px = 0, reprojection_median_px = 0, reprojection_max_px = 0;
  size_t num_behind = 0;
  std::vector<KeyframeStats> keyframes;
};

MapStats ComputeMapStats(const Map& map);

}  // namespace amloc
