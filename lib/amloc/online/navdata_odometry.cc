#include "amloc/online/navdata_odometry.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/error.h"

namespace amloc::online {

std::string NavdataOdometryOptions::Check() const {
  if (!(velocity_sigma > 0) || !std::isfinite(velocity_sigma)) return "velocity_sigma must be > 0";
  if (!(noise_sigma >= 0) || !std::isfinite(noise_sigma)) return "noise_sigma must be >= 0";
  if (!(max_gap_s > 0) || !std::isfinite(max_gap_s)) return "max_gap_s must be > 0";
  if (!(altitude_sigma > 0) || !std::isfinite(altitude_sigma)) return "altitude_sigma must be > 0";
  if (!std::isfinite(start_height)) return "start_height must be finite";
  if (!(history_s > max_gap_s) || !std::isfinite(history_s)) return "history_s must be > max_gap_s";
  return "";
}

NavdataOdometry::NavdataOdometry(const NavdataOdometryOptions& options) : options_(options) {
  if (!options_.Check().empty())
    throw InputError("navdata odometry", "", "options", options_.Check());
}

void NavdataOdometry::Add(const LinkNavdata& n, double yaw) {
  if (!std::isfinite(n.time)) return;
  if (options_.use_altitude && n.has_altitude && std::isfinite(n.altitude) &&
      (altitudes_.empty() || n.time > altitudes_.back().first)) {
    altitudes_.emplace_back(n.time, options_.start_height + n.altitude);
    while (altitudes_.size() > 2 && altitudes_.front().first < n.time - options_.history_s)
      altitudes_.pop_front();
  }
  if (!options_.use_velocity || !n.has_velocity || !n.velocity.allFinite() || !std::isfinite(yaw))
    return;
  if (has_velocity_ && n.time <= entries_.back().time) return;
  const double c = std::cos(yaw), s = std::sin(yaw);
  const Eigen::Vector2d v(c * n.velocity.x() - s * n.velocity.y(),
                          s * n.velocity.x() + c * n.velocity.y());
  Entry e{n.time, segment_, Eigen::Vector2d::Zero(), v, 0.0};
  if (has_velocity_) {
    const Entry& last = entries_.back();
    const double dt = n.time - last.time;
    e.position = last.position + last.velocity * dt;
    e.cumulative_variance = last.cumulative_variance + options_.velocity_sigma *
                                                           options_.velocity_sigma * dt;
    if (dt > options_.max_gap_s) e.segment = ++segment_;
  }
  has_velocity_ = true;
  entries_.push_back(e);
  while (entries_.size() > 2 && entries_.front().time < n.time - options_.history_s)
    entries_.pop_front();
}

std::optional<WorldOdometry> NavdataOdometry::At(double t) const {
  if (!std::isfinite(t)) return std::nullopt;
  WorldOdometry o;
  o.has_horizontal = false;
  if (options_.use_velocity && !entries_.empty() && t >= entries_.front().time - 1e-9) {
    auto it = entries_.rbegin();
    while (it != entries_.rend() && it->time > t + 1e-9) ++it;
    const double dt = it != entries_.rend() ? std::max(0.0, t - it->time) : 1e300;
    if (dt <= options_.max_gap_s) {
      o.has_horizontal = true;
      o.segment = it->segment;
      o.horizontal = it->position + it->velocity * dt;
      o.cumulative_variance = it->cumulative_variance + options_.velocity_sigma *
                                                            options_.velocity_sigma * dt;
      o.noise_variance = options_.noise_sigma * options_.noise_sigma;
    }
  }
  for (auto a = altitudes_.rbegin(); a != altitudes_.rend(); ++a) {
    if (a->first > t + 1e-9) continue;
    if (t - a->first <= options_.max_gap_s) {
      o.has_height = true;
      o.height = a->second;
      o.height_sigma = options_.altitude_sigma;
    }
    break;
  }
  // With the velocity used, a frame without it has no odometry (a height
  // alone would be a keyframe the displacements skip).
  if (options_.use_velocity ? !o.has_horizontal : !o.has_height) return std::nullopt;
  return o;
}

}  // namespace amloc::online
