// The simulated drone's own navigation data beside the IMU (session 18): a
// horizontal velocity in the body frame (the AR.Drone 2.0's and the Tello's
// downward optical flow, scaled by their height sensor) and a height above
// the start (a barometer's relative altitude). The paper's platform, the
// AR.Drone 2.0, sends both in its navdata at 15 Hz (demo mode).
//
// Model, per sample at time t of a vehicle state (p, v, yaw):
//   velocity = Rz(-yaw) v  (x forward, y left; the z component dropped)
//              + b_v(t) + n_v,   n_v ~ N(0, velocity_noise^2 I2)
//   altitude = p_z - p_z(0) + d(t) + n_h,   n_h ~ N(0, altitude_noise^2)
// with b_v and d random walks from zero (velocity_bias_walk m/s/sqrt(s),
// altitude_drift_walk m/sqrt(s)). What it leaves out: the flow's failure on a
// textureless floor or in the dark, its scale error from a wrong height,
// the ultrasound's height above the surface below (it jumps at a step,
// which is why the model is the barometer's height above the start), the
// barometer's pressure steps from the propellers' ground effect.
#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "amloc/core/rng.h"
#include "amloc/sim/vehicle.h"

namespace amloc::sim {

struct NavdataOptions {
  // Samples per second (>= 0; 0: no navdata). The AR.Drone's demo mode: 15.
  double rate_hz = 15.0;
  double velocity_noise = 0.05;        // m/s per axis per sample, >= 0
  double velocity_bias_walk = 0.002;   // m/s/sqrt(s), >= 0
  double altitude_noise = 0.05;        // m per sample, >= 0
  double altitude_drift_walk = 0.002;  // m/sqrt(s), >= 0
  uint64_t seed = 1;
  // "" if fine.
  std::string Check() const;
};

struct NavdataSample {
  double time = 0.0;                                   // s
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  // body x, y (m/s)
  double altitude = 0.0;                               // m above the start
};

class NavdataSensor {
 public:
  // `start_z`: the body's height at the start (world z, m).
  NavdataSensor(const NavdataOptions& options, double start_z);
  // The sample of a vehicle state at its time; advances the walks from the
  // previous sample's time.
  NavdataSample Measure(const VehicleState& state);
  const Eigen::Vector2d& velocity_bias() const { return velocity_bias_; }
  double altitude_drift() const { return altitude_drift_; }

 private:
  NavdataOptions options_;
  double start_z_;
  double last_time_ = 0.0;
  Eigen::Vector2d velocity_bias_ = Eigen::Vector2d::Zero();
  double altitude_drift_ = 0.0;
  Rng rng_;
};

}  // namespace amloc::sim
