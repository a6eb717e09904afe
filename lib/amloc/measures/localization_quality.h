// Localization quality of a camera pose on a saved map (paper Sec. III,
// Eq. 1-9): how well monocular localization is predicted to hold at the pose.
//
// Frames and units: every pose argument is cam_from_world (the map's
// convention; the CLI converts the world_from_cam poses it reads). Lengths are
// the map's unit, angles radians, pixels COLMAP's convention.
//
// Per map point f (precomputed once per map, see point_quality.h):
//   q_f = q_alpha * q_out                                      (Eq. 1, 2)
//   source keyframe k: the observing keyframe with the smallest id
//     (SourceKeyframeRule::kSmallestId), or the observing keyframe giving the
//     largest p_f for the query (kLargestRecognition); its observation of f
//     gives the pyramid level l (the smallest feature index if k observes f
//     more than once);
//   patch normal n: unit vector from X to the centre c_k
//     (NormalRule::kToSourceCentre) or minus k's optical axis in the world,
//     n = -R_k^T e_z (kMinusOpticalAxis, PTAM's assumption).
// Per query pose with centre c:
//   cos(alpha) = n . (c - X) / ||c - X||,  s = ||X - c|| / ||X - c_k||
//   p_f = p_alpha(alpha) * p_s(s, l)                           (Eq. 5, 6)
// Projection: pinhole with the query camera's fx, fy, cx, cy (distortion is
// ignored); (x, y, z) = R X + t; a point is visible iff z > 0 and
//   u = fx (x / z) + cx in [0, W),  v = fy (y / z) + cy in [0, H)
// (evaluated as x * (1 / z); a point exactly on a pixel or bin border may
// round either way, as with any floating-point test).
// Bins: B x B (B = 8), bin (i, j) = (min(floor(B u / W), B-1),
//   min(floor(B v / H), B-1)); flat index j * B + i (row-major, v rows).
//   s_0(b) = sum over visible points in b of p_f * q_f              (Eq. 7)
//   q_b = min(s_0(b) / s_0,max, 1), all q_b = 0 if s_0,max = 0        (Eq. 8)
//   s_0,max = max_b s_0(b) of the reference view (default: the pose of the
//   keyframe with the largest id), or an explicit value.
// Relative score on an n x n grid of values q (Eq. 9):
//   s_r(x) = q_x * max_y [ q_y * d(x, y) / d_max(x) ]
//   d = Euclidean distance between cell centres in cell units,
//   d_max(x) = max_y d(x, y); for n = 1, s_r = q.
// Robust pyramid: level l has (B / 2^l)^2 cells; a cell's value is the max of
//   the level-0 q_b it covers, where a level-0 bin whose ring index
//   r = min(i, j, B-1-i, B-1-j) is < excluded_rings[l] counts as 0
//   (default {0, 1, 1, 2}: the outer ring is 0 on levels 1 and 2, the two
//   outer rings on level 3). q_l = mean over the level's cells of s_r.
// Localization quality = mean over levels of q_l = (q_0+q_1+q_2+q_3)/4.
//
// Sanity anchors: every bin saturated -> 1; no visible point -> 0; all
// points in one bin -> q_0 = 0.
//
// Speed: the points are stored structure-of-arrays in the leaf order of a
// bounding-volume hierarchy (median splits, leaves of `leaf_size` points),
// with everything pose-independent precomputed per point (q_f, the unit patch
// normal n, the Eq. (6) breakpoints scaled by ||X - c_k|| and the reciprocal
// slopes). Each query culls the hierarchy against the four side planes of the
// view frustum (conservatively, with a small margin) and runs the exact
// per-point test above on the surviving ranges: cost grows with the points a
// pose can see, not with the map. The per-point work is branch-free, four
// points at a time (SSE2, or AVX2 when the CPU has it: runtime dispatch, no
// FMA, the same IEEE operations as the scalar formulas above); each bin score
// is summed as four partial sums (point index mod 4), so the result equals
// the plain loop over all points up to floating-point summation order
// (tested to 1e-12). EvaluateMany scores poses in groups of 8 over cache
// tiles of the point arrays; its results equal Evaluate's bit for bit.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"
#include "amloc/measures/recognition_model.h"

