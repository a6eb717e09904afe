// A keyframe SLAM on feature-level frames (the simulator's fast mode): the
// features carry their world landmark's id, so data association is given and
// everything else is a keyframe SLAM of PTAM's structure:
//
//   Initialisation (the paper's start-up): the first keyframe at the known
//     start pose (the world frame of the flight is the take-off frame), the
//     second after the known sideways manoeuvre at the pose dead-reckoned
//     from the IMU. The landmarks seen in both are triangulated (DLT,
//     geometry/triangulation.h; kept when in front of both, under at least
//     `init_min_angle_deg` and reprojecting within `max_reprojection_px`),
//     then a bundle adjustment of the points only (lib/amloc/ba; both poses
//     held: the known start and the IMU's second pose are better than what
//     two views of a roughly fronto-parallel scene tell, where the second
//     view's yaw and the common depth trade off). At least
//     `init_min_points` points must survive. Later local BAs hold the two
//     initial keyframes (gauge kFixTwoKeyframes: the same trade-off would
//     otherwise bend the map; with kFirstAndBaseline the second keyframe
//     sank 5 cm and the lab's wall points came 0.4 m short).
//   Tracking, per frame: the prior pose (the caller's IMU-propagated
//     estimate, else the last pose) is refined against the frame's features
//     whose landmark is a map point (slam::RefinePose: Ceres motion-only,
//     Huber, outlier rounds, the SLAM front end's own refinement). A prior
//     from the caller also enters the refinement as a soft pose prior
//     (`motion_prior`, sigmas prior_sigma_*; not while lost): a distant,
//     roughly planar view trades yaw for sideways translation, and without
//     the IMU's word the tracker drifted along that direction (session 6:
//     with 80 ms video latency a flight's estimate stayed put while the
//     vehicle flew 2 m, its keyframes and new points following the error). PTAM's
//     found / attempted ratio gives the state: attempted = the map points
//     that project into the image at the refined pose (in front, inside the
//     image; the SLAM knows no occlusion), found = the inliers; good if
//     ratio >= good_ratio, poor if >= lost_ratio, lost otherwise or if
//     found < min_tracked.
//   Keyframes: at least `min_frames_between_keyframes` frames after the last
//     one, the state good or poor, and either found < keyframe_tracked_ratio
//     x the found count of the last keyframe, or (state good) the centre is
//     more than `keyframe_distance_m` from every keyframe or the view axis
//     more than `keyframe_angle_deg` from every keyframe's, or
//     `max_frames_between_keyframes` frames have passed and the pose is a
//     quarter of those distances away (no keyframes while hovering).
//     A keyframe stores every feature of its frame (unmapped ones feed the
//     point generation likelihood). New points: every landmark of the new
//     keyframe that is not yet a map point and was seen by an earlier
//     keyframe is triangulated from the pair (earlier keyframe, new one) with
//     the widest angle, kept under the same checks as at initialisation
//     (angle >= min_triangulation_angle_deg); its other keyframe sightings
//     that reproject within max_reprojection_px join its track.
//     Then a local BA (lib/amloc/ba: BundleAdjustmentConfig::LocalWindow of
//     `ba_window` keyframes, Huber loss, outlier removal at
//     `ba_outlier_px`, the two initial keyframes held) refines the window.
//   Relocalisation (lost): first the prior, then EPnP RANSAC (OpenCV,
//     seeded) on the frame's mapped features, each refined as in tracking and
//     accepted when the state would be good or poor and found >=
//     reloc_min_inliers and, with reloc_max_rotation_deg, when its rotation
//     is within that of the prior's.
// The map (amloc::Map) is in the flight's world frame (z up, metres,
// metric_scale = true); point ids are the landmark ids.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "amloc/geometry/camera.h"
#include "amloc/map/map.h"
#include "amloc/online/drone_link.h"
#include "amloc/online/navdata_odometry.h"
#include "amloc/slam/bundle.h"
#include "amloc/slam/slam_system.h"

