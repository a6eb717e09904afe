#include "amloc/slam/quality_trace.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/timer.h"
#include "amloc/map/map_io.h"
#include "amloc/slam/sequence.h"

namespace amloc::slam {

namespace fs = std::filesystem;

LiveQuality::LiveQuality(QualityOptions options) : options_(std::move(options)) {}

void LiveQuality::Update(const Map& map, const std::string& name) {
  Timer timer;
  quality_.reset();
  map_keyframes_ = static_cast<int64_t>(map.keyframes().size());
  map_last_keyframe_ = map.keyframes().empty() ? kInvalidKeyframeId : map.keyframes().rbegin()->first;
  map_name_ = name;
  if (map.points().empty() || map.keyframes().empty()) return;
  auto q = std::make_unique<LocalizationQuality>(map, options_);
  if (q->s0_max() > 0) quality_ = std::move(q);
  build_ms_ = timer.ElapsedMs();
}

void LiveQuality::Evaluate(const Rigid3d& cam_from_world, QualityTraceRow* row) const {
  row->map_keyframes = map_keyframes_;
  row->map_last_keyframe = map_last_keyframe_;
  row->map_name = map_name_;
  if (!quality_) return;
  const QualityResult r = quality_->Evaluate(cam_from_world);
  row->evaluated = true;
  row->quality = r.quality;
  row->levels = r.levels;
  row->visible_points = r.visible_points;
  row->s0_max = quality_->s0_max();
}

SnapshotSeries::SnapshotSeries(const std::string& dir, QualityOptions options) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir, "", "", "not a directory of snapshots");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().extension() == ".amap") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw InputError(dir, "", "", "no *.amap snapshot in the directory");
  for (const std::string& f : files) {
    const Map map = ReadNativeMap(f);
    if (map.keyframes().empty()) throw InputError(f, "", "keyframes", "snapshot without keyframes");
    timestamp_t newest = std::numeric_limits<timestamp_t>::min();
    for (const auto& [id, kf] : map.keyframes()) {
      if (!kf.timestamp_ns) {
        throw InputError(f, "keyframe " + std::to_string(id), "timestamp",
                         "every keyframe needs a timestamp to order the snapshots in time");
      }
      newest = std::max(newest, *kf.timestamp_ns);
    }
    Entry e;
    e.newest_keyframe_ns = newest;
    e.quality = std::make_unique<LiveQuality>(options);
    e.quality->Update(map, fs::path(f).filename().string());
    entries_.push_back(std::move(e));
  }
  std::stable_sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
    return a.newest_keyframe_ns < b.newest_keyframe_ns;
  });
}

const LiveQuality* SnapshotSeries::At(timestamp_t t) const {
  const LiveQuality* best = nullptr;
  for (const Entry& e : entries_) {
    if (e.newest_keyframe_ns < t) best = e.quality.get();
  }
  return best;
}

void WriteQualityTraceCsv(const std::string& path, const std::vector<QualityTraceRow>& rows) {
  std::ostringstream s;
  s << "id,timestamp_s,state,attempted,tracked,evaluated,quality,q0,q1,q2,q3,visible_points,"
       "s0_max,map_keyframes,map_last_keyframe,map\n";
  for (const auto& r : rows) {
    s << r.id << ",";
    if (r.has_timestamp) s << std::fixed << std::setprecision(9) << NsToSeconds(r.timestamp_ns);
    s << std::defaultfloat << std::setprecision(10) << "," << r.state << ",";
    if (r.attempted >= 0) s << r.attempted;
    s << ",";
    if (r.tracked >= 0) s << r.tracked;
    s << "," << (r.evaluated ? 1 : 0) << ",";
    if (r.evaluated) {
      s << r.quality;
      for (size_t l = 0; l < 4; ++l) {
        s << ",";
        if (l < r.levels.size()) s << r.levels[l];
      }
      s << "," << r.visible_points << "," << r.s0_max;
    } else {
      s << ",,,,,,";
    }
    s << "," << r.map_keyframes << ",";
    if (r.map_last_keyframe != kInvalidKeyframeId) s << r.map_last_keyframe;
    s << "," << r.map_name << "\n";
  }
  WriteFileAtomically(path, s.str());
}

