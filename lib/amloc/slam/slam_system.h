// Keyframe-based monocular SLAM front end (PTAM's structure with ORB
// features, ORB-SLAM's matching and model selection).
//
// Per frame (ProcessFrame, the tracking thread):
//   1. ORB features on a pyramid, undistorted (features.h).
//   2. Before initialisation: match the frame against a reference frame and
//      try the two-view initialisation (two_view.h). The first keyframe's
//      camera frame becomes the world frame (x right, y down, z forward of
//      that camera; MapMetadata::up = -y). Scale: the median scene depth of
//      the first keyframe is 1, or, with `init_baseline_m` > 0, the distance
//      between the first two keyframes is that many metres (the paper's
//      initialisation; MapMetadata::metric_scale = true).
//   3. Tracking: a constant-velocity model predicts (or the caller's prior,
//      ProcessFrame)
//        cam_from_world_k = V * cam_from_world_{k-1},  V = T_{k-1} T_{k-2}^-1;
//      the points matched in the previous frame are searched by projection in
//      a window of `search_radius_px` * sigma_level (ORB descriptor distance
//      <= `match_max_distance`, Lowe ratio `match_ratio`), the pose is refined
//      (Ceres motion-only, Huber, bundle.h -> ba/motion_only.h), then every point of the local map
//      (points of the `local_keyframes` most recent keyframes) that projects
//      into the image is searched in a window of `local_radius_px` * sigma at
//      its predicted pyramid level
//        l = l_ref + round(log(d_ref / d) / log(scale_factor))
//      and the pose is refined again.
//   4. State from PTAM's found/attempted ratio (Klein & Murray, ISMAR 2007,
//      Sec. 6.3): q = found / attempted, with attempted the local-map points
//      that project into the image and found the inliers after refinement;
//      good if q >= good_ratio, poor if q >= lost_ratio, lost otherwise or if
//      found < min_tracked.
//   5. Keyframe insertion: at least `min_frames_between_keyframes` frames
//      since the last keyframe, and either fewer than `keyframe_tracked_ratio`
//      of the last keyframe's tracked points are still tracked (state good or
//      poor: forward motion, turns; ORB-SLAM's criterion), or, with state good,
//      the distance to the nearest keyframe exceeds `keyframe_distance_ratio`
//      times the median depth of the tracked points (PTAM's criterion) or
//      `max_frames_between_keyframes` frames have passed.
//   6. Lost: relocalise against the keyframes (descriptor matching against
//      each keyframe's mapped features, EPnP RANSAC, refinement, local-map
//      search), as PTAM's recovery does.
//
// Mapping (a background thread unless `mapping_thread` is false, then inline
// after the keyframe's frame, which makes runs bit-for-bit deterministic):
// for each new keyframe, unmapped features are matched against the
// `triangulation_neighbours` keyframes sharing most points (epipolar distance
// <= sqrt(3.84) sigma, descriptor distance, ratio), triangulated (DLT) and
// kept if in front of both, reprojected within sqrt(5.99) sigma and seen under
// >= `min_triangulation_angle_deg`; then a local BA (lib/amloc/ba through
// bundle.h's SolveBundle) over the `ba_window` most
// recent keyframes (older keyframes observing their points are fixed; the
// first keyframe is always fixed) removes observations with chi2 > 5.991;
// points with fewer than two observations, or found in fewer than
// `cull_min_found_ratio` of the frames where they were visible (after
// `cull_min_visible` such frames), are culled. The mapper copies what it needs
// under the map mutex, solves without it and writes back under it: tracking
// never waits for BA.
//
// Snapshots: every `snapshot_every` keyframes (after that keyframe's mapping)
// (keyframe ids count from 1, so when id % snapshot_every == 0)
// a copy of the map is written to `snapshot_dir`/kf_<id, 6 digits>.amap by a
// background SnapshotWriter (atomic).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>

#include "amloc/ba/bundle_adjustment.h"
#include "amloc/map/map.h"
#include "amloc/slam/bundle.h"
#include "amloc/slam/features.h"
#include "amloc/slam/snapshot_writer.h"
#include "amloc/slam/two_view.h"

namespace amloc::slam {

enum class TrackingState { kNotInitialized, kGood, kPoor, kLost };
std::string TrackingStateName(TrackingState state);

struct SlamOptions {
  OrbOptions orb;
  TwoViewOptions two_view;
  PoseRefineOptions pose;
  BundleOptions bundle;

