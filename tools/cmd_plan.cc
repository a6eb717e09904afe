// `amloc plan MAP --pose P --goal G`: one planning cycle of the paper's
// planner (Sec. V, Fig. 6) on a saved map: which pose to fly to next, in which
// mode, and why.
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/timer.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/planning/planner.h"
#include "amloc/planning/quality_source.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

struct PlanCliOptions {
  std::string map, pose, goal, octomap;
  std::string mode = "auto";
  std::string refine = "none";
  std::string quality_source = "paper";
  double resolution = 0.1;
  bool free_subcells = false;
  bool view_carving = false;
  double radius = 0.3;
  int top = 5;
  int threads = 0;
  uint64_t seed = 1;
  PlannerOptions planner;
  bool json = false;
  bool explain = false;
};

nlohmann::json CandidateJson(const PlanCandidate& c) {
  nlohmann::json j;
  j["pose"] = PoseToJson(c.world_from_cam);
  auto num = [](double v) { return v < 0 ? nlohmann::json(nullptr) : nlohmann::json(v); };
  j["quality"] = num(c.quality);
  j["likelihood"] = num(c.likelihood);
  j["collision"] = num(c.collision);
  j["goal_distance"] = c.goal_distance;
  j["keyframe_id"] =
      c.keyframe_id == kInvalidKeyframeId ? nlohmann::json(nullptr) : nlohmann::json(c.keyframe_id);
  j["rejection"] = c.rejection.empty() ? nlohmann::json(nullptr) : nlohmann::json(c.rejection);
  return j;
}

void Explain(const PlanResult& r, FILE* out) {
  // Counts per reason (the text up to the first number), then every line.
  std::map<std::string, size_t> counts;
  for (const auto& c : r.rejected) {
    const size_t cut = c.rejection.find_first_of("0123456789");
    std::string key = c.rejection.substr(0, cut);
    while (!key.empty() && (key.back() == ' ' || key.back() == ':')) key.pop_back();
    ++counts[key];
  }
  std::fprintf(out, "rejected candidates: %zu\n", r.rejected.size());
  for (const auto& [k, n] : counts) std::fprintf(out, "  %6zu  %s\n", n, k.c_str());
  for (const auto& c : r.rejected) {
    const auto& s = c.state;
    if (c.keyframe_id != kInvalidKeyframeId) {
      std::fprintf(out, "keyframe %u", c.keyframe_id);
    }
    std::fprintf(out, " x=%.3f y=%.3f z=%.3f yaw=%.3f: %s\n", s[0], s[1], s[2], s[3],
                 c.rejection.c_str());
  }
}

