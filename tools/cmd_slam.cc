// `amloc slam`: the monocular SLAM front end on a real or synthetic sequence.
// `amloc slam-eval`: ATE / RPE of a TUM trajectory against ground truth, with
// an optional PNG plot.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/progress.h"
#include "amloc/core/timer.h"
#include "amloc/map/map_io.h"
#include "amloc/slam/evaluation.h"
#include "amloc/slam/quality_trace.h"
#include "amloc/slam/sequence.h"
#include "amloc/slam/slam_system.h"
#include "cli_util.h"
#include "slam_output.h"
#include "command.h"

namespace amloc::cli {
namespace {

namespace fs = std::filesystem;
using slam::FrameLog;
using slam::TrackingState;

struct SlamCliOptions {
  std::string input;
  std::string out_dir;
  std::string camera_file;
  double init_baseline = 0.0;
  int snapshot_every = 10;
  int64_t max_frames = 0;
  int threads = 2;
  std::string map_path;  // default OUTDIR/map.amap
  std::string map_format;
  double fps = 30.0;
  int num_features = 1500;
  uint64_t seed = 1;
  bool log_quality = false;
  bool json = false;
};

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(std::ceil(p * v.size())) - 1);
  return v[i];
}

double Mean(const std::vector<double>& v) {
  if (v.empty()) return 0;
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

void RunSlam(const SlamCliOptions& o) {
  Timer wall;
  if (o.threads < 1) throw InputError("--threads", "", "threads", "must be >= 1");
  if (o.snapshot_every < 0) throw InputError("--snapshot-every", "", "N", "must be >= 0");
  if (o.max_frames < 0) throw InputError("--max-frames", "", "N", "must be >= 0");
  if (!(o.init_baseline >= 0) || !std::isfinite(o.init_baseline)) {
    throw InputError("--init-baseline", "", "M", "must be a distance >= 0 (metres)");
  }
  if (o.num_features < 50) throw InputError("--features", "", "N", "must be >= 50");
  slam::SequenceOptions so;
  so.camera_file = o.camera_file;
  so.fps = o.fps;
  const slam::Sequence seq = slam::OpenSequence(o.input, so);
  LOG(INFO) << "sequence " << o.input << ": " << slam::SequenceFormatName(seq.format) << ", "
            << seq.frames.size() << " frames, camera " << CameraModelName(seq.camera.model) << " "
            << seq.camera.width << "x" << seq.camera.height << " from " << seq.camera_source;

  SlamRunSetup setup = PrepareSlamRun(o.out_dir, o.map_path, o.map_format, o.num_features,
                                      o.init_baseline, o.threads, o.snapshot_every, o.seed);
  const std::string& map_path = setup.map_path;
  const std::optional<std::string>& map_format = setup.map_format;
  slam::SlamOptions& opt = setup.options;
  std::vector<FrameLog> logs;
  slam::SlamSummary summary;
  std::vector<std::string> snapshots;
  Map map;
  int64_t skipped = 0;
  std::vector<std::string> skipped_names;
  // --log-quality: frame k is scored on the copy of the live map taken after
  // the newest keyframe frame before k (quality_trace.h).
  slam::LiveQuality live_quality;
  std::vector<slam::QualityTraceRow> quality_rows;
  std::vector<double> quality_build_ms, quality_eval_ms;
  {
    slam::SlamSystem system(seq.camera, opt);
    slam::FrameReader reader(seq);
    const int64_t total = o.max_frames > 0 && (seq.frames.empty() || o.max_frames < static_cast<int64_t>(seq.frames.size()))
                              ? o.max_frames
                              : static_cast<int64_t>(seq.frames.size());
    ProgressBar progress("slam", static_cast<size_t>(total > 0 ? total : 0));
    while (o.max_frames == 0 || static_cast<int64_t>(logs.size()) < o.max_frames) {
      auto frame = reader.Next();
      if (!frame) break;
      logs.push_back(system.ProcessFrame(frame->gray, frame->timestamp_ns, frame->index, frame->name));
      if (o.log_quality) {
        const FrameLog& l = logs.back();
        slam::QualityTraceRow row;
        row.id = l.index;
        row.has_timestamp = true;
        row.timestamp_ns = l.timestamp_ns;
        row.state = slam::TrackingStateName(l.state);
        row.attempted = l.attempted;
        row.tracked = l.tracked;
        Timer qt;
        if (l.has_pose) live_quality.Evaluate(l.cam_from_world, &row);
        if (row.evaluated) quality_eval_ms.push_back(qt.ElapsedMs());
        quality_rows.push_back(std::move(row));
        if (l.keyframe || l.initialised_here) {
          qt.Restart();
          live_quality.Update(system.MapCopy(), "live");
          quality_build_ms.push_back(qt.ElapsedMs());
        }
      }
      progress.Advance();
    }
    progress.Finish();
    system.Finish();
    summary = system.Summary();
    snapshots = system.SnapshotsWritten();
    map = system.MapCopy();
    skipped = reader.num_skipped();
    skipped_names = reader.skipped_names();
  }
  if (logs.empty()) {
    throw InputError(o.input, "", "", "no readable frame in the sequence");
  }

  // Per-frame log.
  WriteFramesCsv(logs, o.log_quality ? &quality_rows : nullptr,
                 (fs::path(o.out_dir) / "frames.csv").string());
  nlohmann::json j;
  j["input"] = o.input;
  j["format"] = slam::SequenceFormatName(seq.format);
  j["camera"] = {{"model", CameraModelName(seq.camera.model)},
                 {"width", seq.camera.width},
                 {"height", seq.camera.height},
                 {"params", seq.camera.params},
                 {"source", seq.camera_source}};
  j["frames_listed"] = seq.frames.size();
  j["frames_processed"] = logs.size();
  j["frames_skipped"] = skipped;
  j["skipped"] = skipped_names;
  j["status"] = summary.status;
  j["initialised"] = summary.initialised;
  j["init_reference_frame"] = summary.init_reference_frame;
  j["init_frame"] = summary.init_frame;
  j["init_median_parallax_deg"] = summary.init_median_parallax_deg;
  j["init_model"] = summary.initialised ? (summary.init_homography ? "homography" : "essential") : "";
  j["metric_scale"] = summary.metric_scale;
  j["frames_good"] = summary.frames_good;
  j["frames_poor"] = summary.frames_poor;
  j["frames_lost"] = summary.frames_lost;
  j["frames_not_initialised"] = summary.frames_not_initialised;
  const int64_t with_pose = summary.frames_good + summary.frames_poor;
  j["tracked_share"] = static_cast<double>(with_pose) / static_cast<double>(logs.size());
  j["relocalisations"] = summary.relocalisations;
  j["keyframes"] = summary.keyframes;
  j["points"] = summary.points;
  j["observations"] = summary.observations;
  j["points_culled"] = summary.points_culled;
  j["ba_runs"] = summary.ba_runs;
  j["ba_ms_mean"] = summary.ba_ms_mean;
  j["ba_cpu_ms_mean"] = summary.ba_cpu_ms_mean;
  j["mapping"] = opt.mapping_thread ? "thread" : "inline";
  std::vector<double> track_ms, total_ms, cpu_ms;
  for (const auto& l : logs) {
    track_ms.push_back(l.ms_features + l.ms_track);
    total_ms.push_back(l.ms_total);
    cpu_ms.push_back(l.cpu_ms_tracking);
  }
  j["cpu_ms_tracking_mean"] = Mean(cpu_ms);
  j["cpu_ms_tracking_p95"] = Percentile(cpu_ms, 0.95);
  j["ms_tracking_mean"] = Mean(track_ms);
  j["ms_tracking_p95"] = Percentile(track_ms, 0.95);
  j["ms_frame_mean"] = Mean(total_ms);
  j["ms_frame_p95"] = Percentile(total_ms, 0.95);
  j["frames_csv"] = (fs::path(o.out_dir) / "frames.csv").string();
  j["snapshots"] = snapshots.size();
  if (o.log_quality) {
    const slam::QualityTraceStats st = slam::SummariseQualityTrace(quality_rows);
    auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
    nlohmann::json q;
    q["map"] =
        "copy of the live map taken after the newest keyframe frame before each frame "
        "(with a mapping thread: what the mapper had finished then)";
    q["frames_scored"] = st.evaluated;
    q["quality_mean"] = num(st.quality_mean);
    q["quality_min"] = num(st.quality_min);
    q["quality_max"] = num(st.quality_max);
    nlohmann::json by_state = nlohmann::json::object();
    for (const auto& [state, mean] : st.mean_by_state) by_state[state] = mean;
    q["quality_mean_by_state"] = by_state;
    q["corr_quality_found_ratio"] = num(st.corr_quality_tracked_ratio);
    q["corr_frames"] = st.corr_rows;
    q["build_ms_mean"] = Mean(quality_build_ms);
    q["eval_ms_mean"] = Mean(quality_eval_ms);
    const std::string qcsv = (fs::path(o.out_dir) / "quality.csv").string();
    slam::WriteQualityTraceCsv(qcsv, quality_rows);
    q["csv"] = qcsv;
    if (st.evaluated > 0) {
      const std::string png = (fs::path(o.out_dir) / "quality.png").string();
      char title[256];
      std::snprintf(title, sizeof(title), "%s: localization quality on the live map (mean %.3f)",
                    fs::path(o.input).filename().string().c_str(), st.quality_mean);
      slam::PlotQualityTrace(quality_rows, png, title);
      q["plot"] = png;
    } else {
      q["plot"] = nullptr;
    }
    j["quality"] = q;
  }
  WriteSlamOutputs(map, logs, summary, o.out_dir, map_path, map_format, "amloc slam " + o.input,
                   "amloc slam", o.input, &j);
  j["wall_s"] = wall.ElapsedSeconds();
  WriteJsonFile((fs::path(o.out_dir) / "summary.json").string(), j);
  if (o.json) {
    PrintJson(j);
  } else {
    std::printf("%s: %s\n", o.input.c_str(), summary.status.c_str());
    std::printf("frames %zu (skipped %lld): good %lld, poor %lld, lost %lld, not initialised %lld\n",
                logs.size(), static_cast<long long>(skipped),
                static_cast<long long>(summary.frames_good), static_cast<long long>(summary.frames_poor),
                static_cast<long long>(summary.frames_lost),
                static_cast<long long>(summary.frames_not_initialised));
    std::printf("keyframes %lld, points %lld, snapshots %zu, relocalisations %lld\n",
                static_cast<long long>(summary.keyframes), static_cast<long long>(summary.points),
                snapshots.size(), static_cast<long long>(summary.relocalisations));
    std::printf("tracking %.1f ms/frame mean, %.1f ms p95; outputs in %s\n", Mean(track_ms),
                Percentile(track_ms, 0.95), o.out_dir.c_str());
  }
}

void SetupSlam(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "slam",
      "Monocular SLAM on a sequence: keyframe map, snapshots, trajectory\n"
      "INPUT is an EuRoC/ASL folder (mav0/cam0), a KITTI odometry folder (image_0/,\n"
      "times.txt, calib.txt), a folder with a TUM rgb.txt/images.txt list, a folder of\n"
      "images (needs --camera) or a video file (needs --camera).\n"
      "Writes into OUTDIR: map.amap (final map), snapshots/kf_NNNNNN.amap,\n"
      "trajectory.txt (TUM, world_from_cam), frames.csv (per-frame log), summary.json;\n"
      "with --log-quality also quality.csv and quality.png.\n"
      "Examples:\n"
      "  amloc slam ../shared/datasets/kitti-00-first200 -o out/kitti\n"
      "  amloc slam ../shared/datasets/ecd-slider-depth -o out/ecd --snapshot-every 5\n"
      "  amloc slam ../shared/datasets/kitti-00-first200 -o out/kitti --threads 1 --log-quality\n"
      "  amloc slam video.mp4 --camera cam.yaml -o out/video --init-baseline 0.5\n"
      "  amloc slam-eval out/kitti/trajectory.txt ../shared/datasets/kitti-00-first200/"
      "groundtruth_tum.txt --plot out/kitti/ate.png");
  auto o = std::make_shared<SlamCliOptions>();
  sub->add_option("INPUT", o->input, "Sequence folder, image list or video")->required();
  sub->add_option("-o,--out", o->out_dir, "Output directory")->required();
  sub->add_option("--camera", o->camera_file,
                  "Camera file: YAML (model/width/height/params, or EuRoC sensor.yaml keys) or "
                  "text 'fx fy cx cy [k1 k2 p1 p2 [k3]]' / KITTI calib.txt");
  sub->add_option("--init-baseline", o->init_baseline,
                  "Distance between the first two keyframes in metres (metric map); 0 = "
                  "arbitrary scale (median depth 1)");
  sub->add_option("--snapshot-every", o->snapshot_every,
                  "Write a native snapshot every N keyframes (0 = none)")->capture_default_str();
  sub->add_option("--max-frames", o->max_frames, "Stop after N frames (0 = all)");
  sub->add_option("--threads", o->threads,
                  "1 = everything on one thread, mapping inline (deterministic); >= 2 = local "
                  "BA on a mapping thread")->capture_default_str();
  sub->add_option("--map", o->map_path, "Final map path (default OUTDIR/map.amap)");
  sub->add_option("--format", o->map_format,
                  "Final map format: native, colmap-text, colmap-bin (default from --map)");
  sub->add_option("--fps", o->fps, "Frame rate for image folders and videos without timestamps")
      ->capture_default_str();
  sub->add_option("--features", o->num_features, "ORB features per frame")->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed for every RANSAC")->capture_default_str();
  sub->add_flag("--log-quality", o->log_quality,
                "Localization quality (paper Sec. III) of every tracked frame on a copy of the "
                "live map taken at the newest keyframe before it: columns in frames.csv, "
                "OUTDIR/quality.csv and quality.png");
  sub->add_flag("--json", o->json, "Print the summary as JSON on stdout");
  sub->callback([o] { RunSlam(*o); });
}

