// `amloc quality`: localization quality of query poses on a saved map
// (paper Sec. III, Eq. 1-9; see docs/measures.md).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/parse.h"
#include "amloc/core/timer.h"
#include "amloc/measures/localization_quality.h"
#include "amloc/slam/quality_trace.h"
#include "amloc/slam/sequence.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

namespace fs = std::filesystem;

struct QualityCliOptions {
  std::string map;
  std::string pose, poses;
  std::string reference_pose;
  std::optional<int64_t> reference_id;
  std::string s0_max;
  std::string alpha_cap;
  std::string recognition_model;
  std::optional<camera_t> camera;
  bool bins = false;
  bool json = false;
  int threads = 0;
  // Trajectory mode.
  std::string trajectory;
  std::string snapshots;
  std::string csv, plot, summary;
};

// `--trajectory FILE`: one quality per pose of a TUM / KITTI / pose CSV
// trajectory, on MAP or on the snapshot of --snapshots that existed at each
// pose's time; CSV, JSON summary and PNG plot.
void RunTrajectoryQuality(const QualityCliOptions& o, const QualityOptions& qo) {
  if (!o.pose.empty() || !o.poses.empty()) {
    throw InputError("--trajectory", "", "", "give --trajectory or --pose/--poses, not both");
  }
  if (!o.reference_pose.empty() || o.reference_id) {
    throw InputError("--trajectory", "", "",
                     "--reference-pose/--reference-id do not apply to --trajectory (s0_max comes "
                     "from the newest keyframe of the map used, or --s0-max)");
  }
  if (o.map.empty() == o.snapshots.empty()) {
    throw InputError("MAP/--snapshots", "", "", "give exactly one of MAP or --snapshots DIR");
  }
  if (o.bins) throw InputError("--bins", "", "", "--bins does not apply to --trajectory");
  slam::TrajectoryFormat format = slam::TrajectoryFormat::kTum;
  const std::vector<slam::TrajectoryRecord> poses = slam::ReadTrajectoryFile(o.trajectory, &format);
  Timer timer;
  std::unique_ptr<slam::SnapshotSeries> series;
  slam::LiveQuality single(qo);
  if (!o.snapshots.empty()) {
    for (const auto& r : poses) {
      if (!r.has_timestamp) {
        throw InputError(o.trajectory, "pose " + std::to_string(r.id), "timestamp",
                         "--snapshots needs a trajectory with timestamps (TUM)");
      }
    }
    series = std::make_unique<slam::SnapshotSeries>(o.snapshots, qo);
  } else {
    const Map map = LoadMap(o.map);
    if (map.points().empty()) throw InputError(o.map, "", "points", "the map has no points");
    if (map.keyframes().empty()) {
      throw InputError(o.map, "", "keyframes", "the map has no keyframes");
    }
    if (o.camera && !map.HasCamera(*o.camera)) {
      throw InputError("--camera", "", "camera",
                       "camera " + std::to_string(*o.camera) + " does not exist in " + o.map);
    }
    single.Update(map, o.map);
    if (!single.ready()) {
      throw InputError(o.map, "", "reference view",
                       "the newest keyframe sees no map point with a nonzero score (s0_max = 0); "
                       "give --s0-max");
    }
  }
  const double build_ms = timer.ElapsedMs();
  timer.Restart();
  std::vector<slam::QualityTraceRow> rows;
  rows.reserve(poses.size());
  for (const auto& p : poses) {
    slam::QualityTraceRow row;
    row.id = p.id;
    row.has_timestamp = p.has_timestamp;
    row.timestamp_ns = p.timestamp_ns;
    const slam::LiveQuality* lq = series ? series->At(p.timestamp_ns) : &single;
    if (lq) lq->Evaluate(p.world_from_cam.Inverse(), &row);
    rows.push_back(std::move(row));
  }
  LOG(INFO) << "quality: " << (series ? std::to_string(series->size()) + " snapshots" : o.map)
            << " built in " << build_ms << " ms, " << poses.size() << " poses in "
            << timer.ElapsedMs() << " ms";
  const slam::QualityTraceStats st = slam::SummariseQualityTrace(rows);
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  nlohmann::json j;
  j["trajectory"] = o.trajectory;
  j["trajectory_format"] = slam::TrajectoryFormatName(format);
  j["map"] = o.map.empty() ? nlohmann::json() : nlohmann::json(o.map);
  j["snapshots"] = o.snapshots.empty() ? nlohmann::json() : nlohmann::json(o.snapshots);
  j["poses"] = st.rows;
  j["poses_evaluated"] = st.evaluated;
  j["quality_mean"] = num(st.quality_mean);
  j["quality_min"] = num(st.quality_min);
  j["quality_max"] = num(st.quality_max);
  if (!o.csv.empty()) {
    slam::WriteQualityTraceCsv(o.csv, rows);
    j["csv"] = o.csv;
  }
  if (!o.plot.empty()) {
    auto tail2 = [](const std::string& path) {  // the last two path components
      const fs::path p = fs::path(path).lexically_normal();
      const fs::path leaf = p.has_filename() ? p : p.parent_path();
      return (leaf.parent_path().filename() / leaf.filename()).string();
    };
    char mean[32];
    std::snprintf(mean, sizeof(mean), "%.3f", st.quality_mean);
    const std::string title = tail2(o.trajectory) + " on " +
                              (o.map.empty() ? "the snapshots in " + tail2(o.snapshots)
                                             : tail2(o.map)) +
                              ": mean quality " + (std::isfinite(st.quality_mean) ? mean : "-");
    slam::PlotQualityTrace(rows, o.plot, title);
    j["plot"] = o.plot;
  }
  nlohmann::json arr = nlohmann::json::array();
  for (const auto& r : rows) {
    nlohmann::json p;
    p["id"] = r.id;
    p["timestamp_s"] = r.has_timestamp ? nlohmann::json(slam::NsToSeconds(r.timestamp_ns))
                                       : nlohmann::json();
    p["evaluated"] = r.evaluated;
    p["quality"] = r.evaluated ? nlohmann::json(r.quality) : nlohmann::json();
    p["levels"] = r.levels;
    p["visible_points"] = r.visible_points;
    p["map"] = r.map_name;
    p["map_keyframes"] = r.map_keyframes;
    arr.push_back(p);
  }
  nlohmann::json full = j;
  full["per_pose"] = arr;
  if (!o.summary.empty()) WriteJsonFile(o.summary, full);
  if (o.json) {
    PrintJson(full);
    return;
  }
  std::printf("%s (%s): %d poses, %d scored, quality mean %.4f min %.4f max %.4f\n",
              o.trajectory.c_str(), slam::TrajectoryFormatName(format).c_str(), st.rows,
              st.evaluated, st.quality_mean, st.quality_min, st.quality_max);
  std::printf("%8s %14s %9s %9s %9s %9s %9s %8s  %s\n", "id", "timestamp_s", "quality", "q0",
              "q1", "q2", "q3", "visible", "map");
  for (const auto& r : rows) {
    std::printf("%8lld %14.6f", static_cast<long long>(r.id),
                r.has_timestamp ? slam::NsToSeconds(r.timestamp_ns) : 0.0);
    if (r.evaluated) {
      std::printf(" %9.6f", r.quality);
      for (double v : r.levels) std::printf(" %9.6f", v);
      std::printf(" %8zu  %s\n", r.visible_points, r.map_name.c_str());
    } else {
      std::printf(" %9s  (no map at this time)\n", "-");
    }
  }
}

