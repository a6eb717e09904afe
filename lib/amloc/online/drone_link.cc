#include "amloc/online/drone_link.h"

#include <algorithm>
#include <cmath>

namespace amloc::online {

VelocityCommand ClampVelocity(const VelocityCommand& command, double max_speed,
                              double max_vertical_speed, double max_yaw_rate, bool* clamped) {
  VelocityCommand out = command;
  bool changed = false;
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(out.velocity[i])) {
      out.velocity[i] = 0.0;
      changed = true;
    }
  }
  if (!std::isfinite(out.yaw_rate)) {
    out.yaw_rate = 0.0;
    changed = true;
  }
  const double horizontal = std::hypot(out.velocity.x(), out.velocity.y());
  if (horizontal > max_speed && horizontal > 0.0) {
    const double s = max_speed / horizontal;
    out.velocity.x() *= s;
    out.velocity.y() *= s;
    changed = true;
  }
  if (std::abs(out.velocity.z()) > max_vertical_speed) {
    out.velocity.z() = std::copysign(max_vertical_speed, out.velocity.z());
    changed = true;
  }
  if (std::abs(out.yaw_rate) > max_yaw_rate) {
    out.yaw_rate = std::copysign(max_yaw_rate, out.yaw_rate);
    changed = true;
  }
  if (clamped != nullptr) *clamped = changed;
  return out;
}

}  // namespace amloc::online
