// The simulated vehicle (an AR.Drone-like quadrotor seen from its position
// controller), its IMU, and IMU dead reckoning.
//
// Frames: world z up (gravity g = (0, 0, -gravity)); body x forward, y left,
// z up. The body stays level (roll and pitch of a real quadrotor are not
// modelled): world_from_body = (Rz(yaw), position). The forward camera is
// fixed to the body with camera z = body x, camera x = -body y (right),
// camera y = -body z (down), at `camera_offset` (body frame, m):
//   cam_from_world = cam_from_body * body_from_world.
//
// Kinematics, fixed step dt (s), step k from t_k to t_{k+1} = t_k + dt:
//   position: the first-order lag towards the setpoint p_sp, discretised
//     exactly, delta_k = (p_sp - p_k) (1 - exp(-dt / tau)),
//     then limited: |delta_xy| <= max_speed dt, |delta_z| <= max_vertical_speed dt;
//     wind w_k = mean_wind + gust_k + external (fault gusts);
//     v_k = delta_k / dt + w_k;   p_{k+1} = p_k + v_k dt.
//     Without limits and wind, p(t_k) = p_sp + (p_0 - p_sp) exp(-t_k / tau)
//     exactly; a constant wind w leaves the steady offset w tau.
//   yaw: e = wrap(yaw_sp - yaw_k), omega_k = e (1 - exp(-dt / tau_yaw)) / dt
//     limited to |omega_k| <= max_yaw_rate; yaw_{k+1} = wrap(yaw_k + omega_k dt).
//   gusts: Ornstein-Uhlenbeck per axis (z scaled by 0.3),
//     gust_{k+1} = rho gust_k + sigma sqrt(1 - rho^2) N(0, 1),
//     rho = exp(-dt / wind_time_constant), sigma = wind_stddev.
//   acceleration of the step (world): a_k = (v_k - v_{k-1}) / dt (velocity is
//     piecewise constant; the IMU integrates it back exactly, below).
//
// IMU (one sample per vehicle step, body frame):
//   accel_k = R(yaw_k)^T (a_k - g) + b_a,k + n_a,   gyro_k = (0, 0, omega_k) + b_g,k + n_g
//   with white noise n ~ N(0, density^2 / dt) per axis and bias random walks
//   b_{k+1} = b_k + random_walk sqrt(dt) N(0, I) (densities in m/s^2/sqrt(Hz),
//   rad/s/sqrt(Hz); random walks in m/s^3/sqrt(Hz), rad/s^2/sqrt(Hz)).
//
// Dead reckoning (DeadReckoning::Integrate), the same discretisation:
//   a_w = R(yaw) accel + g;  v <- v + a_w dt;  p <- p + v dt;  yaw <- yaw + gyro_z dt
// which reproduces the vehicle's trajectory exactly from noise-free samples,
// and for a constant acceleration a gives
//   p(t_n) = p_0 + v_0 t_n + a t_n^2 / 2 + a t_n dt / 2.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "amloc/core/rng.h"
#include "amloc/geometry/rigid3.h"

namespace amloc::sim {

// Wraps an angle to (-pi, pi].
double WrapAngle(double angle);

// world_from_body of a level body at `position` with `yaw` (rad about +z).
Rigid3d WorldFromBody(const Eigen::Vector3d& position, double yaw);
// The forward camera's cam_from_body (rotation body -> camera as described
// above; the camera centre at `camera_offset` in the body frame).
Rigid3d ForwardCamFromBody(const Eigen::Vector3d& camera_offset = Eigen::Vector3d::Zero());

struct VehicleOptions {
  // Integration step (s), > 0. Also the IMU sample period.
  double dt = 0.005;
  // Time constant tau (s) of the position lag, > 0.
  double position_time_constant = 0.8;
  // Time constant (s) of the yaw lag, > 0.
  double yaw_time_constant = 0.5;
  // Horizontal speed limit (m/s), > 0.
  double max_speed = 1.0;
  // Vertical speed limit (m/s), > 0.
  double max_vertical_speed = 0.7;
  // Yaw-rate limit (rad/s), > 0.
  double max_yaw_rate = 1.5;
  // Constant wind (m/s, world).
  Eigen::Vector3d mean_wind = Eigen::Vector3d::Zero();
  // Standard deviation (m/s) of the Ornstein-Uhlenbeck gust velocity per
  // horizontal axis (>= 0; vertical gets 0.3 of it).
  double wind_stddev = 0.0;
  // Correlation time (s) of the gusts, > 0.
  double wind_time_constant = 2.0;
  // Radius (m) of the sphere used for collision checks (> 0).
  double radius = 0.3;
  // Forward camera position in the body frame (m).
  Eigen::Vector3d camera_offset = Eigen::Vector3d(0.2, 0.0, 0.0);
  // Seed of the gusts.
  uint64_t seed = 1;