QualityOptions CommonQualityOptions(const QualityCliOptions& o) {
  QualityOptions qo;
  if (!o.alpha_cap.empty()) {
    qo.alpha_cap = ParseDouble(o.alpha_cap, {"--alpha-cap", ""}, "alpha_cap");
    if (*qo.alpha_cap < 0) throw InputError("--alpha-cap", "", "alpha_cap", "must be >= 0");
  }
  if (!o.s0_max.empty()) {
    qo.s0_max = ParseDouble(o.s0_max, {"--s0-max", ""}, "s0_max");
    if (!(*qo.s0_max > 0)) throw InputError("--s0-max", "", "s0_max", "must be > 0");
  }
  if (!o.recognition_model.empty()) {
    qo.recognition = RecognitionModel::FromJsonFile(o.recognition_model);
  }
  if (o.camera) qo.camera_id = *o.camera;
  return qo;
}

void RunQuality(const QualityCliOptions& o) {
  if (!o.trajectory.empty()) {
    RunTrajectoryQuality(o, CommonQualityOptions(o));
    return;
  }
  if (!o.snapshots.empty() || !o.csv.empty() || !o.plot.empty() || !o.summary.empty()) {
    throw InputError("--snapshots/--csv/--plot/--summary", "", "", "these need --trajectory");
  }
  if (o.map.empty()) throw InputError("MAP", "", "", "a map is required");
  const int num_reference = (!o.reference_pose.empty() ? 1 : 0) + (o.reference_id ? 1 : 0) +
                            (!o.s0_max.empty() ? 1 : 0);
  if (num_reference > 1) {
    throw InputError("--reference-pose/--reference-id/--s0-max", "", "",
                     "give at most one of --reference-pose, --reference-id, --s0-max");
  }
  const std::vector<PoseRecord> poses = PosesFromOptions(o.pose, o.poses);
  const QualityOptions qo = CommonQualityOptions(o);
  std::optional<Rigid3d> reference_world_from_cam;
  std::string reference_name = "the last keyframe";
  if (!o.reference_pose.empty()) {
    reference_world_from_cam = ParsePoseString(o.reference_pose, "--reference-pose");
    reference_name = "--reference-pose";
  }
  if (o.reference_id) {
    for (const PoseRecord& r : poses) {
      if (r.id == *o.reference_id) reference_world_from_cam = r.world_from_cam;
    }
    if (!reference_world_from_cam) {
      throw InputError("--reference-id", "", "reference_id",
                       "no pose with id " + std::to_string(*o.reference_id) +
                           " among the query poses");
    }
    reference_name = "pose id " + std::to_string(*o.reference_id);
  }

  const Map map = LoadMap(o.map);
  if (map.points().empty()) throw InputError(o.map, "", "points", "the map has no points");
  if (map.keyframes().empty()) {
    throw InputError(o.map, "", "keyframes", "the map has no keyframes");
  }
  if (o.camera && !map.HasCamera(*o.camera)) {
    throw InputError("--camera", "", "camera",
                     "camera " + std::to_string(*o.camera) + " does not exist in " + o.map);
  }
  Timer timer;
  LocalizationQuality lq(map, qo);
  const double build_ms = timer.ElapsedMs();
  if (reference_world_from_cam) lq.SetReference(reference_world_from_cam->Inverse());
  if (!(lq.s0_max() > 0)) {
    throw InputError(reference_name, "", "reference view",
                     "the reference view sees no map point with a nonzero score (s0_max = 0); "
                     "give another --reference-pose/--reference-id or --s0-max");
  }
  std::vector<Rigid3d> cams;
  cams.reserve(poses.size());
  for (const PoseRecord& r : poses) cams.push_back(r.world_from_cam.Inverse());
  timer.Restart();
  const std::vector<QualityResult> results = lq.EvaluateMany(cams, o.threads, o.bins);
  const double eval_ms = timer.ElapsedMs();
  LOG(INFO) << "quality: built in " << build_ms << " ms, " << poses.size() << " poses in "
            << eval_ms << " ms";
  const int B = qo.bins;
  if (o.json) {
    nlohmann::json j;
    j["alpha_cap"] = lq.alpha_cap();
    j["s0_max"] = lq.s0_max();
    nlohmann::json arr = nlohmann::json::array();
    for (size_t k = 0; k < results.size(); ++k) {
      const QualityResult& r = results[k];
      nlohmann::json p;
      p["id"] = poses[k].id;
      p["quality"] = r.quality;
      p["levels"] = r.levels;
      p["visible_points"] = r.visible_points;
      if (o.bins) {
        nlohmann::json rows = nlohmann::json::array();
        for (int row = 0; row < B; ++row) {
          rows.push_back(std::vector<double>(r.q_b.begin() + row * B,
                                             r.q_b.begin() + (row + 1) * B));
        }
        p["bins"] = rows;
      }
      arr.push_back(p);
    }
    j["poses"] = arr;
    PrintJson(j);
    return;
  }
  std::printf("alpha_cap %.6f rad   s0_max %.6f   (%zu points, camera %u)\n", lq.alpha_cap(),
              lq.s0_max(), lq.num_points(), lq.camera().id);
  std::printf("%8s %9s %9s %9s %9s %9s %8s\n", "id", "quality", "q0", "q1", "q2", "q3",
              "visible");
  for (size_t k = 0; k < results.size(); ++k) {
    const QualityResult& r = results[k];
    std::printf("%8lld %9.6f", static_cast<long long>(poses[k].id), r.quality);
    for (size_t l = 0; l < r.levels.size(); ++l) std::printf(" %9.6f", r.levels[l]);
    std::printf(" %8zu\n", r.visible_points);
    if (o.bins) {
      for (int row = 0; row < B; ++row) {
        std::printf("         ");
        for (int col = 0; col < B; ++col) std::printf(" %5.3f", r.q_b[row * B + col]);
        std::printf("\n");
      }
    }
  }
}

