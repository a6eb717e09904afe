// The drone as the online flight loop sees it: a link that carries commands
// out and camera frames, inertial samples and vehicle state in. The simulator
// implements it in process (SimDroneLink, the default); real links (Tello SDK
// over UDP, MAVLink v2 for PX4 / ArduPilot) implement it over the network.
//
// Frames and units (the same on every link):
//   * world: z up, metres, radians; for the simulator the world's own frame,
//     for a real drone the frame of its take-off point (x forward at take-off,
//     z up), as far as the link knows it (odometry, LOCAL_POSITION_NED turned
//     to ENU). The flight loop never trusts it for localisation: it flies on
//     the SLAM estimate, and uses link state only for safety and logging;
//     between visual fixes it may dead-reckon on the link's odometry
//     (HasOdometry), of which it takes only the relative motion.
//   * body: x forward, y left, z up (FLU), level.
//   * velocity commands are in the body frame (vx forward, vy left, vz up,
//     m/s; yaw_rate counter-clockwise seen from above, rad/s), as the Tello's
//     `rc` and MAVLink's MAV_FRAME_BODY_OFFSET_NED (with the signs turned)
//     take them. A link clamps them to its vehicle's limits and says so in
//     LinkState::status.
//   * time: seconds on the link's clock, starting near 0 at Connect(). The
//     simulator's clock is simulated time and advances only in Advance();
//     a real link's clock is the wall clock and Advance() waits.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "amloc/core/types.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"

namespace amloc::online {

// A keypoint delivered by a feature-level link (the simulator's fast mode):
// the id is the world landmark's, so data association is given.
struct LinkFeature {
  point3D_t landmark_id = 0;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // pixel (geometry/camera.h convention)
  uint8_t level = 0;                             // pyramid level
};

struct LinkFrame {
  uint64_t index = 0;          // capture counter of the link (gaps: lost frames)
  double capture_time = 0.0;   // s, link clock
  double arrival_time = 0.0;   // s, link clock
  cv::Mat gray;                // CV_8UC1, empty on feature-only links
  std::vector<LinkFeature> features;  // feature-level links only
  // Ground truth, simulator only (for logs and evaluation, never for control).
  bool has_truth = false;
  Rigid3d true_cam_from_world;
};

struct LinkImu {
  double time = 0.0;  // s, end of the interval the sample covers
  double dt = 0.0;    // s
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();  // specific force, body FLU (m/s^2)
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   // rad/s, body FLU
};

// The link's own odometry: the vehicle's estimator (e.g. an autopilot's EKF
// fusing IMU, GPS / optical flow, barometer), as a body pose in the link's
// world frame (above) at `time` on the link's clock. Only relative motion is
// used by the flight loop (link_odometry.h): the link's world frame need not
// coincide with the flight's.
struct LinkOdometry {
  double time = 0.0;                                   // s, link clock
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // m, link world (z up)
  double yaw = 0.0;                                    // rad, CCW from above
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // m/s, link world
  double yaw_rate = 0.0;                               // rad/s, CCW from above
};

// The vehicle's own navigation data beside the IMU (session 18): a
// horizontal velocity in the body frame (a downward optical flow: the
// AR.Drone 2.0's navdata vx, vy; the Tello's vgx, vgy) and a height above the
// start (a barometer's relative altitude). Either may be missing.
struct LinkNavdata {
  double time = 0.0;  // s, link clock
  bool has_velocity = false;
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  // body x forward, y left (m/s)
  bool has_altitude = false;
  double altitude = 0.0;  // m above the start
};

struct LinkState {
  double time = 0.0;
  bool connected = false;   // replies / state packets arrive
  bool flying = false;      // airborne (after Takeoff, before Land completes)
  bool armed = false;
  double battery = -1.0;    // fraction in [0, 1], -1 unknown
  // The link's own odometry (world frame above), if it has any.
  bool has_position = false;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  // Simulator only: ground truth and collision count.
  bool has_truth = false;
  Eigen::Vector3d true_position = Eigen::Vector3d::Zero();
  double true_yaw = 0.0;
  uint64_t collisions = 0;
  std::string status;       // last human-readable status / warning of the link
};

struct VelocityCommand {
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // body FLU, m/s
  double yaw_rate = 0.0;                                // rad/s, CCW from above
};

// Clamps a command to the given limits: horizontal speed (norm of vx, vy),
// vertical speed |vz| and |yaw_rate|; non-finite components become 0. Sets
// *clamped (if given) when anything changed.
VelocityCommand ClampVelocity(const VelocityCommand& command, double max_speed,
                              double max_vertical_speed, double max_yaw_rate,
                              bool* clamped = nullptr);

class DroneLink {
 public:
  virtual ~DroneLink() = default;

  // "sim", "tello", "mavlink", ... and a one-line description for logs.
  virtual std::string Name() const = 0;
  virtual std::string Describe() const { return Name(); }
  // True for in-process simulated links (time advances only in Advance()).
  virtual bool Simulated() const { return false; }
  // The forward camera's intrinsics.
  virtual Camera camera() const = 0;

  // Opens the link; false with *error set (one line) if the drone does not
  // answer. Must be called first.
  virtual bool Connect(std::string* error) = 0;
  // Take-off / landing; false with *error if refused or not acknowledged.
  // With dry_run (set before Connect), a real link talks to the drone but
  // never arms, takes off or moves; commands are logged and acknowledged.
  virtual bool Takeoff(std::string* error) = 0;
  virtual bool Land(std::string* error) = 0;
  // Stops the motors at once (the vehicle falls); always attempted.
  virtual void EmergencyStop() = 0;
  virtual void set_dry_run(bool dry_run) { dry_run_ = dry_run; }
  bool dry_run() const { return dry_run_; }

  // Sends a body-frame velocity command; false if it could not be sent or
  // was lost (the vehicle keeps its previous command, or hovers after the
  // link's own timeout).
  virtual bool SendVelocity(const VelocityCommand& command) = 0;
  // Optional: the SLAM pose of the body in the link's world frame, for
  // autopilots that fuse external vision (MAVLink VISION_POSITION_ESTIMATE).
  virtual void SendVisionPose(double /*time*/, const Rigid3d& /*world_from_body*/) {}

  // Advances the link's clock by dt seconds: the simulator steps its world,
  // a real link services its sockets until dt of wall time has passed.
  virtual void Advance(double dt) = 0;
  virtual double Now() const = 0;

  // What arrived since the last call.
  virtual std::vector<LinkFrame> PollFrames() = 0;
  virtual std::vector<LinkImu> PollImu() = 0;
  // Capability: the link streams its vehicle's own odometry (PollOdometry);
  // the flight loop may dead-reckon on it instead of the IMU (FlightOptions::
  // dead_reckoning). Default: none.
  virtual bool HasOdometry() const { return false; }
  virtual std::vector<LinkOdometry> PollOdometry() { return {}; }
  // Navdata samples that arrived since the last poll (none by default).
  virtual std::vector<LinkNavdata> PollNavdata() { return {}; }
  virtual LinkState State() const = 0;

 protected:
  bool dry_run_ = false;
};

}  // namespace amloc::online