  void Check() const;
};

struct VehicleState {
  double time = 0.0;                                   // s since start
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // body origin, world (m)
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // over the last step (m/s)
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();  // a_k of the last step
  double yaw = 0.0;       // rad
  double yaw_rate = 0.0;  // over the last step (rad/s)
  Eigen::Vector3d wind = Eigen::Vector3d::Zero();  // total wind of the last step

  Rigid3d WorldFromBody() const { return sim::WorldFromBody(position, yaw); }
};

class Vehicle {
 public:
  Vehicle(const VehicleOptions& options, const Eigen::Vector3d& position, double yaw);

  // Position (world, m) and yaw (rad) setpoint followed from the next step.
  void SetSetpoint(const Eigen::Vector3d& position, double yaw);
  // Extra wind (world, m/s) from outside (the fault schedule's gusts).
  void SetExternalWind(const Eigen::Vector3d& wind) { external_wind_ = wind; }
  // Advances one step dt.
  void Step();
  // Steps until time >= t (at least zero steps).
  void AdvanceTo(double t);

  const VehicleState& state() const { return state_; }
  const VehicleOptions& options() const { return options_; }
  const Eigen::Vector3d& setpoint_position() const { return setpoint_position_; }
  double setpoint_yaw() const { return setpoint_yaw_; }
  // The forward camera's pose: cam_from_body * body_from_world.
  Rigid3d CamFromWorld() const;
  // Yaw at the start of the last step (the attitude the IMU measured in).
  double StepStartYaw() const { return state_.yaw - state_.yaw_rate * options_.dt; }

 private:
  VehicleOptions options_;
  VehicleState state_;
  Eigen::Vector3d setpoint_position_;
  double setpoint_yaw_;
  Eigen::Vector3d gust_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d external_wind_ = Eigen::Vector3d::Zero();
  Rng rng_;
  int64_t steps_ = 0;
};

struct ImuOptions {
  // White-noise densities: accelerometer (m/s^2/sqrt(Hz)), gyro (rad/s/sqrt(Hz)).
  double accel_noise_density = 0.02;
  double gyro_noise_density = 0.002;
  // Bias random walks: accelerometer (m/s^3/sqrt(Hz)), gyro (rad/s^2/sqrt(Hz)).
  double accel_bias_random_walk = 0.002;
  double gyro_bias_random_walk = 0.0002;
  // Biases at t = 0 (body frame).
  Eigen::Vector3d initial_accel_bias = Eigen::Vector3d::Zero();
  Eigen::Vector3d initial_gyro_bias = Eigen::Vector3d::Zero();
  // Gravity magnitude (m/s^2), > 0.
  double gravity = 9.81;
  // Seed of the noise and the bias walks.
  uint64_t seed = 1;

  void Check() const;
  // Noise-free, bias-free options (for tests and ground truth).
  static ImuOptions Perfect();
};

struct ImuSample {
  double time = 0.0;  // end of the step the sample covers (s)
  double dt = 0.0;    // step length (s)
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();  // specific force, body (m/s^2)
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   // angular rate, body (rad/s)
};

class Imu {
 public:
  explicit Imu(const ImuOptions& options);
  // The sample of a step with world acceleration a_k, yaw at the step start
  // and yaw rate omega_k (see the header comment); advances the biases.
  ImuSample Measure(const Eigen::Vector3d& accel_world, double yaw, double yaw_rate,
                    double time, double dt);
  // The sample of the vehicle's last step.
  ImuSample Measure(const Vehicle& vehicle);
  const Eigen::Vector3d& accel_bias() const { return accel_bias_; }
  const Eigen::Vector3d& gyro_bias() const { return gyro_bias_; }

 private:
  ImuOptions options_;
  Eigen::Vector3d accel_bias_, gyro_bias_;
  Rng rng_;
};

class DeadReckoning {
 public:
  DeadReckoning(const Eigen::Vector3d& position, const Eigen::Vector3d& velocity, double yaw,
                double gravity = 9.81);
  // One fixed step with the sample's dt (see the header comment).
  void Integrate(const ImuSample& sample);
  // Replaces the state (e.g. on a new visual fix).
  void Reset(const Eigen::Vector3d& position, const Eigen::Vector3d& velocity, double yaw);

  const Eigen::Vector3d& position() const { return position_; }
  const Eigen::Vector3d& velocity() const { return velocity_; }
  double yaw() const { return yaw_; }
  double time() const { return time_; }

 private:
  Eigen::Vector3d position_, velocity_;
  double yaw_;
  double gravity_;
  double time_ = 0.0;
};

}  // namespace amloc::sim
