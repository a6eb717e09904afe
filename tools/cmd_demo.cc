// `amloc demo`: the main job on an embedded default. Generates a seeded
// synthetic room, writes it as a native snapshot, reads it back, validates it
// and summarises what the toolkit does with it.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/timer.h"
#include "amloc/map/map_io.h"
#include "amloc/map/map_stats.h"
#include "amloc/map/synthetic.h"
#include "amloc/measures/localization_quality.h"
#include "amloc/measures/point_generation.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/online/demo_flight.h"
#include "amloc/planning/evaluator.h"
#include "amloc/planning/planner.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

struct DemoOptions {
  uint64_t seed = 1;
  std::string out_dir = "amloc-demo";
  std::string texture = "rich";
  bool json = false;
};

void RunDemo(const DemoOptions& o) {
  namespace fs = std::filesystem;
  Timer total;
  SynthOptions so;
  so.seed = o.seed;
  so.texture = o.texture == "sparse" ? TextureDensity::kSparse : TextureDensity::kRich;
  so.pixel_noise = 0.5;
  so.keep_truth = false;
  Timer t;
  const SynthScene scene = SynthesizeRoom(so);
  const double synth_ms = t.ElapsedMs();

  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec) throw InputError(o.out_dir, "", "", "cannot create output directory: " + ec.message());
  const std::string snapshot = (fs::path(o.out_dir) / "room.amap").string();
  t.Restart();
  WriteMap(scene.map, snapshot, MapFormat::kNative);
  const double write_ms = t.ElapsedMs();
  t.Restart();
  MapFormat format;
  const Map map = ReadMap(snapshot, &format);
  const double read_ms = t.ElapsedMs();
  map.Validate(snapshot);
  const MapStats s = ComputeMapStats(map);

  // The measures (paper Sec. III, IV) along a yaw sweep from the middle
  // keyframe: turning away from the textured wall loses the map.
  t.Restart();
  const MeasuresEvaluator evaluator(map);
  const double measures_build_ms = t.ElapsedMs();
  const auto kf_it = std::next(map.keyframes().begin(), map.keyframes().size() / 2);
  const Rigid3d centre_world_from_cam = kf_it->second.cam_from_world.Inverse();
  const Eigen::Vector3d up = map.metadata().up;
  struct SweepRow {
    double yaw_deg, quality, likelihood;
    size_t visible;
  };
  std::vector<SweepRow> sweep;
  t.Restart();
  for (int deg = 0; deg <= 180; deg += 15) {
    Rigid3d world_from_cam = centre_world_from_cam;
    world_from_cam.rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(deg * M_PI / 180.0, up)) * world_from_cam.rotation;
    const Rigid3d cam_from_world = world_from_cam.Inverse();
    const QualityResult q = evaluator.quality().Evaluate(cam_from_world);
    sweep.push_back({double(deg), q.quality, evaluator.Likelihood(cam_from_world, nullptr),
                     q.visible_points});
  }
  const double sweep_ms = t.ElapsedMs();

  // One planning cycle (paper Sec. V): from the middle keyframe towards a goal
  // 1.5 m ahead and 1 m to the left, turned 90 degrees left.
  t.Restart();
  OccupancyOptions oo;
  const OccupancyMap occupancy = OccupancyMap::FromMap(map, oo, centre_world_from_cam);
  const Planner planner(map, evaluator, occupancy, PlannerOptions());
  Rigid3d goal = centre_world_from_cam;
  goal.translation += centre_world_from_cam.rotation * Eigen::Vector3d(-1.0, 0, 1.5);
  goal.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, up)) * goal.rotation;
  const PlanResult plan = planner.Plan(centre_world_from_cam, goal);
  const double plan_ms = t.ElapsedMs();

  nlohmann::json j;
  j["snapshot"] = snapshot;
  j["format"] = MapFormatName(format);
  j["seed"] = o.seed;
  j["texture"] = o.texture;
  j["num_cameras"] = s.num_cameras;
  j["num_keyframes"] = s.num_keyframes;
  j["num_points"] = s.num_points;
  j["num_observations"] = s.num_observations;
  j["num_unmapped_features"] = s.num_unmapped_features;
  j["mean_track_length"] = s.mean_track_length;
  j["reprojection_rmse_px"] = s.reprojection_rmse_px;
  j["alpha_cap"] = evaluator.quality().alpha_cap();
  j["s0_max"] = evaluator.quality().s0_max();
  j["potential_points"] = evaluator.NumPotentialPoints();
  j["yaw_sweep"] = nlohmann::json::array();
  for (const SweepRow& r : sweep) {
    j["yaw_sweep"].push_back({{"yaw_deg", r.yaw_deg},
                              {"quality", r.quality},
                              {"likelihood", r.likelihood},
                              {"visible_points", r.visible}});
  }
  j["plan"] = {{"status_ok", plan.status != PlanStatus::kNoSafePose},
               {"mode", PlanModeName(plan.mode)},
               {"reason", plan.reason},
               {"pose", PoseToJson(plan.world_from_cam)},
               {"quality", plan.quality},
               {"collision", plan.collision},
               {"goal_distance", plan.goal_distance},
               {"candidates_evaluated", plan.candidates_evaluated}};
  // A short simulated flight (paper Sec. V-VI): the built-in stairs world,
  // feature-level SLAM, the planner's modes, the pose controller.
  t.Restart();
  const std::string flight_dir = (fs::path(o.out_dir) / "flight").string();
  const online::FlightReport fr = online::RunDemoFlight(flight_dir, o.seed);
  const double flight_ms = t.ElapsedMs();
  j["flight"] = {{"world", "stairs"},
                 {"output", flight_dir},
                 {"success", fr.success},
                 {"end_reason", fr.end_reason},
                 {"goals_reached", fr.goals_reached},
                 {"goals_total", fr.goals_total},
                 {"duration_s", fr.duration_s},
                 {"collisions", fr.collisions},
                 {"localization_losses", fr.localization_losses},
                 {"exploration_entries", fr.exploration_entries},
                 {"map_keyframes", fr.map_keyframes},
                 {"map_points", fr.map_points}};
  if (fr.position_rmse_m) j["flight"]["position_rmse_m"] = *fr.position_rmse_m;
  if (fr.map_wall_rms_m) j["flight"]["map_wall_rms_m"] = *fr.map_wall_rms_m;
  j["timing_ms"] = {{"synthesize", synth_ms},     {"write", write_ms},
                    {"read", read_ms},            {"measures_build", measures_build_ms},
                    {"yaw_sweep", sweep_ms},      {"plan", plan_ms},
                    {"flight", flight_ms}};
  j["total_ms"] = total.ElapsedMs();
  const std::string results_path = (fs::path(o.out_dir) / "demo.json").string();
  WriteJsonFile(results_path, j);

  if (o.json) {
    PrintJson(j);
    return;
  }
  std::printf("amloc demo: a seeded synthetic room (seed %llu, %s texture)\n",
              static_cast<unsigned long long>(o.seed), o.texture.c_str());
  std::printf("  snapshot          %s (%s)\n", snapshot.c_str(), MapFormatName(format).c_str());
  std::printf("  cameras           %zu\n", s.num_cameras);
  std::printf("  keyframes         %zu\n", s.num_keyframes);
  std::printf("  points            %zu\n", s.num_points);
  std::printf("  observations      %zu (mean track length %.2f)\n", s.num_observations,
              s.mean_track_length);
  std::printf("  unmapped features %zu\n", s.num_unmapped_features);
  std::printf("  reprojection RMSE %.3f px (pixel noise 0.5 px)\n", s.reprojection_rmse_px);
  std::printf("\nLocalization quality and point generation likelihood (paper Sec. III, IV),\n"
              "turning left from keyframe %u (alpha_cap %.1f deg, s0_max %.3f, %zu potential points):\n",
              kf_it->first, evaluator.quality().alpha_cap() * 180 / M_PI,
              evaluator.quality().s0_max(), evaluator.NumPotentialPoints());
  std::printf("  %8s %8s %10s %8s\n", "yaw_deg", "quality", "likelihood", "visible");
  for (const SweepRow& r : sweep) {
    std::printf("  %8.0f %8.3f %10.2f %8zu%s\n", r.yaw_deg, r.quality, r.likelihood, r.visible,
                r.quality < 0.35 ? "  < 0.35: localization at risk" : "");
  }
  std::printf("\nOne planning cycle (paper Sec. V) towards a goal 1.5 m ahead, 1 m left, turned 90 deg:\n");
  if (plan.status == PlanStatus::kNoSafePose) {
    std::printf("  no safe pose: %s\n", plan.reason.c_str());
  } else {
    const auto& p = plan.world_from_cam;
    std::printf("  mode %s: %s\n", PlanModeName(plan.mode).c_str(), plan.reason.c_str());
    std::printf("  next pose %.2f,%.2f,%.2f (quality %.3f, collision %.3f, goal distance %.2f m,"
                " %zu candidates)\n",
                p.translation.x(), p.translation.y(), p.translation.z(), plan.quality,
                plan.collision, plan.goal_distance, plan.candidates_evaluated);
  }
  std::printf("\nA short simulated flight (paper Sec. V-VI, `amloc fly --world stairs`):\n");
  std::printf("  %s: %zu of %zu goals in %.1f s simulated (%s)\n",
              fr.success ? "succeeded" : "failed", fr.goals_reached, fr.goals_total,
              fr.duration_s, fr.end_reason.c_str());
  std::printf("  collisions %llu, localization losses %lld, exploration entries %lld,"
              " map %zu keyframes / %zu points",
              static_cast<unsigned long long>(fr.collisions),
              static_cast<long long>(fr.localization_losses),
              static_cast<long long>(fr.exploration_entries), fr.map_keyframes, fr.map_points);
  if (fr.position_rmse_m) std::printf(", position RMSE %.3f m", *fr.position_rmse_m);
  std::printf("\n  report, logs, plots %s/\n", flight_dir.c_str());
  std::printf("\n  timings           synthesize %.1f ms, write %.1f ms, read+validate %.1f ms,\n"
              "                    measures %.1f ms, sweep %.1f ms, plan %.1f ms, flight %.0f ms\n",
              synth_ms, write_ms, read_ms, measures_build_ms, sweep_ms, plan_ms, flight_ms);
  std::printf("  results           %s\n", results_path.c_str());
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "demo",
      "Main job on an embedded default (a seeded synthetic room), no data needed");
  sub->footer(
      "Generates a seeded synthetic room, writes it as a native snapshot, reads it back,\n"
      "validates and summarises it, scores the localization quality and point generation\n"
      "likelihood along a yaw sweep, runs one planning cycle, then flies a short simulated\n"
      "flight in the built-in stairs world (DIR/flight/). Results: DIR/demo.json.\n\n"
      "Examples:\n"
      "  amloc demo\n"
      "  amloc demo --seed 7 --texture sparse -o /tmp/demo --json");
  auto o = std::make_shared<DemoOptions>();
  sub->add_option("--seed", o->seed, "Scene seed")->capture_default_str();
  sub->add_option("-o,--output", o->out_dir, "Output directory")->capture_default_str();
  sub->add_option("--texture", o->texture, "Wall texture density")
      ->check(CLI::IsMember({"sparse", "rich"}))
      ->capture_default_str();
  sub->add_flag("--json", o->json, "Print one JSON document on stdout");
  sub->callback([o] { RunDemo(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(demo, 10, amloc::cli::Setup);