// --- slam-eval ---------------------------------------------------------------
struct EvalCliOptions {
  std::string trajectory, groundtruth;
  std::string alignment = "auto";
  double max_dt = 0.02;
  int rpe_delta = 1;
  std::string plot;
  bool json = false;
};

// Matplotlib script: argv[1] = CSV (t, ex, ey, ez, gx, gy, gz, err), argv[2] = PNG,
// argv[3] = title.
const char* kPlotScript = R"PY(
import sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
rows = [list(map(float, l.split(","))) for l in open(sys.argv[1]).read().split("\n")[1:] if l]
t = [r[0] - rows[0][0] for r in rows]
# Top view: the two axes with the largest extent of the ground truth.
ext = [max(r[4 + k] for r in rows) - min(r[4 + k] for r in rows) for k in range(3)]
a, b = sorted(sorted(range(3), key=lambda k: -ext[k])[:2])
names = "xyz"
fig, ax = plt.subplots(1, 2, figsize=(12, 5))
ax[0].plot([r[4 + a] for r in rows], [r[4 + b] for r in rows], "k-", label="ground truth")
ax[0].plot([r[1 + a] for r in rows], [r[1 + b] for r in rows], "r.-", ms=3, label="estimate (aligned)")
ax[0].set_xlabel(names[a] + " [m]"); ax[0].set_ylabel(names[b] + " [m]")
ax[0].axis("equal"); ax[0].legend(); ax[0].set_title("top view")
ax[1].plot(t, [r[7] for r in rows], "b-")
ax[1].set_xlabel("time [s]"); ax[1].set_ylabel("ATE [m]"); ax[1].set_title("position error")
fig.suptitle(sys.argv[3])
fig.tight_layout()
fig.savefig(sys.argv[2] + ".tmp.png", dpi=110)
import os
os.replace(sys.argv[2] + ".tmp.png", sys.argv[2])
)PY";

