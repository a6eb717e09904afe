#include "amloc/sim/faults.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/sim/texture.h"

namespace amloc::sim {

std::string FaultKindName(FaultKind kind) {
  switch (kind) {
    case FaultKind::kLag: return "lag";
    case FaultKind::kOcclusion: return "occlusion";
    case FaultKind::kGust: return "gust";
  }
  return "?";
}

void FaultOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& msg) {
    throw InputError("fault options", "", field, msg);
  };
  if (!(frame_drop_probability >= 0 && frame_drop_probability <= 1))
    bad("frame_drop_probability", "must be in [0, 1]");
  auto rate = [&](double r, const char* f) {
    if (!(r >= 0 && r <= 1e4)) bad(f, "must be in [0, 1e4] per minute");
  };
  rate(lag_rate_per_min, "lag_rate_per_min");
  rate(occlusion_rate_per_min, "occlusion_rate_per_min");
  rate(gust_rate_per_min, "gust_rate_per_min");
  auto range = [&](double lo, double hi, const char* f) {
    if (!(lo > 0 && hi >= lo)) bad(f, "need 0 < min <= max");
  };
  range(lag_min_s, lag_max_s, "lag_min_s");
  range(occlusion_min_s, occlusion_max_s, "occlusion_min_s");
  range(gust_min_s, gust_max_s, "gust_min_s");
  if (!(latency_s >= 0)) bad("latency_s", "must be >= 0");
  if (!(latency_jitter_s >= 0)) bad("latency_jitter_s", "must be >= 0");
  if (occlusion_grey < 0 || occlusion_grey > 255) bad("occlusion_grey", "must be in [0, 255]");
  for (const FaultEvent& e : scripted)
    if (!(e.start >= 0 && e.end > e.start && std::isfinite(e.end) && e.wind_peak.allFinite()))
      bad("scripted", "every event needs 0 <= start < end and a finite wind");
  if (!(gust_max_speed >= 0)) bad("gust_max_speed", "must be >= 0");
  if (!(horizon_s > 0 && horizon_s <= 1e7)) bad("horizon_s", "must be in (0, 1e7]");
}

FaultOptions FaultOptions::AllOn(uint64_t seed) {
  FaultOptions o;
  o.seed = seed;
  o.frame_drop_probability = 0.02;
  o.lag_rate_per_min = 0.2;
  o.latency_s = 0.08;
  o.latency_jitter_s = 0.04;
  o.occlusion_rate_per_min = 0.5;
  o.gust_rate_per_min = 1.0;
  return o;
}

FaultSchedule::FaultSchedule(const FaultOptions& options) : options_(options) {
  options_.Check();
  struct Kind {
    FaultKind kind;
    double rate, lo, hi;
  };
  const Kind kinds[] = {
      {FaultKind::kLag, options_.lag_rate_per_min, options_.lag_min_s, options_.lag_max_s},
      {FaultKind::kOcclusion, options_.occlusion_rate_per_min, options_.occlusion_min_s,
       options_.occlusion_max_s},
      {FaultKind::kGust, options_.gust_rate_per_min, options_.gust_min_s, options_.gust_max_s}};
  for (const Kind& k : kinds) {
    if (k.rate <= 0) continue;
    Rng rng(HashSeed(options_.seed, 0x6661756cULL, static_cast<uint64_t>(k.kind)));
    std::exponential_distribution<double> gap(k.rate / 60.0);
    double t = 0.0;
    while (true) {
      t += gap(rng.engine());
      if (t > options_.horizon_s) break;
      FaultEvent e;
      e.kind = k.kind;
      e.start = t;
      e.end = t + (k.hi > k.lo ? rng.Uniform(k.lo, k.hi) : k.lo);
      if (k.kind == FaultKind::kGust) {
        const double heading = rng.Uniform(0.0, 2.0 * M_PI);
        const double speed = rng.Uniform(0.0, options_.gust_max_speed);
        e.wind_peak = speed * Eigen::Vector3d(std::cos(heading), std::sin(heading), 0.0);
      }
      by_kind_[static_cast<int>(k.kind)].push_back(e);
      events_.push_back(e);
      t = e.end;
    }
  }
  for (const FaultEvent& e : options_.scripted) {
    by_kind_[static_cast<int>(e.kind)].push_back(e);
    events_.push_back(e);
  }
  const auto by_start = [](const FaultEvent& a, const FaultEvent& b) { return a.start < b.start; };
  std::stable_sort(events_.begin(), events_.end(), by_start);
  for (auto& k : by_kind_) std::stable_sort(k.begin(), k.end(), by_start);
}

namespace {
double UnitDraw(uint64_t seed, uint64_t frame, uint64_t salt) {
  return static_cast<double>(HashSeed(seed, frame, salt) >> 11) * (1.0 / 9007199254740992.0);
}
}  // namespace

bool FaultSchedule::FrameDropped(uint64_t frame_index) const {
  return UnitDraw(options_.seed, frame_index, 0x64726f70ULL) < options_.frame_drop_probability;
}

double FaultSchedule::FrameLatency(uint64_t frame_index) const {
  return options_.latency_s +
         options_.latency_jitter_s * UnitDraw(options_.seed, frame_index, 0x6c6174ULL);
}

const FaultEvent* FaultSchedule::ActiveEvent(FaultKind kind, double t) const {
  const auto& list = by_kind_[static_cast<int>(kind)];
  // The last event starting at or before t.
  auto it = std::upper_bound(list.begin(), list.end(), t,
                             [](double v, const FaultEvent& e) { return v < e.start; });
  if (it == list.begin()) return nullptr;
  --it;
  return t < it->end ? &*it : nullptr;
}

bool FaultSchedule::LinkDown(double t) const { return ActiveEvent(FaultKind::kLag, t) != nullptr; }

std::optional<uint8_t> FaultSchedule::OcclusionAt(double t) const {
  if (!ActiveEvent(FaultKind::kOcclusion, t)) return std::nullopt;
  return static_cast<uint8_t>(options_.occlusion_grey);
}

Eigen::Vector3d FaultSchedule::GustAt(double t) const {
  const FaultEvent* e = ActiveEvent(FaultKind::kGust, t);
  if (!e) return Eigen::Vector3d::Zero();
  const double phase = (t - e->start) / (e->end - e->start);
  return e->wind_peak * 0.5 * (1.0 - std::cos(2.0 * M_PI * phase));
}

}  // namespace amloc::sim