namespace amloc::online {

struct FeatureSlamOptions {
  slam::PoseRefineOptions pose;
  // Pixel standard deviation assumed for every feature (px).
  double sigma_px = 1.0;
  // Soft prior on the tracked pose from the caller's prior (see above).
  bool motion_prior = true;
  double prior_sigma_tilt_deg = 0.5;
  double prior_sigma_yaw_deg = 0.5;
  double prior_sigma_position_m = 0.05;
  // PTAM's thresholds on found / attempted, and the least inliers.
  double good_ratio = 0.3;
  double lost_ratio = 0.13;
  int min_tracked = 10;
  // Initialisation.
  int init_min_points = 15;
  double init_min_angle_deg = 1.0;
  // Keyframes.
  int min_frames_between_keyframes = 3;
  int max_frames_between_keyframes = 40;
  double keyframe_tracked_ratio = 0.75;
  // PTAM's rule (session 21, off by default): a keyframe only while the
  // state is good. Without it a fall of the found count below
  // keyframe_tracked_ratio makes one in the poor state too, where a wrong
  // pose with few inliers (lab_rich seed 3 of session 20) then grows the map
  // from that pose.
  bool keyframes_when_good_only = false;
  double keyframe_distance_m = 0.4;
  double keyframe_angle_deg = 15.0;
  // Triangulation of new points.
  double min_triangulation_angle_deg = 2.0;
  double max_reprojection_px = 3.0;
  // Local BA.
  int ba_window = 5;
  int ba_max_iterations = 10;
  double ba_huber_px = 2.0;
  double ba_outlier_px = 4.0;
  // Relocalisation.
  int reloc_min_matches = 12;
  int reloc_min_inliers = 10;
  double reloc_ransac_px = 3.0;
  // Attitude gate of a relocalisation (session 24; 0: off, the default):
  // while lost, a pose (the prior's refinement or RANSAC's) whose rotation
  // is more than this many degrees from the prior's is not taken. The prior
  // is the flight loop's dead reckoning: the body level (tilt known from
  // gravity) and the gyro's yaw since the last fix, which the simulator's
  // gyro keeps within a degree over a 30 s loss, while its position can be
  // 1 m off. A view of few points, or of a nearly flat set, can have a
  // second pose that fits nearly as well (the PnP ambiguity): world 217 of session
  // 23 relocalised 1 m from the true pose with 20 of 20 matches inliers,
  // tilted 3.2 degrees and turned 9.8 from the gyro's yaw, then flew an
  // avoidance on that pose into an obstacle. The 42 other poses refined
  // while lost in that flight were within 1.2 degrees of the prior.
  // The gate yields when its refusals on reloc_gate_frames consecutive
  // frames differ from the prior alike (the pose's rotation times the
  // prior's inverse within 1 degree, its centre minus the prior's within
  // 0.1 m, both in the world frame, so that a vehicle turning or flying on a
  // consistently wrong prior builds the run too): the prior can be the wrong one. In
  // random world 100 the map's part tracked before the loss had drifted 10
  // degrees in yaw; the relocalisation on another part was the true pose,
  // 10 degrees from the prior, and a gate without this way out refused it
  // on 96 frames while the flight's losses went from 5 to 78.
  double reloc_max_rotation_deg = 0.0;
  int reloc_gate_frames = 5;
  uint64_t seed = 1;

  std::string Check() const;
};

struct FeatureTrackResult {
  slam::TrackingState state = slam::TrackingState::kNotInitialized;
  bool has_pose = false;
  Rigid3d world_from_cam;
  int attempted = 0;
  int found = 0;
  double ratio = 0.0;
  bool keyframe = false;
  bool relocalised = false;
  int points_added = 0;
  // The camera centre's covariance from the image alone (world frame, m^2;
  // slam::PoseRefineResult::covariance marginalised to the centre; both back
  // ends fill it; FlightOptions::fix_sigma_from_tracker).
  bool has_covariance = false;
  Eigen::Matrix3d position_covariance = Eigen::Matrix3d::Zero();
};

struct FeatureSlamStats {
  int64_t frames = 0, good = 0, poor = 0, lost = 0;
  int64_t keyframes = 0, points_triangulated = 0, ba_runs = 0, ba_failures = 0;
  int64_t ba_centre_priors = 0;  // summed over the local BAs
  int64_t relocalisations = 0, losses = 0;
  // Poses not taken while lost because their rotation was too far from the
  // prior's (FeatureSlamOptions::reloc_max_rotation_deg).
  int64_t reloc_rotation_rejected = 0;
  // Poses the gate took after reloc_gate_frames refusals.
  int64_t reloc_rotation_overridden = 0;
  double ba_ms_total = 0.0;
};

class FeatureSlam {
 public:
  FeatureSlam(const Camera& camera, const FeatureSlamOptions& options);