void Setup(CLI::App& app) {
  auto o = std::make_shared<QualityCliOptions>();
  auto* sub = app.add_subcommand(
      "quality",
      "Localization quality of query poses on a saved map (paper Sec. III).\n"
      "Prints, per pose, the quality in [0, 1], the pyramid levels q0..q3 and the number of\n"
      "visible map points. s0_max comes from the reference view: the last keyframe unless\n"
      "--reference-pose/--reference-id/--s0-max is given.\n"
      "Examples:\n"
      "  amloc quality room.amap --pose 0,0,1.2,0.5,-0.5,0.5,-0.5\n"
      "  amloc quality room.amap --poses grid.csv --threads 2 --json\n"
      "  amloc quality sparse/0 --poses grid.csv --reference-id 3 --bins\n"
      "  amloc quality room.amap --poses grid.csv --s0-max 2.5 --alpha-cap 0.1 \\\n"
      "      --recognition-model fitted.json\n"
      "Along a trajectory (TUM 'timestamp tx ty tz qx qy qz qw', KITTI 3x4 poses or pose\n"
      "CSV, world_from_cam in the map's world frame, e.g. `amloc slam`'s trajectory.txt):\n"
      "one quality per pose on MAP, or with --snapshots DIR on the snapshot whose newest\n"
      "keyframe is the last one older than the pose; s0_max from the newest keyframe of\n"
      "the map used.\n"
      "  amloc quality out/kitti/map.amap --trajectory out/kitti/trajectory.txt \\\n"
      "      --csv q.csv --summary q.json --plot q.png\n"
      "  amloc quality --snapshots out/kitti/snapshots --trajectory out/kitti/trajectory.txt "
      "--plot q.png");
  sub->add_option("MAP", o->map,
                  "Map: native snapshot, COLMAP model folder or BAL file (not with --snapshots)");
  AddPoseOptions(sub, &o->pose, &o->poses);
  sub->add_option("--reference-pose", o->reference_pose,
                  "Reference view world_from_cam tx,ty,tz,qw,qx,qy,qz for s0_max");
  sub->add_option("--reference-id", o->reference_id,
                  "Use the query pose with this id (from --poses) as the reference view");
  sub->add_option("--s0-max", o->s0_max, "Explicit s0_max (> 0) instead of a reference view");
  sub->add_option("--alpha-cap", o->alpha_cap,
                  "Explicit alpha_cap in radians (default: upper quartile of alpha_max)");
  sub->add_option("--recognition-model", o->recognition_model,
                  "JSON recognition model file (format amloc-recognition-model)");
  sub->add_option("--camera", o->camera, "Query camera id (default: the smallest id)");
  sub->add_flag("--bins", o->bins, "Also print the 8x8 grid of q_b per pose");
  sub->add_option("--threads", o->threads, "Worker threads (0 = all cores)")
      ->capture_default_str();
  sub->add_option("--trajectory", o->trajectory,
                  "Trajectory file (TUM, KITTI poses or pose CSV): one quality per pose");
  sub->add_option("--snapshots", o->snapshots,
                  "With --trajectory: directory of *.amap snapshots (amloc slam's "
                  "OUTDIR/snapshots); each pose is scored on the snapshot that existed at its time");
  sub->add_option("--csv", o->csv, "With --trajectory: per-pose CSV file");
  sub->add_option("--summary", o->summary, "With --trajectory: JSON file (summary + per pose)");
  sub->add_option("--plot", o->plot, "With --trajectory: PNG of quality over time");
  sub->add_flag("--json", o->json, "Print one JSON document on stdout");
  sub->callback([o] { RunQuality(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(quality, 30, amloc::cli::Setup);
