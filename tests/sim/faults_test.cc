#include "amloc/sim/faults.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/error.h"

namespace amloc::sim {
namespace {

TEST(FaultSchedule, DeterministicForASeed) {
  const FaultOptions o = FaultOptions::AllOn(42);
  const FaultSchedule a(o), b(o), c(FaultOptions::AllOn(43));
  ASSERT_EQ(a.events().size(), b.events().size());
  ASSERT_FALSE(a.events().empty());
  for (size_t i = 0; i < a.events().size(); ++i) {
    EXPECT_EQ(a.events()[i].start, b.events()[i].start);
    EXPECT_EQ(a.events()[i].end, b.events()[i].end);
    EXPECT_EQ(a.events()[i].wind_peak, b.events()[i].wind_peak);
  }
  EXPECT_NE(a.events()[0].start, c.events()[0].start);
  for (uint64_t f = 0; f < 1000; ++f) {
    EXPECT_EQ(a.FrameDropped(f), b.FrameDropped(f));
    EXPECT_EQ(a.FrameLatency(f), b.FrameLatency(f));
  }
}

TEST(FaultSchedule, KindsAreIndependentStreams) {
  FaultOptions lags;
  lags.seed = 3;
  lags.lag_rate_per_min = 1.0;
  FaultOptions both = lags;
  both.gust_rate_per_min = 2.0;
  both.occlusion_rate_per_min = 3.0;
  const FaultSchedule a(lags), b(both);
  std::vector<FaultEvent> la, lb;
  for (const auto& e : a.events()) la.push_back(e);
  for (const auto& e : b.events())
    if (e.kind == FaultKind::kLag) lb.push_back(e);
  ASSERT_EQ(la.size(), lb.size());
  for (size_t i = 0; i < la.size(); ++i) EXPECT_EQ(la[i].start, lb[i].start);
}

TEST(FaultSchedule, LagsWithinRangeNonOverlappingAndQueried) {
  FaultOptions o;
  o.seed = 11;
  o.lag_rate_per_min = 2.0;
  o.lag_min_s = 1.0;
  o.lag_max_s = 20.0;
  o.horizon_s = 36000;
  const FaultSchedule s(o);
  const auto& ev = s.events();
  // Expected count: horizon / (mean gap 30 s + mean duration 10.5 s) = 889.
  EXPECT_NEAR(static_cast<double>(ev.size()), 36000 / 40.5, 90);
  for (size_t i = 0; i < ev.size(); ++i) {
    EXPECT_GE(ev[i].end - ev[i].start, 1.0);
    EXPECT_LE(ev[i].end - ev[i].start, 20.0);
    if (i > 0) {
      EXPECT_GE(ev[i].start, ev[i - 1].end);
    }
    const double mid = 0.5 * (ev[i].start + ev[i].end);
    EXPECT_TRUE(s.LinkDown(mid));
    EXPECT_TRUE(s.LinkDown(ev[i].start));
    EXPECT_FALSE(s.LinkDown(ev[i].end));
  }
  EXPECT_FALSE(s.LinkDown(0.5 * ev[0].start));
  EXPECT_FALSE(s.OcclusionAt(ev[0].start + 0.1));  // occlusions are off
}

TEST(FaultSchedule, DropRateLatencyOcclusionAndGustShape) {
  FaultOptions o;
  o.seed = 5;
  o.frame_drop_probability = 0.1;
  o.latency_s = 0.05;
  o.latency_jitter_s = 0.02;
  o.occlusion_rate_per_min = 1.0;
  o.occlusion_grey = 255;
  o.gust_rate_per_min = 1.0;
  o.gust_max_speed = 2.0;
  const FaultSchedule s(o);
  int dropped = 0;
  const int n = 100000;
  for (int f = 0; f < n; ++f) {
    dropped += s.FrameDropped(static_cast<uint64_t>(f)) ? 1 : 0;
    const double l = s.FrameLatency(static_cast<uint64_t>(f));
    ASSERT_GE(l, 0.05);
    ASSERT_LT(l, 0.07);
  }
  EXPECT_NEAR(dropped / static_cast<double>(n), 0.1, 4 * std::sqrt(0.09 / n));
  bool saw_occlusion = false, saw_gust = false;
  for (const FaultEvent& e : s.events()) {
    if (e.kind == FaultKind::kOcclusion && !saw_occlusion) {
      saw_occlusion = true;
      ASSERT_TRUE(s.OcclusionAt(0.5 * (e.start + e.end)));
      EXPECT_EQ(*s.OcclusionAt(0.5 * (e.start + e.end)), 255);
    }
    if (e.kind == FaultKind::kGust && !saw_gust) {
      saw_gust = true;
      EXPECT_EQ(e.wind_peak.z(), 0.0);
      EXPECT_LE(e.wind_peak.norm(), 2.0);
      // Raised cosine: 0 at the start, the peak at the middle, half at a quarter.
      EXPECT_NEAR(s.GustAt(e.start).norm(), 0.0, 1e-12);
      EXPECT_LT((s.GustAt(0.5 * (e.start + e.end)) - e.wind_peak).norm(), 1e-9);
      EXPECT_LT((s.GustAt(0.75 * e.start + 0.25 * e.end) - 0.5 * e.wind_peak).norm(), 1e-9);
      EXPECT_EQ(s.GustAt(e.end).norm(), 0.0);
    }
  }
  EXPECT_TRUE(saw_occlusion);
  EXPECT_TRUE(saw_gust);
}

// Scripted events join the generated ones as given: a gust of 0.6 m/s in
// +x over [2, 4] s (peak at 3 s, half at 2.5 s) and a lag over [5, 6) s,
// merged in start order with the lags a rate generates.
TEST(FaultSchedule, ScriptedEventsAreAddedAsGiven) {
  FaultOptions o;
  FaultEvent gust;
  gust.kind = FaultKind::kGust;
  gust.start = 2.0;
  gust.end = 4.0;
  gust.wind_peak = Eigen::Vector3d(0.6, 0.0, 0.0);
  FaultEvent lag;
  lag.kind = FaultKind::kLag;
  lag.start = 5.0;
  lag.end = 6.0;
  o.scripted = {lag, gust};
  const FaultSchedule s(o);
  ASSERT_EQ(s.events().size(), 2u);
  EXPECT_EQ(s.events()[0].kind, FaultKind::kGust);
  EXPECT_NEAR(s.GustAt(3.0).x(), 0.6, 1e-12);
  EXPECT_NEAR(s.GustAt(2.5).x(), 0.3, 1e-12);
  EXPECT_EQ(s.GustAt(1.9).norm(), 0.0);
  EXPECT_EQ(s.GustAt(4.0).norm(), 0.0);
  EXPECT_FALSE(s.LinkDown(4.9));
  EXPECT_TRUE(s.LinkDown(5.5));
  EXPECT_FALSE(s.LinkDown(6.0));
  // With generated lags too: every event is there, sorted by start.
  FaultOptions g = o;
  g.lag_rate_per_min = 2.0;
  g.horizon_s = 600.0;
  const FaultSchedule m(g);
  EXPECT_GT(m.events().size(), 3u);
  for (size_t i = 1; i < m.events().size(); ++i)
    EXPECT_LE(m.events()[i - 1].start, m.events()[i].start);
  EXPECT_NEAR(m.GustAt(3.0).x(), 0.6, 1e-12);
  // Bad events.
  FaultOptions bad = o;
  bad.scripted[0].end = bad.scripted[0].start;
  EXPECT_THROW(FaultSchedule{bad}, InputError);
  bad = o;
  bad.scripted[1].wind_peak.x() = std::nan("");
  EXPECT_THROW(FaultSchedule{bad}, InputError);
}

TEST(FaultSchedule, OptionsAreChecked) {
  FaultOptions o;
  o.frame_drop_probability = 1.5;
  EXPECT_THROW(FaultSchedule{o}, InputError);
  o = FaultOptions();
  o.lag_min_s = 5;
  o.lag_max_s = 2;
  EXPECT_THROW(FaultSchedule{o}, InputError);
}

}  // namespace
}  // namespace amloc::sim
