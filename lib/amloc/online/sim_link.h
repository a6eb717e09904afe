// SimDroneLink: the simulator (sim::SimDrone) behind the DroneLink interface,
// in process, on simulated time.
//
// Commands. The simulated vehicle follows position / yaw setpoints
// (sim/vehicle.h, first-order lag tau). A body-frame velocity command
// (v, omega) is turned into setpoints at every vehicle step, as a drone's own
// velocity hold would do:
//   p_sp = p_h + R(yaw) v tau,   yaw_sp = yaw + omega tau_yaw
// with the vehicle's true yaw (the onboard controller's own state, not the
// SLAM estimate), so that the lag's steady speed is v and omega exactly
// (below the vehicle's limits). p_h is the onboard hold point (an AR.Drone
// or Tello holds its ground position by its downward optical flow): it
// starts at the vehicle's position, advances by R(yaw) v dt every step and
// is kept within `hold_max_offset_m` of the vehicle, so wind pushes the
// vehicle off it by at most w tau and the lag brings it back when the wind
// drops. With onboard_hold = false (before session 6) p_h is the vehicle's
// position at every step: the vehicle drifts with the wind at the wind's
// speed. The flight loop closes its
// outer loop on the SLAM estimate, so estimation error shows up as a real
// deviation of the vehicle. A command older than `command_timeout_s` becomes
// zero (hover), as real drones do. While the fault schedule has the link down,
// SendVelocity fails (the command is lost) and the vehicle keeps its last
// setpoint: it coasts about v tau further and stops.
//
// Take-off: the simulated vehicle starts hovering at the world's start
// (sim worlds put it 1.2 m above the floor), so Takeoff only marks it flying;
// Land descends to 0.1 m above the surface under it (the highest one under
// the body origin and its footprint of the vehicle's radius: the floor, an
// upper level, an obstacle's top) at the vertical speed limit and marks it
// landed. EmergencyStop drops the setpoints (the vehicle
// holds where it is: the simulator has no free fall) and marks it landed.
//
// Frames: rendered grey images (cv::Mat CV_8UC1 sharing nothing with the
// simulator) and/or feature-level observations (LinkFeature with the world
// landmark's id), with the ground-truth camera pose attached.
// State: connected = the link is up at Now(); ground truth and the collision
// count of the simulator are filled in (has_truth).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "amloc/online/drone_link.h"
#include "amloc/sim/drone.h"
#include "amloc/sim/world.h"

namespace amloc::online {

struct SimLinkOptions {
  sim::SimDroneOptions drone;
  // A command older than this (s) is replaced by zero velocity (hover).
  double command_timeout_s = 0.5;
  // The onboard hold point (above); the most it may lead the vehicle (m).
  bool onboard_hold = true;
  double hold_max_offset_m = 0.5;
};

// The simulator options for a flight on `seed`: every random stream of the
// drone (features, IMU, vehicle gusts, faults, render noise) derived from it;
// feature-level frames (features = true) or rendered images, or both.
SimLinkOptions DefaultSimLinkOptions(uint64_t seed, bool feature_frames, bool render_images);

class SimDroneLink : public DroneLink {
 public:
  // The world must outlive the link.
  SimDroneLink(const sim::World& world, const SimLinkOptions& options);
  ~SimDroneLink() override;

  std::string Name() const override { return "sim"; }
  std::string Describe() const override;
  bool Simulated() const override { return true; }
  Camera camera() const override { return options_.drone.camera; }

  bool Connect(std::string* error) override;
  bool Takeoff(std::string* error) override;
  bool Land(std::string* error) override;
  void EmergencyStop() override;
  bool SendVelocity(const VelocityCommand& command) override;
  void Advance(double dt) override;
  double Now() const override;
  std::vector<LinkFrame> PollFrames() override;
  std::vector<LinkImu> PollImu() override;
  // The simulator's navdata (sim/navdata.h): velocity and altitude.
  std::vector<LinkNavdata> PollNavdata() override;
  LinkState State() const override;

  const sim::SimDrone& drone() const { return *drone_; }
  const sim::World& world() const { return world_; }
  const SimLinkOptions& options() const { return options_; }

 private:
  const sim::World& world_;
  SimLinkOptions options_;
  std::unique_ptr<sim::SimDrone> drone_;
  bool connected_ = false;
  bool flying_ = false;
  bool landing_ = false;
  bool stopped_ = false;
  bool hold_valid_ = false;
  Eigen::Vector3d hold_point_ = Eigen::Vector3d::Zero();
  VelocityCommand command_;
  double command_time_ = -1e30;
  std::string status_;
};

}  // namespace amloc::online
