#include "amloc/map/map_stats.h"

#include <algorithm>
#include <cmath>

namespace amloc {

MapStats ComputeMapStats(const Map& map) {
  MapStats s;
  s.num_cameras = map.cameras().size();
  s.num_keyframes = map.keyframes().size();
  s.num_points = map.points().size();
  s.num_observations = map.NumObservations();
  s.num_unmapped_features = map.NumUnmappedFeatures();
  if (!map.points().empty()) {
    s.bbox_min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    s.bbox_max = -s.bbox_min;
    for (const auto& [id, p] : map.points()) {
      s.bbox_min = s.bbox_min.cwiseMin(p.xyz);
      s.bbox_max = s.bbox_max.cwiseMax(p.xyz);
    }
    s.mean_track_length = double(s.num_observations) / double(s.num_points);
  }
  std::vector<double> errors;
  errors.reserve(s.num_observations);
  for (const auto& [id, p] : map.points()) {
    for (const TrackElement& e : p.track) {
      const auto err = map.ReprojectionError(p, e);
      if (err) {
        errors.push_back(*err);
      } else {
        ++s.num_behind;
      }
    }
  }
  if (!errors.empty()) {
    double sum_sq = 0;
    for (double e : errors) sum_sq += e * e;
    s.reprojection_rmse_px = std::sqrt(sum_sq / errors.size());
    s.reprojection_max_px = *std::max_element(errors.begin(), errors.end());
    const size_t mid = errors.size() / 2;
    std::nth_element(errors.begin(), errors.begin() + mid, errors.end());
    double median = errors[mid];
    if (errors.size() % 2 == 0) {
      median = 0.5 * (median + *std::max_element(errors.begin(), errors.begin() + mid));
    }
    s.reprojection_median_px = median;
  }
  for (const auto& [id, kf] : map.keyframes()) {
    s.keyframes.push_back({id, kf.name, kf.features.size(), kf.NumMappedFeatures()});
  }
  return s;
}

}  // namespace amloc
