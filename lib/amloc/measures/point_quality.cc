#include "amloc/measures/point_quality.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/check.h"
#include "amloc/geometry/triangulation.h"

namespace amloc {

namespace {

std::vector<keyframe_t> DistinctKeyframes(const Point3D& point) {
  std::vector<keyframe_t> ids;
  ids.reserve(point.track.size());
  for (const TrackElement& e : point.track) ids.push_back(e.keyframe_id);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

}  // namespace

int NumObservingKeyframes(const Point3D& point) {
  return static_cast<int>(DistinctKeyframes(point).size());
}

double MaxTriangulationAngle(const Map& map, const Point3D& point) {
  const std::vector<keyframe_t> ids = DistinctKeyframes(point);
  std::vector<Eigen::Vector3d> centres;
  centres.reserve(ids.size());
  for (keyframe_t id : ids) centres.push_back(map.keyframe(id).Centre());
  double best = 0.0;
  for (size_t a = 0; a < centres.size(); ++a) {
    for (size_t b = a + 1; b < centres.size(); ++b) {
      best = std::max(best, TriangulationAngle(centres[a], centres[b], point.xyz));
    }
  }
  return best;
}

double Quantile(std::vector<double> values, double p) {
  THROW_CHECK(p >= 0 && p <= 1);
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double h = p * static_cast<double>(values.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(h));
  if (i + 1 >= values.size()) return values.back();
  return values[i] + (h - static_cast<double>(i)) * (values[i + 1] - values[i]);
}

double UpperQuartile(std::vector<double> values) { return Quantile(std::move(values), 0.75); }

double AlphaCap(const Map& map) {
  std::vector<double> angles;
  angles.reserve(map.points().size());
  for (const auto& [id, p] : map.points()) angles.push_back(MaxTriangulationAngle(map, p));
  return UpperQuartile(std::move(angles));
}

double PointQuality(double alpha_max, int num_keyframes, double alpha_cap, int n_g) {
  THROW_CHECK_GE(n_g, 1);
  // Eq. (2).
  double q_alpha;
  if (alpha_cap > 0) {
    q_alpha = std::min(alpha_max / alpha_cap, 1.0);
  } else {
    q_alpha = alpha_max > 0 ? 1.0 : 0.0;  // limit cap -> 0+
  }
  const double q_out = std::min(static_cast<double>(num_keyframes) / n_g, 1.0);
  // Eq. (1).
  return q_alpha * q_out;
}

}  // namespace amloc