void WritePlot(const slam::TrajectoryErrors& e, const std::string& png, const std::string& title) {
  const std::string csv = png + ".data.csv";
  {
    std::ostringstream s;
    s << "t,ex,ey,ez,gx,gy,gz,err\n" << std::setprecision(12);
    for (size_t i = 0; i < e.ate.size(); ++i) {
      s << slam::NsToSeconds(e.timestamps[i]) << "," << e.estimated_aligned[i].x() << ","
        << e.estimated_aligned[i].y() << "," << e.estimated_aligned[i].z() << "," << e.truth[i].x()
        << "," << e.truth[i].y() << "," << e.truth[i].z() << "," << e.ate[i] << "\n";
    }
    WriteFileAtomically(csv, s.str());
  }
  const std::string script = png + ".plot.py";
  WriteFileAtomically(script, kPlotScript);
  auto quote = [](const std::string& x) {
    std::string q = "'";
    for (char c : x) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  };
  const std::string cmd = "/usr/bin/python3 " + quote(script) + " " + quote(csv) + " " +
                          quote(png) + " " + quote(title) + " 1>&2";
  const int rc = std::system(cmd.c_str());
  fs::remove(script);
  fs::remove(csv);
  if (rc != 0) throw InputError(png, "", "plot", "matplotlib plot failed (/usr/bin/python3)");
}

