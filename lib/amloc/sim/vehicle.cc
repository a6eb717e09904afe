#include "amloc/sim/vehicle.h"

#include <cmath>

#include "amloc/core/error.h"
#include "amloc/sim/texture.h"

namespace amloc::sim {

double WrapAngle(double angle) {
  double a = std::fmod(angle + M_PI, 2.0 * M_PI);
  if (a <= 0) a += 2.0 * M_PI;
  return a - M_PI;
}

Rigid3d WorldFromBody(const Eigen::Vector3d& position, double yaw) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())), position);
}

Rigid3d ForwardCamFromBody(const Eigen::Vector3d& camera_offset) {
  // Rows: camera axes expressed in the body frame.
  Eigen::Matrix3d cam_R_body;
  cam_R_body << 0, -1, 0,  // camera x = -body y (right)
      0, 0, -1,            // camera y = -body z (down)
      1, 0, 0;             // camera z = body x (forward)
  const Eigen::Quaterniond q(cam_R_body);
  return Rigid3d(q, -(q * camera_offset));
}

void VehicleOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& msg) {
    throw InputError("vehicle options", "", field, msg);
  };
  if (!(dt > 0)) bad("dt", "must be > 0");
  if (!(position_time_constant > 0)) bad("position_time_constant", "must be > 0");
  if (!(yaw_time_constant > 0)) bad("yaw_time_constant", "must be > 0");
  if (!(max_speed > 0)) bad("max_speed", "must be > 0");
  if (!(max_vertical_speed > 0)) bad("max_vertical_speed", "must be > 0");
  if (!(max_yaw_rate > 0)) bad("max_yaw_rate", "must be > 0");
  if (!(wind_stddev >= 0)) bad("wind_stddev", "must be >= 0");
  if (!(wind_time_constant > 0)) bad("wind_time_constant", "must be > 0");
  if (!(radius > 0)) bad("radius", "must be > 0");
  if (!mean_wind.allFinite()) bad("mean_wind", "must be finite");
}

Vehicle::Vehicle(const VehicleOptions& options, const Eigen::Vector3d& position, double yaw)
    : options_(options),
      setpoint_position_(position),
      setpoint_yaw_(WrapAngle(yaw)),
      rng_(HashSeed(options.seed, 0x77696e64ULL)) {
  options_.Check();
  state_.position = position;
  state_.yaw = WrapAngle(yaw);
}

void Vehicle::SetSetpoint(const Eigen::Vector3d& position, double yaw) {
  setpoint_position_ = position;
  setpoint_yaw_ = WrapAngle(yaw);
}

void Vehicle::Step() {
  const double dt = options_.dt;
  // Position lag, exact discretisation, then the speed limits.
  Eigen::Vector3d delta = (setpoint_position_ - state_.position) *
                          (1.0 - std::exp(-dt / options_.position_time_constant));
  const double h = delta.head<2>().norm(), hmax = options_.max_speed * dt;
  if (h > hmax) delta.head<2>() *= hmax / h;
  const double vmax = options_.max_vertical_speed * dt;
  if (std::abs(delta.z()) > vmax) delta.z() = std::copysign(vmax, delta.z());
  // Gusts (Ornstein-Uhlenbeck).
  if (options_.wind_stddev > 0) {
    const double rho = std::exp(-dt / options_.wind_time_constant);
    const double s = options_.wind_stddev * std::sqrt(1.0 - rho * rho);
    const Eigen::Vector3d n = rng_.NormalVector3(1.0);
    gust_ = rho * gust_ + s * Eigen::Vector3d(n.x(), n.y(), 0.3 * n.z());
  }
  const Eigen::Vector3d wind = options_.mean_wind + gust_ + external_wind_;
  const Eigen::Vector3d v = delta / dt + wind;
  // Yaw lag with the rate limit.
  const double e = WrapAngle(setpoint_yaw_ - state_.yaw);
  double omega = e * (1.0 - std::exp(-dt / options_.yaw_time_constant)) / dt;
  if (std::abs(omega) > options_.max_yaw_rate) omega = std::copysign(options_.max_yaw_rate, omega);

  state_.acceleration = (v - state_.velocity) / dt;
  state_.velocity = v;
  state_.wind = wind;
  state_.position += v * dt;
  state_.yaw_rate = omega;
  state_.yaw = WrapAngle(state_.yaw + omega * dt);
  ++steps_;
  state_.time = static_cast<double>(steps_) * dt;
}

