// Localization in the flight loop behind one interface, two back ends:
//   features  FeatureSlam (feature_slam.h) on the simulator's feature-level
//             frames (fast; the default for batches);
//   orb       the SLAM front end (slam::SlamSystem, ORB features, mapping
//             inline so that a seed reproduces a flight) on rendered images,
//             the paper's setting (slower).
// Both work in the flight's world frame (z up, metres): the first keyframe
// is at the known start pose and the initialisation manoeuvre's baseline,
// dead-reckoned (from the IMU, or from the link's own odometry where it has
// one, e.g. the autopilot's LOCAL_POSITION_NED over MAVLink), gives the
// metric scale. The ORB front end
// initialises two-view (arbitrary scale, its own frame = the reference
// camera's) between the manoeuvre's first frame, which stays its reference,
// and a frame at least init_min_baseline_m from it (session 17: it used to
// replace the reference when the view had moved on and initialise on
// whatever pair of frames matched, 0.1 m apart); its map and poses are mapped into the flight's world
// by the similarity world_from_slam fixed at initialisation: rotation and
// centre of the reference frame's dead-reckoned camera pose, scale = the
// dead-reckoned distance between the two initialisation frames over the
// SLAM's (so the ORB map is as metric as the dead-reckoned baseline; its later scale
// drift is the front end's, docs/slam.md).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "amloc/map/map.h"
#include "amloc/online/drone_link.h"
#include "amloc/online/feature_slam.h"
#include "amloc/online/navdata_odometry.h"
#include "amloc/slam/slam_system.h"

namespace amloc::online {

struct LocalizerStats {
  int64_t frames = 0, good = 0, poor = 0, lost = 0;
  int64_t keyframes = 0, points = 0;
  int64_t relocalisations = 0, losses = 0;
  int64_t reloc_rotation_rejected = 0;  // --slam features: FeatureSlamStats
  int64_t reloc_rotation_overridden = 0;
  int64_t ba_runs = 0;
  int64_t ba_centre_priors = 0;  // odometry centre priors summed over the local BAs
  double ms_total = 0.0;  // wall time spent in the back end
};

class Localizer {
 public:
  virtual ~Localizer() = default;
  virtual std::string Name() const = 0;
  // A frame of the initialisation manoeuvre with the camera pose
  // dead-reckoned from the known start (`first`: the first frame, at the
  // start itself). True once initialised; *note says what is still missing.
  virtual bool Initialise(const LinkFrame& frame, const Rigid3d& world_from_cam_prior, bool first,
                          std::string* note) = 0;
  virtual bool initialised() const = 0;
  // A frame after initialisation; `prior` = the IMU-propagated estimate;
  // `odometry` (nullptr: none) = the frame's navdata odometry, kept with a
  // keyframe for the local BA.
  virtual FeatureTrackResult Track(const LinkFrame& frame, const std::optional<Rigid3d>& prior,
                                   const WorldOdometry* odometry) = 0;
  // Changes whenever the map changes.
  virtual uint64_t map_version() const = 0;
  // The map in the flight's world frame.
  virtual Map MapSnapshot() const = 0;
  virtual LocalizerStats Stats() const = 0;
  // Scales the map about `centre` (world frame) by s > 0: every keyframe
  // centre and point X becomes centre + s (X - centre), rotations stay, and
  // the poses tracked from then on follow (a metric scale correction,
  // FlightOptions::scale_estimation). Changes map_version().
  virtual void Rescale(double s, const Eigen::Vector3d& centre) = 0;
  // The current pose is wrong (FlightOptions::imu_consistency_window_s):
  // tracking is taken as lost, the next frame relocalises.
  virtual void Invalidate() = 0;
};

struct LocalizerOptions {
  std::string kind = "features";  // "features" | "orb"
  FeatureSlamOptions features;
  slam::SlamOptions orb;
  // Least dead-reckoned baseline (m) before the second keyframe is tried
  // (both back ends).
  double init_min_baseline_m = 0.4;
  // orb: the initialisation's descriptor window around a feature's place in
  // the first keyframe (px; replaces SlamOptions::init_search_radius_px).
  // The manoeuvre moves the image by f b / Z: 0.4-1.2 m at 3 m is 75-225 px
  // at the simulator's f = 560 px.
  double orb_init_search_radius_px = 250.0;
};

// Throws InputError on an unknown kind.
std::unique_ptr<Localizer> MakeLocalizer(const Camera& camera, const LocalizerOptions& options);

}  // namespace amloc::online