  // --- Initialisation.
  // Known distance between the first two keyframes (m); 0 = arbitrary scale
  // (median depth of the first keyframe = 1).
  double init_baseline_m = 0.0;
  // Descriptor matching to the reference frame: window (px) around the
  // reference position, Hamming bound, Lowe ratio.
  double init_search_radius_px = 100.0;
  int init_match_max_distance = 50;
  double init_match_ratio = 0.9;
  // The reference frame is replaced by the current one when fewer than this
  // share of its features still match (the view has changed too much).
  double init_reference_min_share = 0.15;
  // Minimum number of map points after the initial BA.
  int init_min_points = 50;

  // --- Tracking.
  double search_radius_px = 15.0;  // previous-frame points, x sigma_level
  double local_radius_px = 5.0;    // local-map points, x sigma_level
  int match_max_distance = 64;     // Hamming bound for projection matches
  double match_ratio = 0.85;       // Lowe ratio for projection matches
  int local_keyframes = 10;        // keyframes whose points form the local map
  double good_ratio = 0.3;         // PTAM's quality thresholds
  double lost_ratio = 0.13;
  int min_tracked = 20;            // fewer inliers: lost

  // --- Keyframes.
  int min_frames_between_keyframes = 2;
  int max_frames_between_keyframes = 30;
  double keyframe_distance_ratio = 0.1;
  double keyframe_tracked_ratio = 0.8;

  // --- Mapping.
  int triangulation_neighbours = 4;
  double min_triangulation_angle_deg = 1.0;
  int triangulation_max_distance = 50;
  double triangulation_ratio = 0.8;
  int ba_window = 6;
  int cull_min_visible = 6;
  double cull_min_found_ratio = 0.25;
  // Run mapping (triangulation + local BA) on a background thread.
  bool mapping_thread = true;

  // --- Relocalisation.
  int reloc_max_keyframes = 10;   // keyframes tried (most recent and evenly spread)
  int reloc_min_matches = 20;     // descriptor matches to try PnP on a keyframe
  int reloc_min_inliers = 30;     // inliers after refinement to accept
  double reloc_ransac_px = 4.0;

  // --- Snapshots.
  int snapshot_every = 0;         // 0 = no snapshots
  std::string snapshot_dir;

