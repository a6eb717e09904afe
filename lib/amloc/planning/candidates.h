// Candidate poses and straight trajectories in the gravity-aligned frame
// (paper Sec. V-B; see amloc/occupancy/gravity_frame.h for the frame).
//
// A vehicle state is s = (x, y, z, psi): the camera centre in gravity-frame
// coordinates (same origin and unit as the world) and the yaw psi about up;
// the camera looks horizontally (GravityFrame::HorizontalPose).
//
// The candidate grid around the current state s_0 = (x_0, y_0, z_0, psi_0),
// psi_0 the yaw of the current camera's optical axis:
//   x = x_0 + i * step_xyz,   i = -n..n,  n = floor(range_xyz / step_xyz + 1e-9)
//   (same for y, z),          psi = psi_0 + j * step_yaw, j = -m..m,
//   m = floor(range_yaw / step_yaw + 1e-9).
// With the paper's steps (0.3 m up to 1.2 m, 0.2 rad up to 0.6 rad):
// 9 x 9 x 9 positions x 7 yaws = 5,103 candidates. Order: position index
// (i, then j, then k, x slowest), then yaw, so the 2m+1 yaws of one position are
// contiguous.
//
// A straight trajectory s_a -> s_b interpolates the position linearly and the
// yaw along the shorter arc: s(t) = s_a + t (s_b - s_a) with the yaw
// difference wrapped to (-pi, pi], t in [0, 1].
#pragma once

#include <vector>

#include <Eigen/Core>

#include "amloc/geometry/rigid3.h"
#include "amloc/occupancy/gravity_frame.h"

namespace amloc {

using VehicleState = Eigen::Vector4d;  // (x, y, z, yaw) in the gravity frame

struct CandidateGridOptions {
  // Position step (m) along x, y and z of the gravity frame.
  double step_xyz = 0.3;
  // Largest position offset (m) per axis.
  double range_xyz = 1.2;
  // Yaw step (rad).
  double step_yaw = 0.2;
  // Largest yaw offset (rad).
  double range_yaw = 0.6;

  std::string Check() const;
  // Offsets per axis, 2n + 1 and 2m + 1.
  int NumPositionsPerAxis() const;
  int NumYaws() const;
};

// The state of a world_from_cam pose: its centre in gravity coordinates and
// the yaw of its optical axis.
VehicleState StateOf(const GravityFrame& gravity, const Rigid3d& world_from_cam);
// world_from_cam of a state (horizontal camera).
Rigid3d PoseOf(const GravityFrame& gravity, const VehicleState& state);

// The grid around `current` (order as in the header).
std::vector<VehicleState> CandidateGrid(const VehicleState& current,
                                        const CandidateGridOptions& options);

// Samples of the straight trajectory a -> b: n + 1 states at t = i / n,
// n = max(1, ceil(max(|p_b - p_a| / max_step_xyz, |dpsi| / max_step_yaw))).
std::vector<VehicleState> SampleTrajectory(const VehicleState& a, const VehicleState& b,
                                           double max_step_xyz, double max_step_yaw);

}  // namespace amloc
