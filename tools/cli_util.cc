#include "cli_util.h"
#include "slam_output.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <filesystem>
#include <iostream>

#include <opencv2/core.hpp>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/slam/sequence.h"

namespace amloc::cli {

void PrintJson(const nlohmann::json& j) {
  std::cout << j.dump(2) << std::endl;
}

void WriteJsonFile(const std::string& path, const nlohmann::json& j) {
  WriteFileAtomically(path, j.dump(2) + "\n");
}

Map LoadMap(const std::string& path, MapFormat* detected) {
  MapFormat format;
  Map map = ReadMap(path, &format);
  LOG(INFO) << "read " << MapFormatName(format) << " map " << path << ": "
            << map.keyframes().size() << " keyframes, " << map.points().size()
            << " points";
  if (detected) *detected = format;
  return map;
}

void SaveMap(const Map& map, const std::string& path,
             const std::optional<std::string>& format_name) {
  const MapFormat format = OutputMapFormat(path, format_name);
  WriteMap(map, path, format);
  LOG(INFO) << "wrote " << MapFormatName(format) << " map " << path;
}

std::vector<PoseRecord> PosesFromOptions(const std::string& pose_text,
                                         const std::string& poses_file) {
  if (!pose_text.empty() && !poses_file.empty()) {
    throw InputError("--pose/--poses", "", "", "give either --pose or --poses, not both");
  }
  if (!pose_text.empty()) return {PoseRecord{0, ParsePoseString(pose_text, "--pose")}};
  if (!poses_file.empty()) return ReadPosesCsv(poses_file);
  throw InputError("--pose/--poses", "", "", "give --pose tx,ty,tz,qw,qx,qy,qz or --poses FILE");
}

nlohmann::json PoseToJson(const Rigid3d& p) {
  return {p.translation.x(), p.translation.y(), p.translation.z(),
          p.rotation.w(),    p.rotation.x(),    p.rotation.y(), p.rotation.z()};
}

void AddPoseOptions(CLI::App* sub, std::string* pose_text, std::string* poses_file) {
  sub->add_option("--pose", *pose_text,
                  "Query pose world_from_cam: tx,ty,tz,qw,qx,qy,qz (camera centre, "
                  "camera-to-world rotation)");
  sub->add_option("--poses", *poses_file,
                  "CSV of query poses with header id,tx,ty,tz,qw,qx,qy,qz (world_from_cam)");
}

SlamRunSetup PrepareSlamRun(const std::string& out_dir, const std::string& map_path,
                            const std::string& map_format, int num_features,
                            double init_baseline, int threads, int snapshot_every,
                            uint64_t seed) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw InputError(out_dir, "", "", "cannot create output directory: " + ec.message());
  SlamRunSetup r;
  r.map_path = map_path.empty() ? (fs::path(out_dir) / "map.amap").string() : map_path;
  if (!map_format.empty()) r.map_format = map_format;
  OutputMapFormat(r.map_path, r.map_format);  // validate before the long run
  cv::setNumThreads(threads <= 1 ? 0 : threads);
  r.options.orb.num_features = num_features;
  r.options.init_baseline_m = init_baseline;
  r.options.mapping_thread = threads >= 2;
  r.options.snapshot_every = snapshot_every;
  r.options.snapshot_dir = (fs::path(out_dir) / "snapshots").string();
  r.options.seed = seed;
  return r;
}

