// `amloc likelihood`: point generation likelihood of query poses on a saved
// map (paper Sec. IV; see docs/measures.md).
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/timer.h"
#include "amloc/measures/point_generation.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

struct LikelihoodCliOptions {
  std::string map;
  std::string pose, poses;
  PointGenerationOptions gen;
  std::optional<camera_t> camera;
  bool json = false;
  int threads = 0;
};

void RunLikelihood(const LikelihoodCliOptions& o) {
  const std::vector<PoseRecord> poses = PosesFromOptions(o.pose, o.poses);
  PointGenerationOptions opt = o.gen;
  if (o.camera) opt.camera_id = *o.camera;
  if (opt.features_per_keyframe < 0) {
    throw InputError("--features-per-keyframe", "", "features_per_keyframe", "must be >= 0");
  }
  if (opt.reject_threshold < 0) {
    throw InputError("--reject-threshold", "", "reject_threshold", "must be >= 0");
  }
  if (opt.depth_bins < 1) throw InputError("--depth-bins", "", "depth_bins", "must be >= 1");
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
  const PotentialPointMap pm(map, opt);
  const double build_ms = timer.ElapsedMs();
  std::vector<Rigid3d> cams;
  cams.reserve(poses.size());
  for (const PoseRecord& r : poses) cams.push_back(r.world_from_cam.Inverse());
  timer.Restart();
  const std::vector<double> like = pm.LikelihoodMany(cams, o.threads);
  LOG(INFO) << "likelihood: " << pm.size() << " potential points built in " << build_ms
            << " ms, " << poses.size() << " poses in " << timer.ElapsedMs() << " ms";
  if (o.json) {
    nlohmann::json j;
    j["potential_points"] = pm.size();
    nlohmann::json arr = nlohmann::json::array();
    for (size_t k = 0; k < poses.size(); ++k) {
      arr.push_back({{"id", poses[k].id}, {"likelihood", like[k]}});
    }
    j["poses"] = arr;
    PrintJson(j);
    return;
  }
  const PointGenerationSummary& s = pm.summary();
  std::printf("potential points %zu  (keyframes %zu, unmapped features %zu, rejected %zu, "
              "selected %zu)\n",
              pm.size(), s.num_keyframes, s.num_unmapped_features, s.num_rejected_features,
              s.num_selected_features);
  std::printf("%8s %12s\n", "id", "likelihood");
  for (size_t k = 0; k < poses.size(); ++k) {
    std::printf("%8lld %12.6f\n", static_cast<long long>(poses[k].id), like[k]);
  }
}

void Setup(CLI::App& app) {
  auto o = std::make_shared<LikelihoodCliOptions>();
  auto* sub = app.add_subcommand(
      "likelihood",
      "Point generation likelihood of query poses on a saved map (paper Sec. IV): the\n"
      "expected usefulness of the new map points a pose would create from the keyframes'\n"
      "unmapped features. With --features-per-keyframe at least the number of unmapped\n"
      "features per keyframe every feature is used and the result does not depend on --seed.\n"
      "Examples:\n"
      "  amloc likelihood room.amap --pose 0,0,1.2,0.5,-0.5,0.5,-0.5\n"
      "  amloc likelihood room.amap --poses grid.csv --json --threads 2\n"
      "  amloc likelihood sparse/0 --poses grid.csv --seed 7 --features-per-keyframe 50 \\\n"
      "      --reject-threshold 5 --depth-bins 10");
  sub->add_option("MAP", o->map, "Map: native snapshot, COLMAP model folder or BAL file")
      ->required();
  AddPoseOptions(sub, &o->pose, &o->poses);
  sub->add_option("--seed", o->gen.seed, "Seed of the per-keyframe feature subset")
      ->capture_default_str();
  sub->add_option("--features-per-keyframe", o->gen.features_per_keyframe,
                  "n: unmapped features drawn per keyframe")
      ->capture_default_str();
  sub->add_option("--reject-threshold", o->gen.reject_threshold,
                  "t: reject features in bins with more than t projected map points")
      ->capture_default_str();
  sub->add_option("--depth-bins", o->gen.depth_bins,
                  "K: bins of the keyframe's variable depth distribution")
      ->capture_default_str();
  sub->add_option("--camera", o->camera, "Query camera id (default: the smallest id)");
  sub->add_option("--threads", o->threads, "Worker threads (0 = all cores)")
      ->capture_default_str();
  sub->add_flag("--json", o->json, "Print one JSON document on stdout");
  sub->callback([o] { RunLikelihood(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(likelihood, 31, amloc::cli::Setup);