  // Seed for every RANSAC.
  uint64_t seed = 1;
  // "" if fine, else what is wrong.
  std::string Check() const;
};

// A measurement of a frame's camera centre by a sensor other than the camera
// (ProcessFrame's `odometry`; in the flight loop the drone's navdata:
// a velocity integrated over time and a barometric height), in the SLAM's
// frame and units. A keyframe keeps its frame's; the local BA turns them
// into centre priors (BundleProblem::centre_priors):
//  - between consecutive keyframes a < b of one `segment` (both in the BA
//    window, or a the keyframe just before it), the displacement along the
//    two orthonormal rows of `axes`:
//      axes (c_b - c_a) = axes (centre_b - centre_a),
//    each row with variance cumulative_variance_b - cumulative_variance_a +
//    noise_variance_a + noise_variance_b (a random walk's increment, plus
//    each end's own noise); a new segment starts where the odometry had a
//    gap;
//  - with has_height, on every free keyframe of the window the height along
//    the unit vector `up`: up . c = height, sigma height_sigma.
// Invalid values (not finite, axes not orthonormal, sigmas <= 0) throw
// InputError in ProcessFrame.
struct FrameOdometry {
  int64_t segment = 0;
  bool has_displacement = true;  // false: the height alone (centre, axes unused)
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 2, 3> axes = Eigen::Matrix<double, 2, 3>::Identity();
  double cumulative_variance = 0.0;
  double noise_variance = 0.0;
  bool has_height = false;
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  double height = 0.0;
  double height_sigma = 1.0;
  // "" if fine, else what is wrong.
  std::string Check() const;
};

// FrameOdometry's centre priors (ba/bundle_adjustment.h, CentrePrior) on a
// chain of keyframes in ascending id order (nullptr: a keyframe without
// odometry): a displacement prior between each consecutive pair with
// odometry of one segment and a positive variance, and a height prior on
// every keyframe with a height. BundleAdjust leaves out those on constant
// keyframes only.
std::vector<CentrePrior> OdometryCentrePriors(
    const std::vector<std::pair<keyframe_t, const FrameOdometry*>>& chain);

// What happened to one frame (the per-frame log).
struct FrameLog {
  int64_t index = 0;
  timestamp_t timestamp_ns = 0;
  std::string name;
  TrackingState state = TrackingState::kNotInitialized;
  bool has_pose = false;  // good or poor (or the initialising frame)
  Rigid3d cam_from_world;
  int num_features = 0;
  int attempted = 0;      // local-map points projected into the image
  int tracked = 0;        // inlier matches after refinement
  bool keyframe = false;
  bool initialised_here = false;
  bool relocalised = false;
  // The tracked pose's covariance from the image alone (slam/bundle.h,
  // PoseRefineResult::covariance: tangent [dtheta world axes (rad), camera
  // centre (map units)]), from the last refinement; has_covariance false
  // when it was singular or the frame has no tracked pose.
  bool has_covariance = false;
  Eigen::Matrix<double, 6, 6> pose_covariance = Eigen::Matrix<double, 6, 6>::Zero();
  double variance_factor = 1.0;
  std::string note;       // e.g. the initialisation failure
  double ms_features = 0, ms_track = 0, ms_mapping_inline = 0, ms_total = 0;  // wall clock
  // CPU time of the calling thread for features + tracking (ms): the cost on
  // one core, independent of what else the machine runs.
  double cpu_ms_tracking = 0;
};

struct SlamSummary {
  bool initialised = false;
  // "tracking" once initialised, else "not initialised: <reason>".
  std::string status;
  int64_t frames = 0;
  int64_t frames_good = 0, frames_poor = 0, frames_lost = 0, frames_not_initialised = 0;
  int64_t init_frame = -1, init_reference_frame = -1;
  double init_median_parallax_deg = 0;
  bool init_homography = false;
  int64_t relocalisations = 0;
  int64_t keyframes = 0, points = 0, observations = 0;
  int64_t points_triangulated = 0;  // by the mapper (after initialisation)
  int64_t points_culled = 0;
  int64_t ba_runs = 0;
  // Centre priors from FrameOdometry summed over the local BA runs.
  int64_t ba_centre_priors = 0;
  double ba_ms_mean = 0;
  // CPU time of the thread running the local BA (ms, mean per run; with
  // bundle.num_threads = 1 the whole solve's cost on one core).
  double ba_cpu_ms_mean = 0;
  int64_t snapshots_written = 0;
  bool metric_scale = false;
};

class SlamSystem {
 public:
  SlamSystem(const Camera& camera, const SlamOptions& options);
  // Stops the mapping thread (finishing queued keyframes) and flushes
  // snapshots.
  ~SlamSystem();
  SlamSystem(const SlamSystem&) = delete;
  SlamSystem& operator=(const SlamSystem&) = delete;

  // Processes one 8-bit grey frame of the camera's size. Frames must come in
  // increasing timestamp order. `prior` (optional; the caller's IMU-propagated
  // pose): while tracking (in the SLAM's frame and scale) it replaces the
  // constant-velocity prediction and enters both pose refinements as a soft
  // pose prior (ba/motion_only.h). Before initialisation (its cam_from_world
  // only, in any fixed frame of the caller's) the relative motion between
  // the reference frame's prior and this one's is the two-view motion prior
  // (TwoViewOptions::motion_prior). Not used in relocalisation.
  // `odometry` (optional): the frame's FrameOdometry, kept if the frame
  // becomes a keyframe.
  FrameLog ProcessFrame(const cv::Mat& gray, timestamp_t timestamp_ns, int64_t index,
                        const std::string& name,
                        const std::optional<MotionOnlyPosePrior>& prior = std::nullopt,
                        const std::optional<FrameOdometry>& odometry = std::nullopt);
  // Tracking is taken as lost: the next frame relocalises (the caller knows
  // the pose is wrong, e.g. an IMU disagreeing). No-op before initialisation.
  void ForceLost();
  // Waits for the mapper and the snapshot writer to finish.
  void Finish();

  // A consistent copy of the current map.
  Map MapCopy() const;
  SlamSummary Summary() const;
  TrackingState state() const { return state_; }
  std::vector<std::string> SnapshotsWritten() const;

 private:
  struct KeyframeData {
    std::shared_ptr<const FrameFeatures> features;
    std::optional<FrameOdometry> odometry;
  };
  struct PointData {
    cv::Mat descriptor;  // 1 x 32
    double ref_distance = 1.0;
    int ref_level = 0;
    int visible = 0, found = 0;
  };