void WriteSlamOutputs(Map& map, const std::vector<slam::FrameLog>& logs,
                      const slam::SlamSummary& summary, const std::string& out_dir,
                      const std::string& map_path,
                      const std::optional<std::string>& map_format, const std::string& source,
                      const std::string& label, const std::string& input, nlohmann::json* j) {
  if (!summary.initialised || map.keyframes().empty()) {
    (*j)["map"] = nullptr;
    (*j)["trajectory"] = nullptr;
    LOG(WARNING) << input << ": " << summary.status << "; no map written";
    return;
  }
  map.metadata().source = source;
  map.UpdateReprojectionErrors();
  SaveMap(map, map_path, map_format);
  std::vector<slam::TimedPose> traj;
  for (const auto& l : logs) {
    if (l.has_pose) traj.push_back({l.timestamp_ns, l.cam_from_world.Inverse()});
  }
  const std::string traj_path = (std::filesystem::path(out_dir) / "trajectory.txt").string();
  slam::WriteTumTrajectory(
      traj_path, traj,
      {label + " trajectory: timestamp[s] tx ty tz qx qy qz qw (world_from_cam, world = "
               "first keyframe's camera frame)",
       std::string("metric_scale: ") + (summary.metric_scale ? "true" : "false")});
  (*j)["map"] = map_path;
  (*j)["trajectory"] = traj_path;
}

void WriteFramesCsv(const std::vector<slam::FrameLog>& logs,
                    const std::vector<slam::QualityTraceRow>* quality, const std::string& path) {
  if (quality && quality->size() != logs.size())
    throw std::logic_error("WriteFramesCsv: one quality row per frame log");
  std::ostringstream csv;
  csv << "index,timestamp_s,name,state,has_pose,tx,ty,tz,qw,qx,qy,qz,features,attempted,"
         "tracked,keyframe,relocalised,ms_features,ms_track,ms_mapping_inline,ms_total,cpu_ms_tracking,";
  if (quality) csv << "quality,q0,q1,q2,q3,quality_visible,quality_map_keyframe,";
  csv << "note\n";
  csv << std::setprecision(10);
  for (size_t li = 0; li < logs.size(); ++li) {
    const slam::FrameLog& l = logs[li];
    const Rigid3d w = l.cam_from_world.Inverse();
    csv << l.index << "," << std::fixed << std::setprecision(9) << slam::NsToSeconds(l.timestamp_ns)
        << std::defaultfloat << std::setprecision(10) << "," << l.name << ","
        << slam::TrackingStateName(l.state) << "," << (l.has_pose ? 1 : 0) << ",";
    if (l.has_pose) {
      csv << w.translation.x() << "," << w.translation.y() << "," << w.translation.z() << ","
          << w.rotation.w() << "," << w.rotation.x() << "," << w.rotation.y() << ","
          << w.rotation.z();
    } else {
      csv << ",,,,,,";
    }
    std::string note = l.note;
    std::replace(note.begin(), note.end(), ',', ';');
    csv << "," << l.num_features << "," << l.attempted << "," << l.tracked << ","
        << (l.keyframe ? 1 : 0) << "," << (l.relocalised ? 1 : 0) << "," << l.ms_features
        << "," << l.ms_track << "," << l.ms_mapping_inline << "," << l.ms_total << ","
        << l.cpu_ms_tracking << ",";
    if (quality) {
      const slam::QualityTraceRow& q = (*quality)[li];
      if (q.evaluated) {
        csv << q.quality;
        for (size_t k = 0; k < 4; ++k) csv << "," << (k < q.levels.size() ? q.levels[k] : 0.0);
        csv << "," << q.visible_points << ",";
      } else {
        csv << ",,,,,,";
      }
      if (q.map_last_keyframe != kInvalidKeyframeId) csv << q.map_last_keyframe;
      csv << ",";
    }
    csv << note << "\n";
  }
  WriteFileAtomically(path, csv.str());
}

void AddViewCarvingOptions(CLI::App* sub, ViewCarvingCli* o) {
  sub->add_flag("--view-carving", o->on,
                "Each keyframe also carves free the viewing cones of the Delaunay triangles "
                "between its mapped observations (in its image), up to their planes minus "
                "--view-carving-margin, where the triangle's image edges are at most "
                "--view-carving-max-edge and its depths within --view-carving-depth-ratio, and no "
                "map point lies in front of it (our addition; docs/planning.md, 'View carving')");
  sub->add_option("--view-carving-max-edge", o->max_edge,
                  "--view-carving: longest image edge of a triangle kept as seen surface (px)")
      ->capture_default_str();
  sub->add_option("--view-carving-depth-ratio", o->depth_ratio,
                  "--view-carving: largest ratio of a kept triangle's deepest to its nearest "
                  "point (camera depth)")
      ->capture_default_str();
  sub->add_option("--view-carving-margin", o->margin,
                  "--view-carving: free space ends this far before the triangle's plane (m, "
                  "camera depth)")
      ->capture_default_str();
}

