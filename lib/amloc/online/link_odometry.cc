#include "amloc/online/link_odometry.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "amloc/core/check.h"

namespace amloc::online {
namespace {

double Wrap(double a) { return std::remainder(a, 2.0 * M_PI); }

bool Finite(const LinkOdometry& s) {
  return std::isfinite(s.time) && s.position.allFinite() && std::isfinite(s.yaw) &&
         s.velocity.allFinite() && std::isfinite(s.yaw_rate);
}

// The sample moved by its own rates over dt.
LinkOdometry Extrapolate(const LinkOdometry& s, double dt) {
  LinkOdometry o = s;
  o.time = s.time + dt;
  o.position = s.position + s.velocity * dt;
  o.yaw = Wrap(s.yaw + s.yaw_rate * dt);
  return o;
}

}  // namespace

OdometryPropagator::OdometryPropagator(double history_s, double max_extrapolation_s)
    : history_s_(history_s), max_extrapolation_s_(max_extrapolation_s) {
  THROW_CHECK(history_s > 0 && max_extrapolation_s >= 0);
}

void OdometryPropagator::Add(const LinkOdometry& sample) {
  if (!Finite(sample)) return;
  if (!samples_.empty() && sample.time < samples_.back().time) return;
  samples_.push_back(sample);
  while (samples_.size() > 2 && samples_.front().time < sample.time - history_s_)
    samples_.pop_front();
  if (has_fix_ && !anchor_) anchor_ = samples_.back();  // a fix before any sample
}

double OdometryPropagator::latest_time() const {
  return samples_.empty() ? -std::numeric_limits<double>::infinity() : samples_.back().time;
}

std::optional<LinkOdometry> OdometryPropagator::At(double t) const {
  if (samples_.empty()) return std::nullopt;
  const LinkOdometry& first = samples_.front();
  const LinkOdometry& last = samples_.back();
  if (t <= first.time) return Extrapolate(first, -std::min(first.time - t, max_extrapolation_s_));
  if (t >= last.time) return Extrapolate(last, std::min(t - last.time, max_extrapolation_s_));
  // first.time < t < last.time: the bracketing pair.
  const auto hi = std::lower_bound(samples_.begin(), samples_.end(), t,
                                   [](const LinkOdometry& s, double v) { return s.time < v; });
  const LinkOdometry& b = *hi;
  const LinkOdometry& a = *(hi - 1);
  const double span = b.time - a.time;
  const double w = span > 0 ? (t - a.time) / span : 1.0;
  LinkOdometry o;
  o.time = t;
  o.position = a.position + w * (b.position - a.position);
  o.yaw = Wrap(a.yaw + w * Wrap(b.yaw - a.yaw));
  o.velocity = a.velocity + w * (b.velocity - a.velocity);
  o.yaw_rate = a.yaw_rate + w * (b.yaw_rate - a.yaw_rate);
  return o;
}

void OdometryPropagator::Fix(double t, const Eigen::Vector3d& position, double yaw) {
  has_fix_ = true;
  fix_time_ = t;
  fix_position_ = position;
  fix_yaw_ = yaw;
  anchor_ = At(t);
}

void OdometryPropagator::PoseAt(double t, Eigen::Vector3d* position, double* yaw) const {
  THROW_CHECK(has_fix_);
  const std::optional<LinkOdometry> now = anchor_ ? At(t) : std::nullopt;
  if (!now) {
    *position = fix_position_;
    *yaw = fix_yaw_;
    return;
  }
  const Eigen::Vector3d d = Eigen::AngleAxisd(-anchor_->yaw, Eigen::Vector3d::UnitZ()) *
                            (now->position - anchor_->position);
  *position = fix_position_ + Eigen::AngleAxisd(fix_yaw_, Eigen::Vector3d::UnitZ()) * d;
  *yaw = Wrap(fix_yaw_ + Wrap(now->yaw - anchor_->yaw));
}

}  // namespace amloc::online
