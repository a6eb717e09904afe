// The navdata as an odometry of its own (FlightOptions::navdata_map_*): the
// body-frame horizontal velocity turned into the world by the estimated yaw
// and integrated over time, the altimeter's height beside it. Vision-free,
// so the back ends can hold their map to it: each keyframe keeps its
// frame's odometry (WorldOdometry) and the local BA adds the displacement
// between consecutive keyframes and each keyframe's height as centre
// priors (slam::FrameOdometry, ba/bundle_adjustment.h CentrePrior).
//
// Integration: a zero-order hold, each velocity sample held until the next,
//   p(t_n) = p(t_{n-1}) + R(yaw_{n-1}) v_{n-1} (t_n - t_{n-1}),
// and per horizontal axis a random walk of variance density q =
// velocity_sigma^2 (m^2/s: velocity_sigma in m/sqrt(s) is the position
// error after one second), so that a displacement over dt has variance
// q dt (+ noise_variance at each end). A gap of more than max_gap_s between
// velocity samples (a link lag) ends a segment: displacements are not
// taken across it. Queries extrapolate the last sample's velocity up to
// max_gap_s.
//
// What the model leaves out: the velocity's bias. An optical flow's bias
// walks (the simulator's 0.002 m/s/sqrt(s) is 0.02-0.05 m/s after minutes),
// and a bias is no random walk of the position: it shifts every
// displacement of a window the same way (at 0.3 m/s, 0.02 m/s is 7 % of the
// distance). Session 19 measured it: in a stairs_rich flight the
// integrated velocity ran 2.6 m ahead of the truth in 150 s, and the
// velocity priors then pulled the ORB map 0.56 m short of the truth along
// the flight (docs/flight-experiments.md, "Session 19"). A bias state in the
// BA is what the velocity priors need; the altitude (a drift of
// 0.002 m/sqrt(s)) has no such problem.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "amloc/online/drone_link.h"

namespace amloc::online {

// A frame's body (or camera) centre by the navdata alone, world frame,
// metres (see the file comment).
struct WorldOdometry {
  int64_t segment = 0;
  bool has_horizontal = true;  // false: only the height is measured
  Eigen::Vector2d horizontal = Eigen::Vector2d::Zero();
  double cumulative_variance = 0.0;  // per horizontal axis, m^2
  double noise_variance = 0.0;       // m^2
  bool has_height = false;
  double height = 0.0;  // world z (m)
  double height_sigma = 0.1;
};

struct NavdataOdometryOptions {
  bool use_velocity = true;           // the horizontal odometry
  double velocity_sigma = 0.03;       // m/sqrt(s), > 0
  double noise_sigma = 0.01;          // m, >= 0, at each end of a displacement
  double max_gap_s = 0.5;             // > 0
  bool use_altitude = true;
  double altitude_sigma = 0.1;        // m, > 0
  double start_height = 0.0;          // world z of the start (altitude 0)
  double history_s = 10.0;            // queries this far back, > max_gap_s
  std::string Check() const;
};

class NavdataOdometry {
 public:
  explicit NavdataOdometry(const NavdataOdometryOptions& options);
  // A sample (in time order; older ones are ignored) with the body's yaw at
  // its time (rad, the estimate's).
  void Add(const LinkNavdata& sample, double yaw);
  // The body's odometry at time t: the horizontal from the last velocity
  // sample at or before t, extrapolated (has_horizontal false before the
  // first, more than max_gap_s after the last one before t, older than the
  // history, or without use_velocity); the height from the last altitude
  // sample at or before t within max_gap_s. nullopt without a horizontal
  // (with use_velocity) or without a height (altitude alone).
  std::optional<WorldOdometry> At(double t) const;
  int64_t segments() const { return segment_ + (has_velocity_ ? 1 : 0); }

 private:
  struct Entry {
    double time;
    int64_t segment;
    Eigen::Vector2d position;
    Eigen::Vector2d velocity;  // world, held from here
    double cumulative_variance;
  };
  NavdataOdometryOptions options_;
  std::deque<Entry> entries_;
  std::deque<std::pair<double, double>> altitudes_;  // (time, world z)
  bool has_velocity_ = false;
  int64_t segment_ = 0;
};

}  // namespace amloc::online