void ApplyViewCarvingOptions(const ViewCarvingCli& o, OccupancyOptions* oo) {
  if (!(o.max_edge > 0) || !std::isfinite(o.max_edge))
    throw InputError("--view-carving-max-edge", "", "view-carving-max-edge",
                     "must be a length > 0 (pixels)");
  if (!(o.depth_ratio >= 1) || !std::isfinite(o.depth_ratio))
    throw InputError("--view-carving-depth-ratio", "", "view-carving-depth-ratio",
                     "must be a ratio >= 1");
  if (!(o.margin >= 0) || !std::isfinite(o.margin))
    throw InputError("--view-carving-margin", "", "view-carving-margin",
                     "must be a length >= 0 (m)");
  const ViewCarvingCli d;
  for (const auto& [name, changed] :
       {std::pair<const char*, bool>{"--view-carving-max-edge", o.max_edge != d.max_edge},
        {"--view-carving-depth-ratio", o.depth_ratio != d.depth_ratio},
        {"--view-carving-margin", o.margin != d.margin}})
    if (changed && !o.on)
      throw InputError(name, "", name + 2, "needs --view-carving (the carving it changes is off)");
  oo->view_carving = o.on;
  oo->view_carving_params.max_edge_px = o.max_edge;
  oo->view_carving_params.max_depth_ratio = o.depth_ratio;
  oo->view_carving_params.margin = o.margin;
}

std::vector<std::string> ApplyPreset(CLI::App* sub, const std::vector<PresetEntry>& entries) {
  std::vector<std::string> overridden;
  for (const PresetEntry& e : entries) {
    CLI::Option* opt = sub->get_option_no_throw(e.option);
    if (opt == nullptr)
      throw std::logic_error("preset names an option '" + e.option + "' that '" +
                             sub->get_name() + "' does not have");
    bool set = opt->count() > 0;
    for (const CLI::Option* ex : opt->get_excludes()) set = set || ex->count() > 0;
    if (set) {
      overridden.push_back(e.option);
      continue;
    }
    const bool flag = opt->get_expected_min() == 0;
    if (flag != e.value.empty())
      throw std::logic_error("preset entry '" + e.option + "': " +
                             (flag ? "a flag takes no value" : "the option needs a value"));
    opt->add_result(flag ? opt->get_flag_value(e.option, "") : e.value);
    opt->run_callback();
  }
  return overridden;
}

namespace {
std::string ShellWord(const std::string& w) {
  const bool plain = !w.empty() && std::all_of(w.begin(), w.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || std::strchr("-_./,:=+@%", c) != nullptr;
  });
  if (plain) return w;
  std::string q = "'";
  for (char c : w) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
}  // namespace

std::string CommandLineOf(const CLI::App& sub) {
  std::string line = "amloc " + sub.get_name();
  for (const CLI::Option* opt : sub.get_options()) {
    if (opt->count() == 0 || opt->get_name() == "--help") continue;
    if (opt->get_expected_min() == 0) {
      line += ' ' + opt->get_name();
      continue;
    }
    for (const std::string& v : opt->results()) line += ' ' + opt->get_name() + ' ' + ShellWord(v);
  }
  return line;
}

std::string PresetCommandLine(const std::vector<PresetEntry>& entries) {
  std::string line;
  for (const PresetEntry& e : entries) {
    if (!line.empty()) line += ' ';
    line += e.option;
    if (!e.value.empty()) line += ' ' + e.value;
  }
  return line;
}

}  // namespace amloc::cli
