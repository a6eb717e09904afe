// `amloc map info|convert|synth`: inspect, convert and generate maps.
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/core/timer.h"
#include "amloc/map/map_io.h"
#include "amloc/map/map_stats.h"
#include "amloc/map/synthetic.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

nlohmann::json Vec3(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// ---------------------------------------------------------------- info

struct InfoOptions {
  std::string map;
  bool json = false;
};

void RunInfo(const InfoOptions& o) {
  MapFormat format;
  const Map map = LoadMap(o.map, &format);
  const MapStats s = ComputeMapStats(map);
  if (o.json) {
    nlohmann::json j;
    j["map"] = o.map;
    j["format"] = MapFormatName(format);
    j["source"] = map.metadata().source;
    j["metric_scale"] = map.metadata().metric_scale;
    j["up"] = Vec3(map.metadata().up);
    j["num_cameras"] = s.num_cameras;
    j["num_keyframes"] = s.num_keyframes;
    j["num_points"] = s.num_points;
    j["num_observations"] = s.num_observations;
    j["num_unmapped_features"] = s.num_unmapped_features;
    j["bbox_min"] = Vec3(s.bbox_min);
    j["bbox_max"] = Vec3(s.bbox_max);
    j["mean_track_length"] = s.mean_track_length;
    j["reprojection_rmse_px"] = s.reprojection_rmse_px;
    j["reprojection_median_px"] = s.reprojection_median_px;
    j["reprojection_max_px"] = s.reprojection_max_px;
    j["num_observations_behind_camera"] = s.num_behind;
    nlohmann::json cams = nlohmann::json::array();
    for (const auto& [id, cam] : map.cameras()) {
      cams.push_back({{"id", id},
                      {"model", CameraModelName(cam.model)},
                      {"width", cam.width},
                      {"height", cam.height},
                      {"params", cam.params}});
    }
    j["cameras"] = cams;
    nlohmann::json kfs = nlohmann::json::array();
    for (const KeyframeStats& k : s.keyframes) {
      kfs.push_back({{"id", k.id},
                     {"name", k.name},
                     {"num_features", k.num_features},
                     {"num_mapped", k.num_mapped}});
    }
    j["keyframes"] = kfs;
    PrintJson(j);
    return;
  }
  std::printf("map               %s\n", o.map.c_str());
  std::printf("format            %s\n", MapFormatName(format).c_str());
  if (!map.metadata().source.empty()) {
    std::printf("source            %s\n", map.metadata().source.c_str());
  }
  std::printf("scale             %s\n", map.metadata().metric_scale ? "metric" : "arbitrary");
  std::printf("cameras           %zu\n", s.num_cameras);
  for (const auto& [id, cam] : map.cameras()) {
    std::printf("  camera %-8u %s %dx%d\n", id, CameraModelName(cam.model).c_str(), cam.width,
                cam.height);
  }
  std::printf("keyframes         %zu\n", s.num_keyframes);
  std::printf("points            %zu\n", s.num_points);
  std::printf("observations      %zu (mean track length %.3f)\n", s.num_observations,
              s.mean_track_length);
  std::printf("unmapped features %zu\n", s.num_unmapped_features);
  std::printf("bounding box      [%.3f, %.3f, %.3f] .. [%.3f, %.3f, %.3f]\n", s.bbox_min.x(),
              s.bbox_min.y(), s.bbox_min.z(), s.bbox_max.x(), s.bbox_max.y(), s.bbox_max.z());
  std::printf("reprojection      RMSE %.4f px, median %.4f px, max %.4f px", s.reprojection_rmse_px,
              s.reprojection_median_px, s.reprojection_max_px);
  if (s.num_behind > 0) std::printf(" (%zu observations behind their camera)", s.num_behind);
  std::printf("\n");
  std::printf("per keyframe      id, features, mapped (visible points), name\n");
  for (const KeyframeStats& k : s.keyframes) {
    std::printf("  %8u %8zu %8zu  %s\n", k.id, k.num_features, k.num_mapped, k.name.c_str());
  }
}

// ---------------------------------------------------------------- convert

struct ConvertOptions {
  std::string in, out, format;
  bool json = false;
};

void RunConvert(const ConvertOptions& o) {
  const std::optional<std::string> format_name =
      o.format.empty() ? std::nullopt : std::optional<std::string>(o.format);
  // Decide the output format before reading, so a bad OUT fails fast.
  const MapFormat out_format = OutputMapFormat(o.out, format_name);
  Timer t;
  MapFormat in_format;
  const Map map = LoadMap(o.in, &in_format);
  const double read_ms = t.ElapsedMs();
  t.Restart();
  WriteMap(map, o.out, out_format);
  const double write_ms = t.ElapsedMs();
  if (o.json) {
    nlohmann::json j;
    j["input"] = o.in;
    j["input_format"] = MapFormatName(in_format);
    j["output"] = o.out;
    j["output_format"] = MapFormatName(out_format);
    j["num_cameras"] = map.cameras().size();
    j["num_keyframes"] = map.keyframes().size();
    j["num_points"] = map.points().size();
    j["num_observations"] = map.NumObservations();
    j["num_unmapped_features"] = map.NumUnmappedFeatures();
    j["timing_ms"] = {{"read", read_ms}, {"write", write_ms}};
    PrintJson(j);
    return;
  }
  std::printf("%s (%s) -> %s (%s): %zu keyframes, %zu points, %zu observations\n", o.in.c_str(),
              MapFormatName(in_format).c_str(), o.out.c_str(), MapFormatName(out_format).c_str(),
              map.keyframes().size(), map.points().size(), map.NumObservations());
}

// ---------------------------------------------------------------- synth

struct SynthCliOptions {
  SynthOptions synth;
  std::string out, format, texture = "rich", room;
  bool json = false;
};

Eigen::Vector3d ParseRoom(const std::string& text) {
  const auto f = SplitDelimited(text, ',');
  if (f.size() != 3) {
    throw InputError("--room", "", "", "expected X,Y,Z (three sizes in metres), got '" + text + "'");
  }
  const ParseContext ctx{"--room", ""};
  Eigen::Vector3d v(ParseDouble(f[0], ctx, "X"), ParseDouble(f[1], ctx, "Y"),
                    ParseDouble(f[2], ctx, "Z"));
  if (!(v.minCoeff() > 0)) throw InputError("--room", "", "", "sizes must be positive");
  return v;
}

void RunSynth(const SynthCliOptions& o) {
  SynthOptions so = o.synth;
  so.texture = o.texture == "sparse" ? TextureDensity::kSparse : TextureDensity::kRich;
  if (!o.room.empty()) so.room_size = ParseRoom(o.room);
  so.keep_truth = false;
  const std::string why = so.Check();
  if (!why.empty()) throw InputError("amloc map synth", "", "", why);
  const std::optional<std::string> format_name =
      o.format.empty() ? std::nullopt : std::optional<std::string>(o.format);
  const MapFormat out_format = OutputMapFormat(o.out, format_name);
  Timer t;
  const SynthScene scene = SynthesizeRoom(so);
  const double synth_ms = t.ElapsedMs();
  t.Restart();
  WriteMap(scene.map, o.out, out_format);
  const double write_ms = t.ElapsedMs();
  const Map& map = scene.map;
  if (o.json) {
    nlohmann::json j;
    j["output"] = o.out;
    j["format"] = MapFormatName(out_format);
    j["seed"] = so.seed;
    j["texture"] = o.texture;
    j["room"] = Vec3(so.room_size);
    j["num_cameras"] = map.cameras().size();
    j["num_keyframes"] = map.keyframes().size();
    j["num_points"] = map.points().size();
    j["num_observations"] = map.NumObservations();
    j["num_unmapped_features"] = map.NumUnmappedFeatures();
    j["timing_ms"] = {{"synthesize", synth_ms}, {"write", write_ms}};
    PrintJson(j);
    return;
  }
  std::printf("wrote %s (%s): seed %llu, %zu keyframes, %zu points, %zu observations, %zu "
              "unmapped features\n",
              o.out.c_str(), MapFormatName(out_format).c_str(),
              static_cast<unsigned long long>(so.seed), map.keyframes().size(),
              map.points().size(), map.NumObservations(), map.NumUnmappedFeatures());
}

const char* kFormatHelp =
    "Output format: native, colmap-text or colmap-bin. Default: from OUT's name (" ".amap"
    " = native snapshot, no extension = COLMAP text folder)";

void Setup(CLI::App& app) {
  auto* map_cmd = app.add_subcommand(
      "map",
      "Inspect, convert and generate maps (native snapshots *.amap, COLMAP model folders in\n"
      "text or binary, BAL problems; the format of an input is detected from what it is).\n"
      "Map files store cam_from_world poses (COLMAP's convention).\n\n"
      "Examples:\n"
      "  amloc map synth --seed 1 -o room.amap\n"
      "  amloc map info room.amap --json\n"
      "  amloc map convert room.amap room_colmap\n"
      "  amloc map convert /data/sparse/0 model.amap");
  map_cmd->require_subcommand(1);

  // info
  auto info = std::make_shared<InfoOptions>();
  auto* info_cmd = map_cmd->add_subcommand(
      "info",
      "Summarise a map: detected format, counts, bounding box, mean track length,\n"
      "reprojection error statistics recomputed from the geometry, per-keyframe counts.\n\n"
      "Examples:\n"
      "  amloc map info room.amap\n"
      "  amloc map info /data/colmap/sparse/0 --json\n"
      "  amloc map info problem-49-7776-pre.txt");
  info_cmd->add_option("MAP", info->map, "Native snapshot, COLMAP model folder or BAL file")
      ->required();
  info_cmd->add_flag("--json", info->json, "Print one JSON document on stdout");
  info_cmd->callback([info] { RunInfo(*info); });

  // convert
  auto conv = std::make_shared<ConvertOptions>();
  auto* conv_cmd = map_cmd->add_subcommand(
      "convert",
      "Convert a map between formats. The input format is detected; the output format is\n"
      "--format, else OUT's name: *.amap writes a native snapshot, a path without an\n"
      "extension writes a COLMAP text folder. Output is written atomically. COLMAP output\n"
      "drops what COLMAP cannot store (pyramid levels, scale, orientation, timestamps,\n"
      "covariances, metadata).\n\n"
      "Examples:\n"
      "  amloc map convert sparse/0 map.amap\n"
      "  amloc map convert map.amap colmap_out\n"
      "  amloc map convert map.amap colmap_bin --format colmap-bin\n"
      "  amloc map convert problem-49-7776-pre.txt ladybug.amap");
  conv_cmd->add_option("IN", conv->in, "Input map (any format)")->required();
  conv_cmd->add_option("OUT", conv->out, "Output path")->required();
  conv_cmd->add_option("--format", conv->format, kFormatHelp)
      ->check(CLI::IsMember({"native", "colmap-text", "colmap-bin"}));
  conv_cmd->add_flag("--json", conv->json, "Print one JSON document on stdout");
  conv_cmd->callback([conv] { RunConvert(*conv); });

  // synth
  auto syn = std::make_shared<SynthCliOptions>();
  auto* syn_cmd = map_cmd->add_subcommand(
      "synth",
      "Generate a seeded synthetic room (walls, floor and ceiling with texture points seen\n"
      "by a few keyframes) and write it. The same seed gives the same map, bit for bit.\n\n"
      "Examples:\n"
      "  amloc map synth --seed 1 -o room.amap\n"
      "  amloc map synth --seed 3 --texture sparse --room 10,8,3 --keyframes 12 -o room\n"
      "  amloc map synth --seed 2 --pixel-noise 0.5 --pose-noise-t 0.02 --full-turn -o turn.amap");
  SynthOptions& so = syn->synth;
  syn_cmd->add_option("--seed", so.seed, "Scene seed")->capture_default_str();
  syn_cmd->add_option("-o,--output", syn->out, "Output path")->required();
  syn_cmd->add_option("--format", syn->format, kFormatHelp)
      ->check(CLI::IsMember({"native", "colmap-text", "colmap-bin"}));
  syn_cmd->add_option("--texture", syn->texture, "Wall texture density")
      ->check(CLI::IsMember({"sparse", "rich"}))
      ->capture_default_str();
  syn_cmd->add_option("--room", syn->room, "Room size X,Y,Z in metres (default 8,6,3)");
  syn_cmd->add_option("--keyframes", so.num_keyframes, "Number of keyframes")
      ->capture_default_str();
  syn_cmd->add_option("--points", so.num_landmarks,
                      "Exact number of texture landmarks sampled (0 = from the texture "
                      "density); only those seen by a keyframe are kept")
      ->capture_default_str();
  syn_cmd->add_option("--pixel-noise", so.pixel_noise, "Feature pixel noise sigma (px)")
      ->capture_default_str();
  syn_cmd->add_option("--point-noise", so.point_noise, "Map point position noise sigma (m)")
      ->capture_default_str();
  syn_cmd->add_option("--pose-noise-t", so.pose_noise_translation,
                      "Keyframe centre noise sigma (m)")
      ->capture_default_str();
  syn_cmd->add_option("--pose-noise-r", so.pose_noise_rotation,
                      "Keyframe rotation noise sigma (rad)")
      ->capture_default_str();
  syn_cmd->add_flag("--full-turn", so.full_turn,
                    "Keyframes on a circle turning a full 360 degrees");
  syn_cmd->add_flag("--json", syn->json, "Print one JSON document on stdout");
  syn_cmd->callback([syn] { RunSynth(*syn); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(map, 20, amloc::cli::Setup);