namespace {

// argv[1] = trace CSV, argv[2] = PNG, argv[3] = title.
const char* kPlotScript = R"PY(
import csv, os, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
rows = list(csv.DictReader(open(sys.argv[1])))
use_t = all(r["timestamp_s"] != "" for r in rows)
x = [float(r["timestamp_s"]) if use_t else float(r["id"]) for r in rows]
x0 = x[0] if x else 0.0
x = [v - x0 for v in x] if use_t else x
has_state = any(r["state"] for r in rows)
has_ratio = any(r["attempted"] not in ("", "0") for r in rows)
fig, ax = plt.subplots(2, 1, figsize=(13.5, 6.5), sharex=True,
                       gridspec_kw={"height_ratios": [3, 1.4]})
colors = {"good": "#d8f0d8", "poor": "#fbeec1", "lost": "#f6c6c6", "not_initialised": "#e4e4e4"}
if has_state and len(x) > 1:
    step = [x[i + 1] - x[i] for i in range(len(x) - 1)]
    for i, r in enumerate(rows):
        w = step[min(i, len(step) - 1)]
        ax[0].axvspan(x[i] - w / 2, x[i] + w / 2, color=colors.get(r["state"], "white"), lw=0)
    from matplotlib.patches import Patch
    handles = [Patch(color=c, label=s) for s, c in colors.items() if any(r["state"] == s for r in rows)]
else:
    handles = []
def series(key):
    return [float(r[key]) if r["evaluated"] == "1" and r[key] != "" else float("nan") for r in rows]
for l, c in zip(range(4), ["#9ecae1", "#6baed6", "#3182bd", "#08519c"]):
    ax[0].plot(x, series("q%d" % l), "-", color=c, lw=0.8, label="q%d" % l)
ax[0].plot(x, series("quality"), "k.-", lw=1.6, ms=3, label="quality")
if has_ratio:
    ratio = [float(r["tracked"]) / float(r["attempted"]) if r["attempted"] not in ("", "0") else float("nan") for r in rows]
    ax[0].plot(x, ratio, "m--", lw=1.0, label="found / attempted (PTAM)")
ax[0].set_ylim(-0.02, 1.02)
ax[0].set_ylabel("localization quality")
h, l = ax[0].get_legend_handles_labels()
ax[0].legend(h + handles, l + [p.get_label() for p in handles], loc="upper left",
             bbox_to_anchor=(1.005, 1.0), fontsize=8)
ax[1].plot(x, series("visible_points"), "g-", label="visible map points")
if has_ratio:
    ax[1].plot(x, [float(r["tracked"]) if r["tracked"] != "" else float("nan") for r in rows], "m-", lw=0.8, label="tracked")
ax[1].set_ylabel("points")
ax[1].legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)
ax[1].set_xlabel("time [s]" if use_t else "pose id")
fig.suptitle(sys.argv[3])
fig.tight_layout()
fig.savefig(sys.argv[2] + ".tmp.png", dpi=110)
os.replace(sys.argv[2] + ".tmp.png", sys.argv[2])
)PY";

std::string Quote(const std::string& x) {
  std::string q = "'";
  for (char c : x) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace

void PlotQualityTrace(const std::vector<QualityTraceRow>& rows, const std::string& png,
                      const std::string& title) {
  const std::string csv = png + ".data.csv";
  const std::string script = png + ".plot.py";
  WriteQualityTraceCsv(csv, rows);
  WriteFileAtomically(script, kPlotScript);
  const std::string cmd = "/usr/bin/python3 " + Quote(script) + " " + Quote(csv) + " " +
                          Quote(png) + " " + Quote(title) + " 1>&2";
  const int rc = std::system(cmd.c_str());
  std::error_code ec;
  fs::remove(script, ec);
  fs::remove(csv, ec);
  if (rc != 0) throw InputError(png, "", "plot", "matplotlib plot failed (/usr/bin/python3)");
}

QualityTraceStats SummariseQualityTrace(const std::vector<QualityTraceRow>& rows) {
  QualityTraceStats s;
  s.rows = static_cast<int>(rows.size());
  std::map<std::string, std::pair<double, int>> by_state;
  double sum = 0;
  s.quality_min = std::numeric_limits<double>::infinity();
  s.quality_max = -std::numeric_limits<double>::infinity();
  std::vector<double> qs, ratios;
  for (const auto& r : rows) {
    if (!r.evaluated) continue;
    ++s.evaluated;
    sum += r.quality;
    s.quality_min = std::min(s.quality_min, r.quality);
    s.quality_max = std::max(s.quality_max, r.quality);
    if (!r.state.empty()) {
      by_state[r.state].first += r.quality;
      ++by_state[r.state].second;
    }
    if (r.attempted > 0 && r.tracked >= 0) {
      qs.push_back(r.quality);
      ratios.push_back(static_cast<double>(r.tracked) / r.attempted);
    }
  }
  if (s.evaluated == 0) {
    s.quality_min = s.quality_max = std::numeric_limits<double>::quiet_NaN();
    s.quality_mean = std::numeric_limits<double>::quiet_NaN();
  } else {
    s.quality_mean = sum / s.evaluated;
  }
  for (const auto& [state, v] : by_state) s.mean_by_state.push_back({state, v.first / v.second});
  s.corr_rows = static_cast<int>(qs.size());
  s.corr_quality_tracked_ratio = std::numeric_limits<double>::quiet_NaN();
  if (qs.size() >= 3) {
    const double n = static_cast<double>(qs.size());
    double mq = 0, mr = 0;
    for (size_t i = 0; i < qs.size(); ++i) {
      mq += qs[i] / n;
      mr += ratios[i] / n;
    }
    double sqr = 0, sqq = 0, srr = 0;
    for (size_t i = 0; i < qs.size(); ++i) {
      sqr += (qs[i] - mq) * (ratios[i] - mr);
      sqq += (qs[i] - mq) * (qs[i] - mq);
      srr += (ratios[i] - mr) * (ratios[i] - mr);
    }
    if (sqq > 0 && srr > 0) s.corr_quality_tracked_ratio = sqr / std::sqrt(sqq * srr);
  }
  return s;
}

}  // namespace amloc::slam
