// Seeded fault schedules of the simulated drone link: dropped frames, link
// lags (the paper's system survived lags of up to 20 s), video latency,
// sudden occlusions (black or blank frames) and wind gusts.
//
// Timed faults (lags, occlusions, gusts) are Poisson processes: each kind has
// its own random stream (seeded by HashSeed(seed, kind)), so enabling one kind
// never changes another's events. Events of one kind never overlap: the gap
// after an event's end until the next start is exponential with mean
// 60 / rate_per_min seconds, durations are uniform in [min, max]. Events are
// generated up to `horizon_s`.
//
// Per-frame faults are pure functions of (seed, frame index), independent of
// query order:
//   dropped   with probability frame_drop_probability
//   latency   latency_s + U[0, latency_jitter_s] (s): the frame captured at t
//             arrives at t + latency
// A gust event of peak speed W (uniform in [0, gust_max_speed] m/s) in a
// uniform random horizontal direction e blows
//   wind(t) = W e (1 - cos(2 pi (t - start) / duration)) / 2
// (smooth rise and fall). During a lag the link delivers nothing (frames and
// telemetry are lost, commands are not received); during an occlusion every
// frame is uniform `occlusion_grey` (0 = black lens cover, 255 = blown out).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace amloc::sim {

enum class FaultKind { kLag = 0, kOcclusion = 1, kGust = 2 };
std::string FaultKindName(FaultKind kind);

struct FaultEvent {
  FaultKind kind = FaultKind::kLag;
  double start = 0.0;  // s
  double end = 0.0;    // s, > start
  Eigen::Vector3d wind_peak = Eigen::Vector3d::Zero();  // gusts only (m/s)
};

struct FaultOptions {
  // Seed of every fault stream.
  uint64_t seed = 1;
  // Probability that a frame is dropped, in [0, 1].
  double frame_drop_probability = 0.0;
  // Link lag events per minute (>= 0) and their duration range (s); the
  // paper's worst lag was 20 s.
  double lag_rate_per_min = 0.0;
  double lag_min_s = 1.0;
  double lag_max_s = 20.0;
  // Video latency (s, >= 0) and its uniform jitter (s, >= 0).
  double latency_s = 0.0;
  double latency_jitter_s = 0.0;
  // Occlusion events per minute (>= 0), duration range (s), grey level of the
  // occluded frames (0..255).
  double occlusion_rate_per_min = 0.0;
  double occlusion_min_s = 0.2;
  double occlusion_max_s = 2.0;
  int occlusion_grey = 0;
  // Wind gust events per minute (>= 0), duration range (s), peak speed (m/s).
  double gust_rate_per_min = 0.0;
  double gust_min_s = 1.0;
  double gust_max_s = 5.0;
  double gust_max_speed = 1.0;
  // Events are generated on [0, horizon_s] (s, > 0).
  double horizon_s = 3600.0;
  // Scripted events added to the generated ones as given (tests, scripted
  // experiments): 0 <= start < end, finite wind. Where two events of a kind
  // overlap, the later one is in effect from its start to its end.
  std::vector<FaultEvent> scripted;

  void Check() const;
  // A moderate everything-on preset (used by the robustness experiments):
  // 2% drops, a lag every 5 min (1..20 s), 80 ms +- 40 ms latency, an
  // occlusion every 2 min (0.2..2 s), a gust every minute (up to 1 m/s).
  static FaultOptions AllOn(uint64_t seed);
};

class FaultSchedule {
 public:
  explicit FaultSchedule(const FaultOptions& options);

  bool FrameDropped(uint64_t frame_index) const;
  double FrameLatency(uint64_t frame_index) const;
  // Whether the link is down (inside a lag event) at time t.
  bool LinkDown(double t) const;
  // The grey level of an occluded frame at time t, or nullopt.
  std::optional<uint8_t> OcclusionAt(double t) const;
  // Gust wind (world, m/s) at time t (sum over active gusts: at most one).
  Eigen::Vector3d GustAt(double t) const;

  // All events, sorted by start time.
  const std::vector<FaultEvent>& events() const { return events_; }
  const FaultOptions& options() const { return options_; }

 private:
  const FaultEvent* ActiveEvent(FaultKind kind, double t) const;
  FaultOptions options_;
  std::vector<FaultEvent> events_;
  std::vector<FaultEvent> by_kind_[3];
};

}  // namespace amloc::sim
