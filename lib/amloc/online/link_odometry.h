// Dead reckoning on a link's own odometry (DroneLink::PollOdometry), the
// flight loop's alternative to integrating IMU samples: between two visual
// fixes the body pose moves as the vehicle's estimator says it moved.
//
// Level body, yaw only (as sim::DeadReckoning). With a fix F = (p_f, psi_f)
// of the body in the flight's world at time t_f and the odometry
// O(t) = (q(t), phi(t)) in the link's world, the relative motion since the
// fix, expressed in the odometry body frame at t_f, is carried over to the
// fix:
//   d(t)   = Rz(-phi(t_f)) (q(t) - q(t_f))
//   p(t)   = p_f + Rz(psi_f) d(t)
//   psi(t) = psi_f + (phi(t) - phi(t_f))
// so an offset or a yaw difference between the two worlds cancels; the
// metric scale is the odometry's (for an autopilot, its EKF's). O(t) is
// interpolated linearly between samples (yaw on the shorter arc) and
// extrapolated with the nearest sample's velocity and yaw rate for at most
// max_extrapolation_s beyond the first or last sample (then held), which
// bridges the telemetry's latency to a frame's capture time. A fix taken
// before any sample anchors on the first sample that arrives.
#pragma once

#include <deque>
#include <optional>

#include <Eigen/Core>

#include "amloc/online/drone_link.h"

namespace amloc::online {

class OdometryPropagator {
 public:
  // Keeps history_s of samples (s, > 0) before the newest.
  explicit OdometryPropagator(double history_s = 5.0, double max_extrapolation_s = 0.2);

  // Samples in time order; one older than the newest kept is dropped, so
  // is one with a non-finite field.
  void Add(const LinkOdometry& sample);
  bool empty() const { return samples_.empty(); }
  // Time of the newest sample (-inf without).
  double latest_time() const;
  // The odometry at time t (see the header comment); nullopt without samples.
  std::optional<LinkOdometry> At(double t) const;

  // A fix of the body pose (flight world) at time t.
  void Fix(double t, const Eigen::Vector3d& position, double yaw);
  bool has_fix() const { return has_fix_; }
  // The body pose at time t: the fix moved by the odometry since it (the
  // fix itself while no sample anchors it). Needs has_fix().
  void PoseAt(double t, Eigen::Vector3d* position, double* yaw) const;

 private:
  double history_s_, max_extrapolation_s_;
  std::deque<LinkOdometry> samples_;
  bool has_fix_ = false;
  double fix_time_ = 0.0;
  Eigen::Vector3d fix_position_ = Eigen::Vector3d::Zero();
  double fix_yaw_ = 0.0;
  std::optional<LinkOdometry> anchor_;  // the odometry at fix_time_
};

}  // namespace amloc::online
