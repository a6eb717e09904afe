#include "amloc/sim/navdata.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/check.h"

namespace amloc::sim {

std::string NavdataOptions::Check() const {
  if (!(rate_hz >= 0) || !std::isfinite(rate_hz)) return "rate_hz must be >= 0";
  for (double v : {velocity_noise, velocity_bias_walk, altitude_noise, altitude_drift_walk})
    if (!(v >= 0) || !std::isfinite(v)) return "noise and walk terms must be >= 0";
  return "";
}

NavdataSensor::NavdataSensor(const NavdataOptions& options, double start_z)
    : options_(options), start_z_(start_z), rng_(options.seed) {
  const std::string problem = options_.Check();
  THROW_CHECK_MSG(problem.empty(), "NavdataOptions: " + problem);
}

NavdataSample NavdataSensor::Measure(const VehicleState& state) {
  const double dt = std::max(0.0, state.time - last_time_);
  last_time_ = state.time;
  const double sq = std::sqrt(dt);
  // One draw per statement: the order of the draws is fixed.
  const double bx = rng_.Normal();
  const double by = rng_.Normal();
  const double bh = rng_.Normal();
  const double nx = rng_.Normal();
  const double ny = rng_.Normal();
  const double nh = rng_.Normal();
  velocity_bias_ += options_.velocity_bias_walk * sq * Eigen::Vector2d(bx, by);
  altitude_drift_ += options_.altitude_drift_walk * sq * bh;
  const double c = std::cos(state.yaw), s = std::sin(state.yaw);
  const Eigen::Vector2d body(c * state.velocity.x() + s * state.velocity.y(),
                             -s * state.velocity.x() + c * state.velocity.y());
  NavdataSample out;
  out.time = state.time;
  out.velocity = body + velocity_bias_ + options_.velocity_noise * Eigen::Vector2d(nx, ny);
  out.altitude = state.position.z() - start_z_ + altitude_drift_ + options_.altitude_noise * nh;
  return out;
}

}  // namespace amloc::sim