  // Tracking-thread steps (called with mutex_ held).
  // `prior`: the frame's cam_from_world in the caller's frame (ProcessFrame's
  // prior), for the two-view motion prior against the reference's.
  void TryInitialise(const std::shared_ptr<const FrameFeatures>& frame, FrameLog* log,
                     const Rigid3d* prior);
  bool Track(const FrameFeatures& frame, FrameLog* log, const MotionOnlyPosePrior* prior);
  bool Relocalise(const FrameFeatures& frame, FrameLog* log);
  // Projection search of local-map points; returns attempted count.
  // The local map: keyframes observing most of the matched points, topped up
  // with the most recent ones, `local_keyframes` in all.
  std::vector<keyframe_t> LocalKeyframes(const std::vector<point3D_t>& matches) const;
  int SearchLocalMap(const FrameFeatures& frame, const Rigid3d& cam_from_world,
                     std::vector<point3D_t>* matches, std::vector<point3D_t>* visible) const;
  // Shared end of Track and Relocalise: local-map search, refinement, state.
  bool FinishTracking(const FrameFeatures& frame, Rigid3d pose, std::vector<point3D_t> matches,
                      FrameLog* log, const MotionOnlyPosePrior* prior = nullptr);
  int SearchLastFrame(const FrameFeatures& frame, const Rigid3d& predicted, double radius,
                      std::vector<point3D_t>* matches) const;
  // Refines the pose against `matches`, dropping outliers; returns inliers.
  // `log` (optional): receives the image-only covariance of the result.
  int RefineAgainst(const FrameFeatures& frame, Rigid3d* cam_from_world,
                    std::vector<point3D_t>* matches, const MotionOnlyPosePrior* prior = nullptr,
                    FrameLog* log = nullptr) const;
  bool NeedKeyframe(const Rigid3d& cam_from_world, int tracked) const;
  size_t MapperQueueSize();
  keyframe_t InsertKeyframe(const std::shared_ptr<const FrameFeatures>& frame,
                            const Rigid3d& cam_from_world, const std::vector<point3D_t>& matches,
                            timestamp_t t, const std::string& name);
  point3D_t CreatePoint(const Eigen::Vector3d& xyz, keyframe_t kf_a, int feat_a, keyframe_t kf_b,
                        int feat_b);

  // Mapping steps (take mutex_ themselves).
  void MapKeyframe(keyframe_t id);
  int TriangulateNewPoints(keyframe_t id);
  void LocalBundle(keyframe_t id);
  void MaybeSnapshot(keyframe_t id);
  void MappingLoop();

  Camera camera_;
  SlamOptions options_;
  double focal_ = 1.0;

  mutable std::mutex mutex_;  // guards map_, keyframe_data_, point_data_, counters
  Map map_;
  std::map<keyframe_t, KeyframeData> keyframe_data_;
  std::unordered_map<point3D_t, PointData> point_data_;

  // Tracking state (tracking thread only).
  TrackingState state_ = TrackingState::kNotInitialized;
  std::shared_ptr<const FrameFeatures> reference_;
  std::optional<Rigid3d> reference_prior_;
  int64_t reference_index_ = -1;
  timestamp_t reference_t_ = 0;
  std::string reference_name_;
  std::shared_ptr<const FrameFeatures> last_frame_;
  std::optional<FrameOdometry> frame_odometry_;  // of the frame being processed
  std::vector<point3D_t> last_matches_;
  Rigid3d last_pose_;
  std::optional<Rigid3d> velocity_;
  keyframe_t last_keyframe_ = kInvalidKeyframeId;
  int last_keyframe_tracked_ = 0;
  int frames_since_keyframe_ = 0;
  double last_median_depth_ = 1.0;
  std::map<std::string, int64_t> init_failures_;
  std::string last_init_failure_;

  SlamSummary summary_;
  double ba_ms_total_ = 0;
  double ba_cpu_ms_total_ = 0;

  // Mapping thread (its queue has its own mutex so that enqueuing never
  // waits for the map).
  std::mutex queue_mutex_;
  std::thread mapper_;
  std::condition_variable mapper_cv_, mapper_idle_cv_;
  std::deque<keyframe_t> mapper_queue_;
  bool mapper_busy_ = false;
  bool mapper_stop_ = false;

  std::unique_ptr<SnapshotWriter> snapshots_;
};

}  // namespace amloc::slam