  // The first keyframe: this frame, at the known start pose.
  void SetFirstKeyframe(const LinkFrame& frame, const Rigid3d& world_from_cam);
  bool HasFirstKeyframe() const { return !map_.keyframes().empty(); }
  // The second keyframe at the dead-reckoned pose; true when the map is
  // initialised, else *why says what failed and the first keyframe stays.
  bool TryInitialise(const LinkFrame& frame, const Rigid3d& world_from_cam_prior,
                     std::string* why);
  bool initialised() const { return initialised_; }

  // One frame after initialisation. `odometry` (nullptr: none): the frame's
  // navdata odometry (camera centre), kept if the frame becomes a keyframe;
  // the local BA adds its centre priors (slam::OdometryCentrePriors on the
  // window and the keyframe before it).
  FeatureTrackResult Track(const LinkFrame& frame, const std::optional<Rigid3d>& prior,
                           const WorldOdometry* odometry = nullptr);

  const Map& map() const { return map_; }
  // Scales the map about `centre` by s > 0 (Localizer::Rescale): keyframe
  // centres, points and the last tracked pose; the local BAs that follow
  // hold the two initial keyframes where the scaling put them, so the new
  // scale stays.
  void Rescale(double s, const Eigen::Vector3d& centre);
  // Incremented whenever the map changes (keyframe, BA).
  uint64_t map_version() const { return map_version_; }
  const FeatureSlamStats& stats() const { return stats_; }
  slam::TrackingState state() const { return state_; }
  // Tracking is taken as lost: the next Track relocalises. No-op before
  // initialisation.
  void ForceLost() {
    if (initialised_) state_ = slam::TrackingState::kLost;
  }

 private:
  keyframe_t AddKeyframe(const LinkFrame& frame, const Rigid3d& cam_from_world,
                         const std::vector<char>& inlier_mapped);
  int TriangulateNew(keyframe_t id);
  void LocalBundle();
  // Refines `cam_from_world` against the frame's mapped features; returns
  // found (inliers), sets attempted and per-feature inlier flags.
  // *position_covariance (optional): the centre's image-only covariance
  // (slam::PoseRefineResult), nullopt if singular.
  int Refine(const LinkFrame& frame, Rigid3d* cam_from_world, int* attempted,
             std::vector<char>* inlier,
             const std::optional<Rigid3d>& prior_cam_from_world = std::nullopt,
             std::optional<Eigen::Matrix3d>* position_covariance = nullptr) const;
  int Attempted(const Rigid3d& cam_from_world) const;
  slam::TrackingState Classify(int found, int attempted) const;
  bool NeedKeyframe(const Rigid3d& cam_from_world, int found) const;
  std::optional<Eigen::Vector3d> TriangulatePair(const TrackElement& a, const TrackElement& b,
                                                 double min_angle_deg) const;
  bool Reprojects(const Eigen::Vector3d& xyz, const TrackElement& e) const;

  Camera camera_;
  FeatureSlamOptions options_;
  double focal_;
  Map map_;
  bool initialised_ = false;
  uint64_t map_version_ = 0;
  // Landmark id of every keyframe feature, and every keyframe sighting of a
  // landmark (mapped or not).
  std::map<keyframe_t, std::vector<point3D_t>> keyframe_landmarks_;
  std::unordered_map<point3D_t, std::vector<TrackElement>> sightings_;
  slam::TrackingState state_ = slam::TrackingState::kNotInitialized;
  Rigid3d last_pose_;  // cam_from_world
  // Keyframes' odometry in slam::FrameOdometry's terms (world frame); a
  // Rescale starts new segments (the map's units changed, the odometry's not).
  std::map<keyframe_t, slam::FrameOdometry> keyframe_odometry_;
  int64_t rescales_ = 0;
  // The attitude gate's run of refusals of one difference from the prior
  // (reloc_gate_frames): world_from_cam rotation times the prior's inverse,
  // and centre minus the prior's.
  struct GateOffset {
    Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  };
  int gate_streak_ = 0;
  GateOffset gate_offset_;
  int frames_since_keyframe_ = 0;
  int last_keyframe_found_ = 0;
  FeatureSlamStats stats_;
};

}  // namespace amloc::online
