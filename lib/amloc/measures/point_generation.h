// Point generation likelihood (paper Sec. IV): how many useful new map points
// a query pose is expected to create, from the keyframes' unmapped features.
//
// Frames: poses are cam_from_world; lengths in the map's unit.
//
// Building the potential point map (once per map):
//   * per keyframe k (its own camera, pinhole projection, distortion ignored,
//     visible iff z > 0 and (u, v) in [0, W) x [0, H)): count the map points
//     projecting into each of its B x B bins (B = 8); its unmapped features
//     whose pixel lies in a bin with more than t points (t = 3) are rejected
//     (features whose pixel lies outside the image are rejected too);
//   * from the remaining features take a seeded random subset of n = 100
//     (all of them, in index order, if there are at most n; the seed then
//     does not matter); otherwise a partial Fisher-Yates shuffle with
//     Rng(seed) (one stream over keyframes in increasing id order), the chosen
//     features then sorted by index;
//   * variable depth distribution (VDD) of k: depths z (camera frame of k) of
//     the map points k observes, those with z > 0; [0, z_max] split into
//     K = 20 equal bins, bin j = min(floor(K z / z_max), K - 1); per non-empty
//     bin j: P_j = n_j / sum n, mu_j = mean depth of its points;
//   * each selected feature spawns one potential point per non-empty bin j on
//     its viewing ray at depth mu_j: X = world_from_cam_k * (mu_j * (x, y, 1))
//     with (x, y) = camera_k.CamFromImg(pixel) (the full camera model), with
//     probability of existence P_j.
// Query pose i (centre c_i), query camera (smallest id unless given):
//   alpha = angle at X between c_k - X and c_i - X  (atan2 form)
//   s_alpha = alpha * cos(alpha) / (pi / 2)   for alpha <= pi / 2, else 0
//   likelihood = sum over potential points projecting inside the query image
//                (same pinhole test) of s_alpha * P_j.
// The potential points are indexed by a bounding-volume hierarchy and culled
// by the query frustum, as in localization_quality.h.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"

namespace amloc {

struct PointGenerationOptions {
  // t: features in a keyframe bin with more than t projected map points are
  // rejected (>= 0).
  int reject_threshold = 3;
  // n: features kept per keyframe (>= 0).
  int features_per_keyframe = 100;
  // K: bins of the variable depth distribution (>= 1).
  int depth_bins = 20;
  // Seed of the feature subset draw.
  uint64_t seed = 1;
  // Query camera; kInvalidCameraId = the map's camera with the smallest id.
  camera_t camera_id = kInvalidCameraId;
  // Bins per keyframe image side B for the rejection rule (>= 1).
  int bins = 8;
  // Cull with the bounding-volume hierarchy (false: plain loop; same result).
  bool use_spatial_index = true;
  // Points per hierarchy leaf (>= 1).
  int leaf_size = 32;

  // Throws InputError("likelihood options", "", field, ...) on a bad value.
  void Check() const;
};

struct PotentialPoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // world
  double probability = 0.0;                            // P_j
  keyframe_t keyframe_id = kInvalidKeyframeId;         // source keyframe k
  Eigen::Vector3d source_centre = Eigen::Vector3d::Zero();  // c_k, world
  feature_t feature_idx = kInvalidFeatureIdx;          // the unmapped feature
  int depth_bin = 0;                                   // j
  double depth = 0.0;                                  // mu_j
};

struct PointGenerationSummary {
  size_t num_keyframes = 0;
  size_t num_unmapped_features = 0;
  size_t num_rejected_features = 0;   // dense bins or outside the image
  size_t num_selected_features = 0;
  size_t num_keyframes_without_depths = 0;  // no observed point with z > 0
  size_t num_potential_points = 0;
};

class PotentialPointMap {
 public:
  // Builds the potential points and their index. Throws InputError on a map
  // without keyframes, a missing camera or bad options.
  PotentialPointMap(const Map& map, const PointGenerationOptions& options);
  // With default PointGenerationOptions.
  explicit PotentialPointMap(const Map& map);
  ~PotentialPointMap();
  PotentialPointMap(PotentialPointMap&&) noexcept;
  PotentialPointMap& operator=(PotentialPointMap&&) noexcept;

  // Potential points in build order (keyframe id, feature index, depth bin).
  const std::vector<PotentialPoint>& points() const;
  size_t size() const;
  const PointGenerationSummary& summary() const;
  const Camera& camera() const;
  const PointGenerationOptions& options() const;

  // The likelihood of a query view (sum of s_alpha * P_j, see above).
  double Likelihood(const Rigid3d& cam_from_world) const;
  // Same, counting only potential points j with mask[j] != 0 (mask.size()
  // must equal size()).
  double Likelihood(const Rigid3d& cam_from_world, const std::vector<uint8_t>& mask) const;
  // Indices (ascending) of the potential points that project inside the view.
  std::vector<uint32_t> VisiblePoints(const Rigid3d& cam_from_world) const;
  // Likelihood of many views in parallel (TBB); num_threads <= 0 = all cores.
  std::vector<double> LikelihoodMany(const std::vector<Rigid3d>& cams_from_world,
                                     int num_threads = 0) const;
  std::vector<double> LikelihoodMany(const std::vector<Rigid3d>& cams_from_world,
                                     const std::vector<uint8_t>& mask,
                                     int num_threads = 0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// s_alpha = alpha cos(alpha) / (pi / 2) for alpha in [0, pi/2], else 0.
double GenerationAngleScore(double alpha);

}  // namespace amloc