void RunEval(const EvalCliOptions& o) {
  bool metric = false;
  const auto est = slam::ReadTumTrajectory(o.trajectory, &metric);
  const auto gt = slam::ReadTumTrajectory(o.groundtruth);
  slam::EvalOptions eo;
  if (o.alignment == "sim3") {
    eo.with_scale = true;
  } else if (o.alignment == "se3") {
    eo.with_scale = false;
  } else if (o.alignment == "auto") {
    eo.with_scale = !metric;
  } else {
    throw InputError("--alignment", "", "alignment", "expected auto, sim3 or se3");
  }
  if (!(o.max_dt >= 0)) throw InputError("--max-dt", "", "seconds", "must be >= 0");
  if (o.rpe_delta < 1) throw InputError("--rpe-delta", "", "N", "must be >= 1");
  eo.max_dt_s = o.max_dt;
  eo.rpe_delta = o.rpe_delta;
  const auto e = slam::EvaluateTrajectory(est, gt, eo);
  nlohmann::json j;
  j["trajectory"] = o.trajectory;
  j["groundtruth"] = o.groundtruth;
  j["alignment"] = e.with_scale ? "sim3" : "se3";
  j["poses_estimated"] = e.num_estimated;
  j["poses_associated"] = e.num_poses;
  j["scale"] = e.alignment.scale;
  j["truth_length_m"] = e.truth_length_m;
  j["ate_rmse_m"] = e.ate_rmse;
  j["ate_mean_m"] = e.ate_mean;
  j["ate_median_m"] = e.ate_median;
  j["ate_max_m"] = e.ate_max;
  j["rpe_delta"] = o.rpe_delta;
  j["rpe_pairs"] = e.rpe_pairs;
  j["rpe_trans_rmse_m"] = e.rpe_trans_rmse;
  j["rpe_rot_rmse_deg"] = e.rpe_rot_rmse_deg;
  if (!o.plot.empty()) {
    char title[256];
    std::snprintf(title, sizeof(title), "%s: ATE RMSE %.3f m (%s, %d poses)",
                  fs::path(o.trajectory).parent_path().filename().string().c_str(), e.ate_rmse,
                  e.with_scale ? "Sim(3)" : "SE(3)", e.num_poses);
    WritePlot(e, o.plot, title);
    j["plot"] = o.plot;
  }
  if (o.json) {
    PrintJson(j);
  } else {
    std::printf("%d of %d poses associated, %s alignment (scale %.6g), truth path %.3f m\n",
                e.num_poses, e.num_estimated, e.with_scale ? "Sim(3)" : "SE(3)", e.alignment.scale,
                e.truth_length_m);
    std::printf("ATE  rmse %.4f m  mean %.4f m  median %.4f m  max %.4f m\n", e.ate_rmse,
                e.ate_mean, e.ate_median, e.ate_max);
    std::printf("RPE (delta %d)  trans rmse %.4f m  rot rmse %.4f deg\n", o.rpe_delta,
                e.rpe_trans_rmse, e.rpe_rot_rmse_deg);
  }
}