namespace amloc {

enum class SourceKeyframeRule {
  kSmallestId,          // default: the observing keyframe with the smallest id
  kLargestRecognition,  // the observing keyframe that maximises p_f per query
};

enum class NormalRule {
  kToSourceCentre,    // default: n = (c_k - X) / ||c_k - X||
  kMinusOpticalAxis,  // n = -(optical axis of k in the world) (PTAM)
};

struct QualityOptions {
  // Which observing keyframe is the point's source (level, normal, scale ref).
  SourceKeyframeRule source_keyframe = SourceKeyframeRule::kSmallestId;
  // How the patch normal n of a point is chosen.
  NormalRule normal = NormalRule::kToSourceCentre;
  // Explicit alpha_cap (radians, >= 0); unset = upper quartile of alpha_max.
  std::optional<double> alpha_cap;
  // N_g of q_out = min(|K_f| / N_g, 1) (Eq. 2); >= 1.
  int n_g = 4;
  // p_alpha and p_s model (Eq. 5, 6); defaults are the paper's.
  RecognitionModel recognition;
  // Bins per image side B (power of two, >= 1); the pyramid has
  // log2(B) + 1 levels.
  int bins = 8;
  // Per pyramid level l: level-0 bins with ring index < excluded_rings[l]
  // count as 0 on that level. Size must be log2(bins) + 1.
  std::vector<int> excluded_rings = {0, 1, 1, 2};
  // Query camera; kInvalidCameraId = the map's camera with the smallest id.
  camera_t camera_id = kInvalidCameraId;
  // Explicit s_0,max (>= 0); unset = the reference view's largest bin score
  // (the last keyframe's pose unless SetReference is called).
  std::optional<double> s0_max;
  // Cull with the bounding-volume hierarchy (false: test every point; same
  // result, for checking and benchmarking).
  bool use_spatial_index = true;
  // Points per hierarchy leaf (>= 1).
  int leaf_size = 64;

  // Throws InputError("quality options", "", field, ...) on a bad value.
  void Check() const;
};

struct QualityResult {
  // Localization quality, mean of `levels`, in [0, 1].
  double quality = 0.0;
  // q_0 ... q_L (L = log2(bins)), each in [0, 1].
  std::vector<double> levels;
  // Points in front of the camera that project inside the image.
  size_t visible_points = 0;
  // q_b (Eq. 8), B*B values, flat index j * B + i; empty unless requested.
  std::vector<double> q_b;
  // s_0(b) (Eq. 7), same layout; empty unless requested.
  std::vector<double> bin_scores;
};

// Mean over an n x n grid of s_r (Eq. 9); `values` row-major, size n * n.
double MeanRelativeScore(const std::vector<double>& values, int n);

// The pyramid levels q_0 ... q_L from the level-0 q_b (size bins * bins), with
// the ring exclusion rule above.
std::vector<double> PyramidLevels(const std::vector<double>& q_b, int bins,
                                  const std::vector<int>& excluded_rings);

class LocalizationQuality {
 public:
  // Precomputes per-point q_f, source keyframe data and the spatial index,
  // then sets s_0,max from options.s0_max or the last keyframe's view.
  // Throws InputError on an empty map, a map without keyframes, a missing
  // camera, or bad options. Does not keep a reference to `map`.
  LocalizationQuality(const Map& map, const QualityOptions& options);
  // With default QualityOptions.
  explicit LocalizationQuality(const Map& map);
  ~LocalizationQuality();
  LocalizationQuality(LocalizationQuality&&) noexcept;
  LocalizationQuality& operator=(LocalizationQuality&&) noexcept;

  // Sets s_0,max to the largest bin score of the view `cam_from_world` and
  // returns it (0 if the view sees nothing, in which case every q_b is 0).
  double SetReference(const Rigid3d& cam_from_world);
  // Sets s_0,max explicitly (>= 0, finite).
  void SetS0Max(double s0_max);
  double s0_max() const;
  double alpha_cap() const;
  const Camera& camera() const;
  const QualityOptions& options() const;
  size_t num_points() const;

  // s_0(b) (Eq. 7) of a view, B*B values; `visible_points` optional output.
  std::vector<double> BinScores(const Rigid3d& cam_from_world,
                                size_t* visible_points = nullptr) const;
  // The full score of one view. `with_bins` fills q_b and bin_scores.
  QualityResult Evaluate(const Rigid3d& cam_from_world, bool with_bins = false) const;
  // Evaluate for many views in parallel (TBB); num_threads <= 0 = all cores.
  // Results are in input order and identical to Evaluate's.
  std::vector<QualityResult> EvaluateMany(const std::vector<Rigid3d>& cams_from_world,
                                          int num_threads = 0,
                                          bool with_bins = false) const;

  // Per-point precomputed values, in the map's point id order (index i is the
  // i-th point of map.points()).
  double PointQualityOf(size_t i) const;
  point3D_t PointIdOf(size_t i) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace amloc