void Run(const PlanCliOptions& o) {
  Timer total;
  const Map map = LoadMap(o.map);
  if (map.keyframes().empty()) {
    throw InputError(o.map, "", "keyframes", "the map has no keyframes: nothing to plan on");
  }
  if (map.points().empty()) {
    throw InputError(o.map, "", "points", "the map has no points: nothing to plan on");
  }
  const Rigid3d current = ParsePoseString(o.pose, "--pose");
  const Rigid3d goal = ParsePoseString(o.goal, "--goal");
  const auto mode = PlanModeFromName(o.mode);
  if (!mode) throw InputError("--mode", "", "", "expected auto, goal, explore, improve or avoid");
  const auto refine = RefineAlgorithmFromName(o.refine);
  if (!refine) {
    throw InputError("--refine", "", "", "expected none, cobyla, bobyqa, neldermead or sbplx");
  }
  const auto quality_source = QualitySourceFromName(o.quality_source);
  if (!quality_source) {
    throw InputError("--quality-source", "", "", "expected paper, d-opt, e-opt or t-opt");
  }

  OccupancyOptions oo;
  oo.resolution = o.resolution;
  oo.free_subcells = o.free_subcells;
  oo.view_carving = o.view_carving;
  oo.vehicle_radius = o.radius;
  oo.keyframe_free_radius = o.radius;
  if (!oo.Check().empty()) throw InputError("amloc plan", "", "", oo.Check());
  if (o.free_subcells && !o.octomap.empty())
    throw InputError("--free-subcells", "", "",
                     "needs the OctoMap built from the map: a .bt file (--octomap) keeps no "
                     "sub-cell masks");
  if (o.view_carving && !o.octomap.empty())
    throw InputError("--view-carving", "", "",
                     "carves while building the OctoMap from MAP: not with --octomap (a .bt "
                     "file is read as it is)");
  Timer t;
  OccupancyMap occ = o.octomap.empty() ? OccupancyMap::FromMap(map, oo)
                                       : OccupancyMap::ReadBinary(o.octomap, oo);
  const double octomap_ms = t.ElapsedMs();
  t.Restart();
  MeasuresEvaluatorOptions mo;
  mo.generation.seed = o.seed;
  const MeasuresEvaluator evaluator(map, mo);
  const double measures_ms = t.ElapsedMs();

  PlannerOptions po = o.planner;
  po.refine = *refine;
  po.quality_source = *quality_source;
  po.top_k = o.top;
  po.num_threads = o.threads;
  po.record_rejections = o.explain;
  const Planner planner(map, evaluator, occ, po);
  const PlanResult r = planner.Plan(current, goal, *mode);

  if (r.status == PlanStatus::kNoSafePose) {
    if (o.explain) Explain(r, stderr);
    std::fflush(stdout);
    std::fprintf(stderr, "amloc: plan: no safe pose (%s mode): %s\n",
                 PlanModeName(r.mode).c_str(), r.reason.c_str());
    throw Exit{4};
  }

  if (o.json) {
    nlohmann::json j;
    j["mode"] = PlanModeName(r.mode);
    j["pose"] = PoseToJson(r.world_from_cam);
    j["quality"] = r.quality;
    j["likelihood"] = r.likelihood;
    j["collision"] = r.collision;
    j["goal_distance"] = r.goal_distance;
    j["refined_gain"] = r.refined_gain;
    j["candidates_evaluated"] = r.candidates_evaluated;
    if (po.goal_space_exploration) {  // the keys only, unless asked for
      j["goal_space_cells"] = r.goal_space_cells;
      j["goal_space_points"] = r.goal_space_points;
    }
    j["time_ms"] = r.timings.total_ms;
    j["top"] = nlohmann::json::array();
    for (const auto& c : r.top) j["top"].push_back(CandidateJson(c));
    PrintJson(j);
    if (o.explain) Explain(r, stderr);
    return;
  }
  const auto& p = r.world_from_cam;
  std::printf("mode            %s%s\n", PlanModeName(r.mode).c_str(),
              r.status == PlanStatus::kGoalReached ? " (goal reached)" : "");
  std::printf("why             %s\n", r.reason.c_str());
  std::printf("pose            %s\n", FormatPoseString(p).c_str());
  std::printf("                (world_from_cam tx,ty,tz,qw,qx,qy,qz; yaw %.3f rad)\n", r.state[3]);
  std::printf("quality         %.4f (current %.4f)\n", r.quality, r.current_quality);
  std::printf("likelihood      %.4f\n", r.likelihood);
  std::printf("collision       %.4f (current %.4f)\n", r.collision, r.current_collision);
  std::printf("goal distance   %.4f m (current %.4f m)\n", r.goal_distance,
              r.current_goal_distance);
  std::printf("refined gain    %.6f (%s, %d evaluations)\n", r.refined_gain, o.refine.c_str(),
              r.refine_evaluations);
  std::printf("candidates      %zu evaluated, %zu trajectories checked\n",
              r.candidates_evaluated, r.trajectories_checked);
  const auto& tm = r.timings;
  std::printf("time            %.2f ms (collision %.2f, quality %.2f, likelihood %.2f, "
              "trajectory %.2f, refine %.2f); setup: octomap %.0f ms, measures %.0f ms\n",
              tm.total_ms, tm.collision_ms, tm.quality_ms, tm.likelihood_ms, tm.trajectory_ms,
              tm.refine_ms, octomap_ms, measures_ms);
  if (!r.top.empty()) std::printf("top candidates (rank order):\n");
  auto num = [](double v) {
    char buf[32];
    if (v < 0) return std::string("  n/a");
    std::snprintf(buf, sizeof(buf), "%.3f", v);
    return std::string(buf);
  };
  for (const auto& c : r.top) {
    std::printf("  x=%7.3f y=%7.3f z=%7.3f yaw=%6.3f  Q=%s L=%s C=%s d=%.3f%s%s\n", c.state[0],
                c.state[1], c.state[2], c.state[3], num(c.quality).c_str(),
                num(c.likelihood).c_str(), num(c.collision).c_str(), c.goal_distance,
                c.rejection.empty() ? "" : "  rejected: ", c.rejection.c_str());
  }
  if (o.explain) Explain(r, stdout);
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "plan", "One planning cycle on a saved map: where to fly next (paper Sec. V)");
  sub->footer(
      "Modes (paper Fig. 6): collision avoidance if the current collision probability is\n"
      "> 0.4 (back to the closest keyframe pose with collision < 0.3); localization\n"
      "improvement if the current quality is < 0.35 (closest keyframe pose with quality\n"
      "> 0.4 reachable with collision <= 0.4); goal striving (grid candidate closest to the\n"
      "goal with quality >= 0.35 and collision <= 0.4); strategic exploration when goal\n"
      "striving cannot reduce the distance safely (maximise the point generation likelihood\n"
      "of the potential points seen from the poorly localized part of the path to the\n"
      "goal). The grid: x, y, z steps 0.3 m up to 1.2 m, yaw steps 0.2 rad up to 0.6 rad\n"
      "around the current pose in the gravity-aligned frame (5,103 candidates). The\n"
      "chosen pose's straight trajectory is checked; on failure the next best is tried.\n"
      "Poses are world_from_cam tx,ty,tz,qw,qx,qy,qz. Exit codes: 0 a pose (or the goal is\n"
      "reached), 2 bad input (incl. a goal inside an obstacle or a current pose in\n"
      "occupied space), 4 no safe pose.\n\n"
      "Examples:\n"
      "  amloc plan room.amap --pose 0,0,1.2,0.5,-0.5,0.5,-0.5 --goal 3,0,1.2,0.5,-0.5,0.5,-0.5\n"
      "  amloc plan room.amap --pose ... --goal ... --octomap room.bt --refine cobyla --json\n"
      "  amloc plan room.amap --pose ... --goal ... --mode explore --explain");
  auto o = std::make_shared<PlanCliOptions>();
  sub->add_option("MAP", o->map, "Native snapshot, COLMAP model folder or BAL file")
      ->required();
  sub->add_option("--pose", o->pose, "Current pose world_from_cam tx,ty,tz,qw,qx,qy,qz")
      ->required();
  sub->add_option("--goal", o->goal, "Goal pose world_from_cam tx,ty,tz,qw,qx,qy,qz")
      ->required();
  sub->add_option("--mode", o->mode, "auto, goal, explore, improve or avoid")
      ->check(CLI::IsMember({"auto", "goal", "explore", "improve", "avoid"}))
      ->capture_default_str();
  sub->add_option("--octomap", o->octomap,
                  "Free space from this .bt file instead of building it from MAP");
  sub->add_option("--quality-source", o->quality_source,
                  "What the planner uses as localization quality: paper, or the calibrated d-opt, "
                  "e-opt, t-opt score of the pose's Fisher information (baselines, docs/planning.md)")
      ->check(CLI::IsMember({"paper", "d-opt", "e-opt", "t-opt"}))
      ->capture_default_str();
  sub->add_option("--refine", o->refine,
                  "NLopt refinement beyond the grid: none, cobyla, bobyqa, neldermead, sbplx")
      ->check(CLI::IsMember({"none", "cobyla", "bobyqa", "neldermead", "sbplx"}))
      ->capture_default_str();
  sub->add_option("--resolution", o->resolution, "OctoMap cell size when building (m)")
      ->capture_default_str();
  sub->add_flag("--free-subcells", o->free_subcells,
                "Check the sub-cells of free cells that no ray reached (docs/planning.md, "
                "'Occupancy'); builds the OctoMap from MAP, so not with --octomap");
  sub->add_flag("--view-carving", o->view_carving,
                "Also carve the viewing cones of the Delaunay triangles between each keyframe's "
                "observations (docs/planning.md, 'View carving'); builds the OctoMap from MAP, "
                "so not with --octomap");
  sub->add_option("--radius", o->radius, "Vehicle radius for collision (m)")
      ->capture_default_str();
  sub->add_option("--top", o->top, "Candidates listed in 'top'")->capture_default_str();
  PlannerOptions& p = o->planner;
  sub->add_option("--step", p.grid.step_xyz, "Grid position step (m)")->capture_default_str();
  sub->add_option("--range", p.grid.range_xyz, "Grid position range per axis (m)")
      ->capture_default_str();
  sub->add_option("--yaw-step", p.grid.step_yaw, "Grid yaw step (rad)")->capture_default_str();
  sub->add_option("--yaw-range", p.grid.range_yaw, "Grid yaw range (rad)")
      ->capture_default_str();
  sub->add_option("--min-quality", p.min_quality,
                  "q_min of goal striving, exploration and trajectories")
      ->capture_default_str();
  sub->add_option("--max-collision", p.max_collision,
                  "c_max of candidates and trajectories; above it at the current pose: avoidance")
      ->capture_default_str();
  sub->add_option("--avoid-collision", p.avoidance_collision,
                  "Collision avoidance targets need collision below this")
      ->capture_default_str();
  sub->add_option("--improve-quality", p.improvement_quality,
                  "Localization improvement targets need quality above this")
      ->capture_default_str();
  sub->add_option("--goal-tolerance", p.goal_tolerance, "Goal reached within this distance (m)")
      ->capture_default_str();
  sub->add_option("--refine-evaluations", p.refine_max_evaluations,
                  "Objective evaluations of the refinement")
      ->capture_default_str();
  sub->add_flag("--goal-space-exploration", p.goal_space_exploration,
                "Exploration near the goal whose collision ball touches unknown cells aims at "
                "the potential points behind those cells, then at views of them (our extension; "
                "docs/planning.md, 'Flight extensions')");
  sub->add_flag("--goal-space-corridor", p.goal_space_corridor,
                "With --goal-space-exploration: the unknown cells of every ball on the straight "
                "line from the pose to the goal");
  sub->add_option("--goal-space-distance", p.goal_space_distance,
                  "With --goal-space-exploration: the largest distance to the goal (m) at which "
                  "it acts")
      ->capture_default_str();
  sub->add_option("--threads", o->threads, "Threads (<= 0: all cores)")->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed of the likelihood's feature subset")
      ->capture_default_str();
  sub->add_flag("--json", o->json, "Print one JSON document on stdout");
  sub->add_flag("--explain", o->explain,
                "Print why each rejected candidate was rejected (stderr with --json)");
  sub->callback([o] { Run(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(plan, 71, amloc::cli::Setup);
