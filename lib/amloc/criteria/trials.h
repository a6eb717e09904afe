// Localization trials: the ground truth of "does localization hold at this
// pose?" against which the criteria are judged (issue 5).
//
// A trial at a true camera pose world_from_cam (R, c) of a scene:
//   1. visible points: truth points in front of the camera (z > min_depth,
//      and z <= max_depth if set) whose projection lies in the image;
//   2. each visible point f is recognised with probability
//        p_f = p_alpha(alpha) * p_s(s, l)           (paper Eq. 5, 6)
//      from the *true* recognition model (an input, by default not the one the
//      measure assumes): source keyframe k = the observing keyframe with the
//      smallest id, l = the pyramid level of k's observation, patch normal
//      n = (c_k - X) / ||c_k - X||, cos(alpha) = n . (c - X) / ||c - X||,
//      s = ||X - c|| / ||X - c_k||. Points without a track get p_f = 0;
//   3. a recognised point gives the match (X_map, x), X_map the *map's*
//      position of the point (the estimate; equal to truth when the map is
//      taken as truth) and x the truth projection plus N(0, sigma^2 I) pixel
//      noise;
//   4. outliers: round(n_in * r / (1 - r)) extra matches (so a share r of all
//      matches), each a uniformly chosen map point paired with a uniform
//      random pixel of the image;
//   5. pose estimation, cold start: OpenCV solvePnPRansac (SOLVEPNP_EPNP
//      minimal solver) on normalised image coordinates (pixels undistorted
//      with the camera model; K = I; the threshold is ransac_px / mean focal),
//      then Ceres motion-only BA (motion_only.h, Huber loss) on its inliers.
//      Motion prior (a tracker with the previous pose, PTAM-style): Ceres
//      refinement from the prior on all matches with a Cauchy loss of scale
//      prior_loss_px (gross outliers lose their influence), then (Huber) on
//      the matches within inlier_threshold_px; if fewer than N remain, the
//      tracker is lost and the cold start (RANSAC) relocalises;
//   6. inliers are recounted over all matches with inlier_threshold_px at the
//      final pose;
//   7. success iff inliers >= min_inliers, ||c_est - c|| < max_position_error
//      and the rotation angle between estimate and truth < max_rotation_error_deg.
// M repetitions with seeds derived from (seed, repetition) give the success
// rate. Every random draw comes from amloc::Rng; OpenCV's RANSAC seeds its own
// generator with a constant, so a trial is deterministic for its seed.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/criteria/motion_only.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"
#include "amloc/measures/recognition_model.h"

namespace amloc {

struct TrialOptions {
  // M, repetitions per pose (>= 1).
  int repetitions = 10;
  // Base seed; repetition m uses a seed derived from (seed, m).
  uint64_t seed = 1;
  // Gaussian pixel noise sigma (px) added to every true projection.
  double pixel_noise = 1.0;
  // Share r in [0, 1) of outlier matches among all matches.
  double outlier_share = 0.1;
  // N: inliers needed for success (>= 4).
  int min_inliers = 15;
  // Pose error thresholds: camera centre (map units, m for metric maps) and
  // rotation angle (degrees).
  double max_position_error = 0.05;
  double max_rotation_error_deg = 1.0;
  // Start from a motion prior (tracker) instead of a cold RANSAC start.
  bool use_motion_prior = false;
  // When a motion prior is used but none is given, the prior is the true pose
  // perturbed by these (seeded) amounts: centre N(0, s^2 I) (map units) and a
  // rotation of N(0, s^2 I) rad about a random world axis.
  double prior_translation_sigma = 0.02;
  double prior_rotation_sigma = 0.01;
  // Cauchy loss scale (px) of the first refinement from the motion prior.
  double prior_loss_px = 4.0;
  // RANSAC: reprojection threshold (px), iterations, confidence.
  double ransac_px = 4.0;
  int ransac_iterations = 200;
  double ransac_confidence = 0.999;
  // Inlier threshold (px) after refinement.
  double inlier_threshold_px = 3.0;
  // Visibility limits: depth > min_depth and, if > 0, <= max_depth.
  double min_depth = 1e-6;
  double max_depth = 0.0;
  // Ceres refinement.
  MotionOnlyRefineOptions refine;

  // Human-readable problems ("" if fine).
  std::string Check() const;
};

struct TrialOutcome {
  bool success = false;
  bool pnp_ok = false;       // a pose estimate was obtained (step 5)
  int visible_points = 0;    // step 1
  int recognised = 0;        // step 2
  int matches = 0;           // recognised + outliers
  int inliers = 0;           // step 6
  double position_error = std::numeric_limits<double>::infinity();
  double rotation_error_deg = std::numeric_limits<double>::infinity();
};

struct TrialSummary {
  int repetitions = 0;
  int successes = 0;
  double success_rate = 0.0;  // successes / repetitions
  int visible_points = 0;
  double mean_recognised = 0.0;
  double mean_inliers = 0.0;
  // Median pose errors over the repetitions where PnP returned a pose
  // (infinity if none did).
  double median_position_error = std::numeric_limits<double>::infinity();
  double median_rotation_error_deg = std::numeric_limits<double>::infinity();
};

// The scene a trial runs in: `truth` supplies the exact geometry (pixels),
// `map` the 3D points given to PnP (same point ids; points missing from the
// map are skipped). They may be the same map. Precomputes each point's source
// keyframe centre and level. Copies what it needs; the maps may go away.
class TrialScene {
 public:
  TrialScene(const Map& truth, const Map& map, RecognitionModel true_recognition,
             camera_t camera_id = kInvalidCameraId);

  // One trial with an explicit seed. `prior` is used only when
  // options.use_motion_prior (nullopt = perturbed truth, see TrialOptions).
  TrialOutcome RunTrial(const Rigid3d& true_world_from_cam,
                        const std::optional<Rigid3d>& prior, const TrialOptions& options,
                        uint64_t seed) const;
  // options.repetitions trials with seeds derived from (options.seed, m).
  TrialSummary RunTrials(const Rigid3d& true_world_from_cam,
                         const std::optional<Rigid3d>& prior,
                         const TrialOptions& options) const;

  // p_f of point index i (of points()) seen from camera centre `centre`.
  double RecognitionProbability(size_t i, const Eigen::Vector3d& centre) const;

  struct ScenePoint {
    point3D_t id = kInvalidPoint3DId;
    Eigen::Vector3d truth_xyz = Eigen::Vector3d::Zero();
    Eigen::Vector3d map_xyz = Eigen::Vector3d::Zero();
    bool has_source = false;
    Eigen::Vector3d source_centre = Eigen::Vector3d::Zero();
    int level = 0;
  };
  const std::vector<ScenePoint>& points() const { return points_; }
  const Camera& camera() const { return camera_; }
  const RecognitionModel& recognition() const { return recognition_; }

 private:
  std::vector<ScenePoint> points_;
  Camera camera_;
  RecognitionModel recognition_;
};

// A well-mixed 64-bit seed from a base seed and a key (SplitMix64 of both);
// used to give every (pose, repetition) its own stream.
uint64_t MixSeed(uint64_t seed, uint64_t key);

}  // namespace amloc
