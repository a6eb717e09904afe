// `amloc octomap MAP -o MAP.bt`: the free-space OctoMap of a snapshot (rays
// from every keyframe centre to the points it observes, plus the initial free
// cuboid around the start pose), written in OctoMap's binary format (viewable
// in octovis), with its statistics.
#include <cstdio>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/core/timer.h"
#include "amloc/occupancy/occupancy_map.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

struct OctomapCliOptions {
  std::string map;
  std::string out;
  double resolution = 0.1;
  double max_range = -1.0;
  std::string free_size = "1.2,1.6,2";
  bool no_initial_free = false;
  double keyframe_free_radius = 0.3;
  std::string start_pose;
  ViewCarvingCli view_carving;
  bool json = false;
};

Eigen::Vector3d ParseSize(const std::string& text) {
  const auto f = SplitDelimited(text, ',');
  if (f.size() != 3) {
    throw InputError("--free-size", "", "", "expected FORWARD,SIDEWAYS,UP in metres, got '" + text + "'");
  }
  const ParseContext ctx{"--free-size", ""};
  const Eigen::Vector3d v(ParseDouble(f[0], ctx, "FORWARD"), ParseDouble(f[1], ctx, "SIDEWAYS"),
                          ParseDouble(f[2], ctx, "UP"));
  if (!(v.minCoeff() >= 0)) throw InputError("--free-size", "", "", "sizes must be >= 0");
  return v;
}

nlohmann::json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

void Run(const OctomapCliOptions& o) {
  const Map map = LoadMap(o.map);
  if (map.keyframes().empty()) {
    throw InputError(o.map, "", "keyframes", "the map has no keyframes: no rays to insert");
  }
  OccupancyOptions oo;
  oo.resolution = o.resolution;
  oo.max_range = o.max_range;
  oo.initial_free_space = !o.no_initial_free;
  oo.initial_free_size = ParseSize(o.free_size);
  oo.keyframe_free_radius = o.keyframe_free_radius;
  ApplyViewCarvingOptions(o.view_carving, &oo);
  const std::string problems = oo.Check();
  if (!problems.empty()) throw InputError("amloc octomap", "", "", problems);
  std::optional<Rigid3d> start;
  if (!o.start_pose.empty()) start = ParsePoseString(o.start_pose, "--start-pose");
  Timer t;
  const OccupancyMap occ = OccupancyMap::FromMap(map, oo, start);
  const double build_ms = t.ElapsedMs();
  if (!o.out.empty()) occ.WriteBinary(o.out);
  const OccupancyStats s = occ.Stats();
  nlohmann::json j;
  j["output"] = o.out.empty() ? nlohmann::json(nullptr) : nlohmann::json(o.out);
  j["resolution"] = s.resolution;
  j["num_nodes"] = s.num_nodes;
  j["num_leaves"] = s.num_leaves;
  j["occupied_leaves"] = s.num_occupied_leaves;
  j["free_leaves"] = s.num_free_leaves;
  j["occupied_volume_m3"] = s.occupied_volume;
  j["free_volume_m3"] = s.free_volume;
  j["memory_bytes"] = s.memory_bytes;
  j["bbox_min"] = Vec(s.bbox_min);
  j["bbox_max"] = Vec(s.bbox_max);
  j["keyframes"] = s.num_keyframes_inserted;
  j["rays"] = s.num_rays_inserted;
  j["view_triangles"] = s.num_view_triangles;
  j["view_occluded_triangles"] = s.num_view_occluded_triangles;
  j["view_carved_cells"] = s.num_view_carved_cells;
  j["build_ms"] = build_ms;
  if (o.json) {
    PrintJson(j);
    return;
  }
  std::printf("octomap of %s%s%s\n", o.map.c_str(), o.out.empty() ? "" : " -> ",
              o.out.c_str());
  std::printf("  resolution      %.3f m\n", s.resolution);
  std::printf("  keyframes/rays  %zu / %zu\n", s.num_keyframes_inserted, s.num_rays_inserted);
  if (o.view_carving.on)
    std::printf("  view carving    %zu triangles (%zu more dropped: a point in front), %zu cells\n",
                s.num_view_triangles, s.num_view_occluded_triangles, s.num_view_carved_cells);
  std::printf("  nodes / leaves  %zu / %zu (%zu occupied, %zu free)\n", s.num_nodes,
              s.num_leaves, s.num_occupied_leaves, s.num_free_leaves);
  std::printf("  volume          %.3f m^3 occupied, %.3f m^3 free\n", s.occupied_volume,
              s.free_volume);
  std::printf("  bbox            [%.2f %.2f %.2f] - [%.2f %.2f %.2f]\n", s.bbox_min.x(),
              s.bbox_min.y(), s.bbox_min.z(), s.bbox_max.x(), s.bbox_max.y(), s.bbox_max.z());
  std::printf("  memory          %zu bytes\n", s.memory_bytes);
  std::printf("  build time      %.1f ms\n", build_ms);
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "octomap", "Free-space OctoMap of a map snapshot (keyframe rays), written as .bt");
  sub->footer(
      "Every keyframe casts rays from its centre to the points it observes: traversed cells\n"
      "become free, end cells occupied (OctoMap's sensor model, p_hit 0.7, p_miss 0.4).\n"
      "Cells in a cuboid around the start pose (forward x sideways x up, default 1.2 x 1.6\n"
      "x 2 m, the paper's initial free space) are set free, and so is a ball around every\n"
      "keyframe centre (the vehicle was there). The start pose is the first keyframe's\n"
      "unless --start-pose is given. Unknown space counts as 0.5 in planning.\n\n"
      "Examples:\n"
      "  amloc octomap room.amap -o room.bt\n"
      "  amloc octomap room.amap -o room.bt --resolution 0.05 --json\n"
      "  amloc octomap /data/sparse/0 --no-initial-free --max-range 6");
  auto o = std::make_shared<OctomapCliOptions>();
  sub->add_option("MAP", o->map, "Native snapshot, COLMAP model folder or BAL file")
      ->required();
  sub->add_option("-o,--output", o->out, "Output .bt file (OctoMap binary); omitted: stats only");
  sub->add_option("--resolution", o->resolution, "Cell size (m)")->capture_default_str();
  sub->add_option("--max-range", o->max_range,
                  "Truncate rays longer than this (m; <= 0: no limit)")
      ->capture_default_str();
  sub->add_option("--free-size", o->free_size,
                  "Initial free cuboid FORWARD,SIDEWAYS,UP (m)")
      ->capture_default_str();
  sub->add_flag("--no-initial-free", o->no_initial_free, "Do not carve the initial free cuboid");
  sub->add_option("--keyframe-free-radius", o->keyframe_free_radius,
                  "Free ball around every keyframe centre, where the vehicle was (m; 0: none)")
      ->capture_default_str();
  sub->add_option("--start-pose", o->start_pose,
                  "Start pose world_from_cam tx,ty,tz,qw,qx,qy,qz (default: first keyframe)");
  AddViewCarvingOptions(sub, &o->view_carving);
  sub->add_flag("--json", o->json, "Print one JSON document on stdout");
  sub->callback([o] { Run(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(octomap, 70, amloc::cli::Setup);
