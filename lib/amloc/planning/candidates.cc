#include "amloc/planning/candidates.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "amloc/core/check.h"

namespace amloc {

std::string CandidateGridOptions::Check() const {
  std::ostringstream s;
  if (!(step_xyz > 0.0) || !std::isfinite(step_xyz)) s << "step_xyz must be > 0; ";
  if (!(range_xyz >= 0.0) || !std::isfinite(range_xyz)) s << "range_xyz must be >= 0; ";
  if (!(step_yaw > 0.0) || !std::isfinite(step_yaw)) s << "step_yaw must be > 0; ";
  if (!(range_yaw >= 0.0 && range_yaw <= M_PI)) s << "range_yaw must be in [0, pi]; ";
  if (s.str().empty() && (NumPositionsPerAxis() > 201 || NumYaws() > 201))
    s << "grid too large (more than 201 steps per axis); ";
  return s.str();
}

int CandidateGridOptions::NumPositionsPerAxis() const {
  return 2 * static_cast<int>(std::floor(range_xyz / step_xyz + 1e-9)) + 1;
}

int CandidateGridOptions::NumYaws() const {
  return 2 * static_cast<int>(std::floor(range_yaw / step_yaw + 1e-9)) + 1;
}

VehicleState StateOf(const GravityFrame& gravity, const Rigid3d& world_from_cam) {
  const Eigen::Vector3d p = gravity.ToGravity(world_from_cam.translation);
  return VehicleState(p.x(), p.y(), p.z(), gravity.YawOf(world_from_cam));
}

Rigid3d PoseOf(const GravityFrame& gravity, const VehicleState& s) {
  return gravity.HorizontalPose(gravity.ToWorld(s.head<3>()), s[3]);
}

std::vector<VehicleState> CandidateGrid(const VehicleState& current,
                                        const CandidateGridOptions& options) {
  const std::string problems = options.Check();
  THROW_CHECK_MSG(problems.empty(), problems);
  const int n = (options.NumPositionsPerAxis() - 1) / 2;
  const int m = (options.NumYaws() - 1) / 2;
  std::vector<VehicleState> grid;
  grid.reserve(size_t(2 * n + 1) * (2 * n + 1) * (2 * n + 1) * (2 * m + 1));
  for (int i = -n; i <= n; ++i) {
    for (int j = -n; j <= n; ++j) {
      for (int k = -n; k <= n; ++k) {
        for (int l = -m; l <= m; ++l) {
          grid.emplace_back(current[0] + i * options.step_xyz, current[1] + j * options.step_xyz,
                            current[2] + k * options.step_xyz,
                            WrapAngle(current[3] + l * options.step_yaw));
        }
      }
    }
  }
  return grid;
}

std::vector<VehicleState> SampleTrajectory(const VehicleState& a, const VehicleState& b,
                                           double max_step_xyz, double max_step_yaw) {
  THROW_CHECK_GT(max_step_xyz, 0.0);
  THROW_CHECK_GT(max_step_yaw, 0.0);
  const Eigen::Vector3d dp = b.head<3>() - a.head<3>();
  const double dyaw = WrapAngle(b[3] - a[3]);
  const double steps = std::max(dp.norm() / max_step_xyz, std::abs(dyaw) / max_step_yaw);
  const int n = std::max(1, static_cast<int>(std::ceil(steps - 1e-12)));
  std::vector<VehicleState> out;
  out.reserve(n + 1);
  for (int i = 0; i <= n; ++i) {
    const double t = double(i) / n;
    VehicleState s;
    s.head<3>() = a.head<3>() + t * dp;
    s[3] = WrapAngle(a[3] + t * dyaw);
    out.push_back(s);
  }
  return out;
}

}  // namespace amloc