void SetupEval(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "slam-eval",
      "ATE (after Sim(3)/SE(3) Umeyama alignment) and RPE of a TUM trajectory\n"
      "Both files: 'timestamp[s] tx ty tz qx qy qz qw' (world_from_cam). The alignment\n"
      "is SE(3) when the trajectory says 'metric_scale: true' (amloc slam --init-baseline),\n"
      "Sim(3) otherwise, unless --alignment says.\n"
      "Examples:\n"
      "  amloc slam-eval out/kitti/trajectory.txt kitti-00-first200/groundtruth_tum.txt\n"
      "  amloc slam-eval out/ecd/trajectory.txt ecd-slider-depth/groundtruth.txt --plot ecd.png --json");
  auto o = std::make_shared<EvalCliOptions>();
  sub->add_option("TRAJECTORY", o->trajectory, "Estimated trajectory (TUM)")->required();
  sub->add_option("GROUNDTRUTH", o->groundtruth, "Ground truth (TUM)")->required();
  sub->add_option("--alignment", o->alignment, "auto, sim3 or se3")->capture_default_str();
  sub->add_option("--max-dt", o->max_dt, "Association tolerance for nearest ground truth (s)")
      ->capture_default_str();
  sub->add_option("--rpe-delta", o->rpe_delta, "RPE step in associated poses")->capture_default_str();
  sub->add_option("--plot", o->plot, "Write a PNG: top view and error over time");
  sub->add_flag("--json", o->json, "Print the result as JSON on stdout");
  sub->callback([o] { RunEval(*o); });
}

void Setup(CLI::App& app) {
  SetupSlam(app);
  SetupEval(app);
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(slam, 80, amloc::cli::Setup);
