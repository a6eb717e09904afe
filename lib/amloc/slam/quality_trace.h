// Localization quality along a trajectory (issue 8: the real-data check of
// the paper's claim that the measure predicts loss of tracking; Mostegel,
// Wendel & Bischof, ICRA 2014, Sec. III, Eq. 1-9 in measures/).
//
// A QualityTrace is one row per pose: the localization quality
// (measures/localization_quality.h, default QualityOptions: s_0,max from the
// view of the newest keyframe of the map used) of the pose on a map, with the
// map it was computed on and, for a SLAM run, the tracking state and PTAM's
// found / attempted counts of that frame.
//
// Two producers:
//   * `amloc quality MAP --trajectory FILE`: every pose on one map, or with
//     `--snapshots DIR` on the snapshot that existed at the pose's time
//     (SnapshotSeries below).
//   * `amloc slam --log-quality`: LiveQuality, refreshed from a copy of the
//     live map after every frame that inserted a keyframe; frame k is scored
//     on the copy taken after the newest keyframe frame BEFORE k, i.e. the map
//     the tracker localised frame k against (with a mapping thread, the copy
//     holds what the mapper had finished by then).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "amloc/core/types.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"
#include "amloc/measures/localization_quality.h"

namespace amloc::slam {

struct QualityTraceRow {
  int64_t id = 0;
  bool has_timestamp = false;
  timestamp_t timestamp_ns = 0;
  // Tracking state name (TrackingStateName) for SLAM frames, "" otherwise.
  std::string state;
  // PTAM's counts of the frame (-1 = unknown).
  int attempted = -1, tracked = -1;
  // false: no pose, or no usable map at that time (quality fields unset).
  bool evaluated = false;
  double quality = 0.0;
  std::vector<double> levels;  // q_0 ... q_3
  size_t visible_points = 0;
  double s0_max = 0.0;
  // The map the pose was scored on: its keyframe count and newest keyframe
  // id, and a name (file, or "live").
  int64_t map_keyframes = 0;
  keyframe_t map_last_keyframe = kInvalidKeyframeId;
  std::string map_name;
};

// The quality model of one map (a copy is not kept), or none if the map has
// no point or no keyframe, or its newest keyframe sees nothing (s_0,max = 0).
class LiveQuality {
 public:
  explicit LiveQuality(QualityOptions options = {});
  // Rebuilds the model from `map` (copied by the caller under its lock).
  void Update(const Map& map, const std::string& name = "live");
  bool ready() const { return quality_ != nullptr; }
  // Fills the quality fields of `row` (evaluated = true) if ready().
  void Evaluate(const Rigid3d& cam_from_world, QualityTraceRow* row) const;
  double build_ms() const { return build_ms_; }

 private:
  QualityOptions options_;
  std::unique_ptr<LocalizationQuality> quality_;
  int64_t map_keyframes_ = 0;
  keyframe_t map_last_keyframe_ = kInvalidKeyframeId;
  std::string map_name_;
  double build_ms_ = 0.0;
};

// Native snapshots (e.g. OUTDIR/snapshots/kf_*.amap of `amloc slam`) ordered
// by the timestamp of their newest keyframe: the snapshot that "existed" at
// time t is the last one whose newest keyframe is older than t (the snapshot
// is written after that keyframe's frame). Every snapshot's keyframes need
// timestamps (InputError otherwise).
class SnapshotSeries {
 public:
  // Reads every *.amap file in `dir` (InputError if there is none).
  explicit SnapshotSeries(const std::string& dir, QualityOptions options = {});
  size_t size() const { return entries_.size(); }
  // The model to use at `t`, or nullptr if no snapshot is older than t.
  const LiveQuality* At(timestamp_t t) const;

 private:
  struct Entry {
    timestamp_t newest_keyframe_ns = 0;
    std::unique_ptr<LiveQuality> quality;
  };
  std::vector<Entry> entries_;
};

// CSV: id,timestamp_s,state,attempted,tracked,evaluated,quality,q0,q1,q2,q3,
// visible_points,s0_max,map_keyframes,map_last_keyframe,map (empty cells for
// unknown values). Written atomically.
void WriteQualityTraceCsv(const std::string& path, const std::vector<QualityTraceRow>& rows);

// PNG of quality (and q_0..q_3) over time (or pose id without timestamps),
// with the tracking state as a coloured band and PTAM's found/attempted ratio
// when known, and the visible points below; `/usr/bin/python3` + matplotlib.
// Throws InputError(png, "", "plot", ...) if the plot fails.
void PlotQualityTrace(const std::vector<QualityTraceRow>& rows, const std::string& png,
                      const std::string& title);

struct QualityTraceStats {
  int rows = 0, evaluated = 0;
  double quality_mean = 0, quality_min = 0, quality_max = 0;
  // Mean quality by tracking state ("good", "poor", ...), evaluated rows only.
  std::vector<std::pair<std::string, double>> mean_by_state;
  // Pearson correlation of quality with found/attempted over evaluated rows
  // with attempted > 0 (NaN if fewer than 3 such rows or no variance).
  double corr_quality_tracked_ratio = 0;
  int corr_rows = 0;
};
QualityTraceStats SummariseQualityTrace(const std::vector<QualityTraceRow>& rows);

}  // namespace amloc::slam
