// Point quality q_f (paper Sec. III-A, Eq. 1 and 2): how much a map point
// contributes to a stable pose estimate, from its triangulation angle and the
// number of keyframes that observe it.
//
//   q_f = q_alpha * q_out                                              (Eq. 1)
//   q_alpha = min(alpha_max(f) / alpha_cap, 1)                          (Eq. 2)
//   q_out   = min(|K_f| / N_g, 1),  N_g = 4 by default                  (Eq. 2)
//
// alpha_max(f) is the largest angle at the point X between the rays to the
// centres of any two distinct keyframes observing f (0 if fewer than two).
// |K_f| counts distinct observing keyframes (a track may list one keyframe
// twice; it counts once). alpha_cap is the upper quartile of alpha_max over
// all points of the map (UpperQuartile below), or an explicit value.
//
// Degenerate cap: if alpha_cap <= 0 (at least a quarter of the points have
// alpha_max = 0), q_alpha = 1 for alpha_max > 0 and 0 for alpha_max = 0
// (the limit of min(alpha_max / cap, 1) as cap -> 0+).
#pragma once

#include <vector>

#include "amloc/map/map.h"

namespace amloc {

// alpha_max(f) in radians [0, pi]: max over pairs of distinct observing
// keyframes (k1, k2) of the angle at point.xyz between c_k1 - X and c_k2 - X
// (TriangulationAngle). O(|K_f|^2).
double MaxTriangulationAngle(const Map& map, const Point3D& point);

// Number of distinct keyframes in the point's track, |K_f|.
int NumObservingKeyframes(const Point3D& point);

// The 75th percentile with linear interpolation between order statistics
// (numpy's default "linear" method): sort v ascending, h = 0.75 (n - 1),
// i = floor(h), result = v[i] + (h - i) (v[i+1] - v[i]) (v[i] if i = n - 1).
// 0 for an empty input.
double UpperQuartile(std::vector<double> values);

// General p-quantile (p in [0, 1]) with the same interpolation.
double Quantile(std::vector<double> values, double p);

// alpha_cap of a map: UpperQuartile of MaxTriangulationAngle over all points.
double AlphaCap(const Map& map);

// Eq. (1, 2) from the ingredients.
double PointQuality(double alpha_max, int num_keyframes, double alpha_cap, int n_g = 4);

}  // namespace amloc