void Vehicle::AdvanceTo(double t) {
  while (state_.time < t - 1e-12) Step();
}

Rigid3d Vehicle::CamFromWorld() const {
  return ForwardCamFromBody(options_.camera_offset) * state_.WorldFromBody().Inverse();
}

void ImuOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& msg) {
    throw InputError("imu options", "", field, msg);
  };
  if (!(accel_noise_density >= 0)) bad("accel_noise_density", "must be >= 0");
  if (!(gyro_noise_density >= 0)) bad("gyro_noise_density", "must be >= 0");
  if (!(accel_bias_random_walk >= 0)) bad("accel_bias_random_walk", "must be >= 0");
  if (!(gyro_bias_random_walk >= 0)) bad("gyro_bias_random_walk", "must be >= 0");
  if (!(gravity > 0)) bad("gravity", "must be > 0");
}

ImuOptions ImuOptions::Perfect() {
  ImuOptions o;
  o.accel_noise_density = o.gyro_noise_density = 0;
  o.accel_bias_random_walk = o.gyro_bias_random_walk = 0;
  return o;
}

Imu::Imu(const ImuOptions& options)
    : options_(options),
      accel_bias_(options.initial_accel_bias),
      gyro_bias_(options.initial_gyro_bias),
      rng_(HashSeed(options.seed, 0x696d75ULL)) {
  options_.Check();
}

ImuSample Imu::Measure(const Eigen::Vector3d& accel_world, double yaw, double yaw_rate,
                       double time, double dt) {
  ImuSample s;
  s.time = time;
  s.dt = dt;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d g(0, 0, -options_.gravity);
  s.accel = R.transpose() * (accel_world - g) + accel_bias_;
  s.gyro = Eigen::Vector3d(0, 0, yaw_rate) + gyro_bias_;
  const double sq = std::sqrt(dt);
  if (options_.accel_noise_density > 0)
    s.accel += rng_.NormalVector3(options_.accel_noise_density / sq);
  if (options_.gyro_noise_density > 0)
    s.gyro += rng_.NormalVector3(options_.gyro_noise_density / sq);
  if (options_.accel_bias_random_walk > 0)
    accel_bias_ += rng_.NormalVector3(options_.accel_bias_random_walk * sq);
  if (options_.gyro_bias_random_walk > 0)
    gyro_bias_ += rng_.NormalVector3(options_.gyro_bias_random_walk * sq);
  return s;
}

ImuSample Imu::Measure(const Vehicle& vehicle) {
  const VehicleState& st = vehicle.state();
  return Measure(st.acceleration, vehicle.StepStartYaw(), st.yaw_rate, st.time,
                 vehicle.options().dt);
}

DeadReckoning::DeadReckoning(const Eigen::Vector3d& position, const Eigen::Vector3d& velocity,
                             double yaw, double gravity)
    : position_(position), velocity_(velocity), yaw_(yaw), gravity_(gravity) {}

void DeadReckoning::Integrate(const ImuSample& s) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw_, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d a = R * s.accel + Eigen::Vector3d(0, 0, -gravity_);
  velocity_ += a * s.dt;
  position_ += velocity_ * s.dt;
  yaw_ += s.gyro.z() * s.dt;
  time_ += s.dt;
}

void DeadReckoning::Reset(const Eigen::Vector3d& position, const Eigen::Vector3d& velocity,
                          double yaw) {
  position_ = position;
  velocity_ = velocity;
  yaw_ = yaw;
}

}  // namespace amloc::sim
