// The simulated drone in one object: world, vehicle, IMU, camera (rendered
// images and/or feature-level frames) and the link's faults, on one clock.
// The online flight loop drives it through its DroneLink interface: send
// setpoints, advance time, poll the frames and IMU samples that arrived.
//
// Timing (all in simulated seconds from 0):
//   * the vehicle and the IMU step at VehicleOptions::dt;
//   * a frame is captured every 1 / frame_rate s at the vehicle's pose at
//     that instant (ground truth recorded with it) and arrives at
//     capture + FaultSchedule::FrameLatency(index);
//   * a frame is lost if FrameDropped(index), or if the link is down at its
//     capture or its arrival; an occluded frame (OcclusionAt(capture)) arrives
//     as a uniform grey image and no features;
//   * IMU samples arrive at once, except while the link is down (lost); so
//     do the navdata samples (navdata.h), every 1 / navdata.rate_hz s;
//   * setpoints sent while the link is down are lost (SetSetpoint returns
//     false); the vehicle keeps its last setpoint;
//   * wind gusts of the fault schedule add to the vehicle's wind;
//   * collisions: after each step the vehicle sphere (VehicleOptions::radius)
//     is checked against the world; entering contact counts one collision.
// Motion blur (RenderOptions::motion_blur_samples > 1) integrates the camera
// over the exposure_s before the capture instant.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <vector>

#include "amloc/geometry/camera.h"
#include "amloc/sim/faults.h"
#include "amloc/sim/features.h"
#include "amloc/sim/navdata.h"
#include "amloc/sim/render.h"
#include "amloc/sim/vehicle.h"
#include "amloc/sim/world.h"

namespace amloc::sim {

struct SimDroneOptions {
  VehicleOptions vehicle;
  ImuOptions imu;
  NavdataOptions navdata;
  FaultOptions faults;
  RenderOptions render;
  FeatureOptions features;
  // The forward camera (pinhole).
  Camera camera = ArDroneFrontCamera();
  // Frames per second (> 0); the AR.Drone streams 10.
  double frame_rate = kArDroneFrameRate;
  // Exposure (s, >= 0) for motion blur.
  double exposure_s = 0.03;
  // Whether frames carry a rendered image (and depth), and/or feature-level
  // observations. At least one must be on.
  bool render_images = true;
  bool render_depth = false;
  bool feature_frames = false;

  void Check() const;
};

struct SimFrame {
  uint64_t index = 0;         // capture counter (0, 1, ...), including lost frames
  double capture_time = 0.0;  // s
  double arrival_time = 0.0;  // s
  bool occluded = false;
  Rigid3d cam_from_world;     // ground truth at capture
  VehicleState truth;         // ground truth at capture
  GrayImage image;            // if render_images
  DepthImage depth;           // if render_depth
  FeatureFrame features;      // if feature_frames
};

struct SimDroneStats {
  uint64_t frames_captured = 0;
  uint64_t frames_delivered = 0;
  uint64_t frames_lost = 0;      // dropped or lost in a lag
  uint64_t frames_occluded = 0;  // delivered occluded
  uint64_t setpoints_lost = 0;
  uint64_t imu_samples_lost = 0;
  uint64_t navdata_samples_lost = 0;
  uint64_t collisions = 0;       // contact entries
};

class SimDrone {
 public:
  // The world must outlive the drone. The vehicle starts at the world's start.
  SimDrone(const World& world, const SimDroneOptions& options);
  ~SimDrone();

  // Sends a setpoint over the link (lost while the link is down: false).
  bool SetSetpoint(const Eigen::Vector3d& position, double yaw);
  // Advances the simulation by `duration` seconds (whole vehicle steps).
  void Advance(double duration);
  // Frames that arrived since the last poll (checked in capture order each
  // step; latency jitter may reorder captures), and the IMU samples.
  std::vector<SimFrame> PollFrames();
  std::vector<ImuSample> PollImu();
  std::vector<NavdataSample> PollNavdata();

  double time() const { return vehicle_.state().time; }
  const VehicleState& truth() const { return vehicle_.state(); }
  Rigid3d TrueCamFromWorld() const;
  bool LinkDown() const { return faults_.LinkDown(time()); }
  bool InCollision() const { return in_collision_; }
  const CollisionResult& last_collision_check() const { return last_check_; }
  const SimDroneStats& stats() const { return stats_; }
  const FaultSchedule& faults() const { return faults_; }
  const World& world() const { return world_; }

 private:
  void Capture();
  Rigid3d CamFromWorldAt(double t) const;  // from the recent pose history

  const World& world_;
  SimDroneOptions options_;
  Vehicle vehicle_;
  Imu imu_;
  NavdataSensor navdata_;
  uint64_t next_navdata_ = 1;
  std::vector<NavdataSample> navdata_samples_;
  FaultSchedule faults_;
  std::unique_ptr<Renderer> renderer_;
  std::unique_ptr<FeatureSimulator> features_;
  uint64_t next_frame_ = 0;
  std::vector<SimFrame> in_flight_;  // captured, not yet arrived
  std::vector<SimFrame> arrived_;
  std::vector<ImuSample> imu_samples_;
  std::deque<std::pair<double, Rigid3d>> history_;  // (time, cam_from_world)
  bool in_collision_ = false;
  CollisionResult last_check_;
  SimDroneStats stats_;
};

}  // namespace amloc::sim
