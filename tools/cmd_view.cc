// `amloc view MAP ... -o view.html`: one self-contained HTML page with a 3D
// view of a map, candidate poses coloured by a score, a plan, a trajectory and
// an OctoMap (three.js from Debian's libjs-three inlined; no network).
// The scene options are shared with `amloc render-figure` (cmd_render_figure.cc).
#include <cstdio>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/viz/inputs.h"
#include "amloc/viz/viewer.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {

// The inputs both viz commands read (also used by cmd_render_figure.cc, which
// declares these three functions).
void AddSceneOptions(CLI::App* sub, std::string* map, viz::SceneInputs* in);
viz::VizScene LoadScene(const std::string& map_path, const viz::SceneInputs& inputs);
nlohmann::json SceneSummaryJson(const viz::VizScene& s);

void AddSceneOptions(CLI::App* sub, std::string* map, viz::SceneInputs* in) {
  sub->add_option("MAP", *map, "Native snapshot, COLMAP model folder or BAL file")->required();
  sub->add_option("--poses", in->poses_file,
                  "Candidate poses: CSV id,tx,ty,tz,qw,qx,qy,qz (world_from_cam)");
  sub->add_option("--scores", in->scores_file,
                  "Scores per pose id: CSV with an 'id' column, or `amloc criteria --json` "
                  "output (its poses are used when --poses is absent)");
  sub->add_option("--plan", in->plan_file, "`amloc plan --json` output");
  sub->add_option("--start", in->start_pose,
                  "Start of the planned path, world_from_cam tx,ty,tz,qw,qx,qy,qz (with --plan)");
  sub->add_option("--goal", in->goal_pose, "Goal pose to mark (with --plan)");
  sub->add_option("--trajectory", in->trajectory_file,
                  "Trajectory: TUM, KITTI or pose CSV (e.g. amloc slam's trajectory.txt)");
  sub->add_option("--octomap", in->octomap_file, "OctoMap .bt (amloc octomap)");
  sub->add_option("--score", in->score,
                  "Score that colours the poses: quality, likelihood (computed when not in "
                  "--scores), collision, goal_distance (plan) or any --scores column")
      ->capture_default_str();
  sub->add_option("--score-min", in->score_min, "Low end of the colour range (default: 0 for "
                  "quality/collision, else the minimum)");
  sub->add_option("--score-max", in->score_max, "High end of the colour range");
  sub->add_option("--colour-map", in->colour_map, "quality (red-yellow-green) or grey")
      ->check(CLI::IsMember({"quality", "grey"}))
      ->capture_default_str();
  sub->add_option("--frustum-depth", in->frustum_depth,
                  "Depth of the keyframe frustums (m); 0 = 4% of the scene diagonal")
      ->capture_default_str();
  sub->add_option("--max-cells", in->max_cells, "At most this many occupied cells")
      ->capture_default_str();
  sub->add_option("--seed", in->seed, "Seed of the likelihood's feature subset")
      ->capture_default_str();
  sub->add_option("--threads", in->num_threads, "Threads for the measures (<= 0: all)")
      ->capture_default_str();
}

viz::VizScene LoadScene(const std::string& map_path, const viz::SceneInputs& inputs) {
  const Map map = LoadMap(map_path);
  viz::SceneInputs in = inputs;
  in.map_source = map_path;
  return viz::AssembleScene(map, in);
}

nlohmann::json SceneSummaryJson(const viz::VizScene& s) {
  nlohmann::json j;
  j["points"] = s.points.size();
  j["keyframes"] = s.keyframes.size();
  j["poses"] = s.poses.size();
  j["plan"] = s.plan.has_value();
  j["plan_top"] = s.plan ? s.plan->top.size() : 0;
  j["trajectory"] = s.trajectory.size();
  j["occupied_cells"] = s.occupied_cells.size();
  j["score"] = s.score;
  j["score_min"] = s.score_min;
  j["score_max"] = s.score_max;
  return j;
}

namespace {

struct ViewCliOptions {
  std::string map;
  viz::SceneInputs scene;
  viz::ViewerOptions viewer;
  std::string out;
  bool json = false;
};

void Run(const ViewCliOptions& o) {
  const viz::VizScene scene = LoadScene(o.map, o.scene);
  viz::WriteViewerHtml(o.out, scene, o.viewer);
  nlohmann::json j = SceneSummaryJson(scene);
  j["output"] = o.out;
  if (o.json) {
    PrintJson(j);
  } else {
    std::printf("view of %s -> %s\n", o.map.c_str(), o.out.c_str());
    std::printf("  %zu points, %zu keyframes, %zu poses (score %s in [%.4g, %.4g]), %s, "
                "%zu trajectory poses, %zu occupied cells\n",
                scene.points.size(), scene.keyframes.size(), scene.poses.size(),
                scene.score.empty() ? "-" : scene.score.c_str(), scene.score_min,
                scene.score_max, scene.plan ? "a plan" : "no plan", scene.trajectory.size(),
                scene.occupied_cells.size());
  }
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "view", "A 3D view of a map, poses, plan, trajectory and OctoMap as one HTML file");
  sub->footer(
      "The page is self-contained (three.js and OrbitControls from Debian's libjs-three are\n"
      "inlined) and needs no network: open it in any browser. It shows the map points in\n"
      "their colours, keyframe frustums (blue), candidate poses coloured by --score (red 0,\n"
      "yellow 0.5, green 1 of the range) with a colour bar, the plan (chosen pose magenta,\n"
      "path from --start, top candidates), the trajectory (orange) and the occupied OctoMap\n"
      "cells (grey); the panel toggles each layer. See docs/viz.md.\n\n"
      "Examples:\n"
      "  amloc map synth --seed 1 -o room.amap && amloc octomap room.amap -o room.bt\n"
      "  amloc view room.amap --poses poses.csv --octomap room.bt -o view.html\n"
      "  amloc plan room.amap --pose P --goal G --json > plan.json\n"
      "  amloc view room.amap --plan plan.json --start P --goal G -o plan.html\n"
      "  amloc criteria room.amap --poses poses.csv --json > c.json\n"
      "  amloc view room.amap --scores c.json --score d_opt -o dopt.html");
  auto o = std::make_shared<ViewCliOptions>();
  AddSceneOptions(sub, &o->map, &o->scene);
  sub->add_option("-o,--out", o->out, "Output HTML file")->required();
  sub->add_option("--point-size", o->viewer.point_size_px, "Map point size (px)")
      ->capture_default_str();
  sub->add_option("--three-js", o->viewer.three_js, "three.js to inline")->capture_default_str();
  sub->add_option("--orbit-controls-js", o->viewer.orbit_controls_js,
                  "OrbitControls.js to inline")
      ->capture_default_str();
  sub->add_flag("--json", o->json, "Print a JSON summary on stdout");
  sub->callback([o] { Run(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(view, 90, amloc::cli::Setup);
