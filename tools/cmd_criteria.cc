// `amloc criteria`: every criterion of query poses on one map (the paper's
// quality and likelihood, D/E/T-optimality of the pose's Fisher information)
// and, with --trials, the localization trials' success rate (docs/criteria.md).
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/criteria/evaluator.h"
#include "amloc/criteria/trials.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

struct CriteriaCliOptions {
  std::string map;
  std::string pose, poses;
  std::string truth;
  std::string recognition_model;
  std::string true_recognition_model;
  int trials = 0;
  uint64_t seed = 1;
  double pixel_sigma = 1.0;
  double pixel_noise = 1.0;
  double outlier_share = 0.1;
  int min_inliers = 15;
  double max_position_error = 0.05;
  double max_rotation_error_deg = 1.0;
  bool motion_prior = false;
  bool ceres = false;
  bool json = false;
};

nlohmann::json Number(double v) {
  if (std::isfinite(v)) return v;
  return nullptr;
}

void RunCriteria(const CriteriaCliOptions& o) {
  const std::vector<PoseRecord> poses = PosesFromOptions(o.pose, o.poses);
  if (o.trials < 0) throw InputError("--trials", "", "trials", "must be >= 0");
  CriteriaOptions co;
  co.fisher.pixel_sigma = o.pixel_sigma;
  if (!(o.pixel_sigma > 0)) throw InputError("--sigma", "", "sigma", "must be > 0");
  if (!o.recognition_model.empty())
    co.quality.recognition = RecognitionModel::FromJsonFile(o.recognition_model);
  co.groups = {"quality", "likelihood", "fisher", "fisher_expected"};
  if (o.ceres) co.groups.push_back("ceres");

  TrialOptions to;
  to.repetitions = std::max(1, o.trials);
  to.seed = o.seed;
  to.pixel_noise = o.pixel_noise;
  to.outlier_share = o.outlier_share;
  to.min_inliers = o.min_inliers;
  to.max_position_error = o.max_position_error;
  to.max_rotation_error_deg = o.max_rotation_error_deg;
  to.use_motion_prior = o.motion_prior;
  const std::string problems = to.Check();
  if (!problems.empty()) throw InputError("trial options", "", "", problems);
  const RecognitionModel true_model = o.true_recognition_model.empty()
                                          ? DefaultTrueRecognitionModel()
                                          : RecognitionModel::FromJsonFile(o.true_recognition_model);

  const Map map = LoadMap(o.map);
  if (map.points().empty()) throw InputError(o.map, "", "points", "the map has no points");
  if (map.keyframes().empty()) throw InputError(o.map, "", "keyframes", "the map has no keyframes");
  const CriteriaEvaluator evaluator(map, co);
  std::unique_ptr<TrialScene> scene;
  if (o.trials > 0) {
    if (o.truth.empty()) {
      scene = std::make_unique<TrialScene>(map, map, true_model);
    } else {
      const Map truth = LoadMap(o.truth);
      scene = std::make_unique<TrialScene>(truth, map, true_model);
    }
  }

  nlohmann::json out;
  out["map"] = o.map;
  out["poses"] = nlohmann::json::array();
  if (!o.json) {
    std::printf("%6s %8s %10s %10s %12s %12s %8s%s\n", "id", "quality", "likelihood", "d_opt",
                "e_opt", "t_opt", "visible", o.trials > 0 ? "  success" : "");
  }
  for (const PoseRecord& r : poses) {
    const CriteriaValues v = evaluator.Evaluate(r.world_from_cam);
    nlohmann::json j;
    j["id"] = r.id;
    j["pose"] = PoseToJson(r.world_from_cam);
    const auto& names = AllCriterionNames();
    for (size_t i = 0; i < names.size(); ++i) {
      if (std::isnan(v.values[i])) continue;  // group not evaluated
      j[names[i]] = Number(v.values[i]);
    }
    j["fisher_status"] = FisherStatusName(v.fisher_status);
    j["visible_points"] = v.visible_points;
    std::optional<TrialSummary> ts;
    if (scene) {
      TrialOptions per_pose = to;
      per_pose.seed = MixSeed(o.seed, static_cast<uint64_t>(r.id));
      ts = scene->RunTrials(r.world_from_cam, std::nullopt, per_pose);
      j["trial_success_rate"] = ts->success_rate;
      j["trial_repetitions"] = ts->repetitions;
      j["trial_mean_inliers"] = ts->mean_inliers;
      j["trial_median_position_error"] = Number(ts->median_position_error);
      j["trial_median_rotation_error_deg"] = Number(ts->median_rotation_error_deg);
    }
    if (!o.json) {
      std::printf("%6lld %8.4f %10.4g %10.4g %12.4g %12.4g %8zu", static_cast<long long>(r.id),
                  v.Get("quality"), v.Get("likelihood"), v.Get("d_opt"), v.Get("e_opt"),
                  v.Get("t_opt"), v.visible_points);
      if (ts) std::printf("  %7.3f", ts->success_rate);
      std::printf("\n");
    }
    out["poses"].push_back(j);
  }
  if (o.json) PrintJson(out);
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "criteria",
      "Localization quality, point generation likelihood and the covariance-based\n"
      "D/E/T-optimal criteria of query poses, optionally with localization trials");
  auto o = std::make_shared<CriteriaCliOptions>();
  sub->add_option("map", o->map, "Map (snapshot, COLMAP folder or BAL file)")->required();
  AddPoseOptions(sub, &o->pose, &o->poses);
  sub->add_option("--trials", o->trials,
                  "Localization trials per pose (0 = none); adds trial_success_rate");
  sub->add_option("--truth", o->truth,
                  "True scene for the trials (same point ids; default: the map itself)");
  sub->add_option("--seed", o->seed, "Seed of the trials");
  sub->add_option("--sigma", o->pixel_sigma, "Pixel noise sigma of the Fisher information (px)");
  sub->add_option("--recognition-model", o->recognition_model,
                  "Assumed recognition model JSON (quality, expected information)");
  sub->add_option("--true-recognition-model", o->true_recognition_model,
                  "True recognition model JSON of the trials (default: cos^2, "
                  "S0 = 0.2,0.35,1.3,2.0)");
  sub->add_option("--pixel-noise", o->pixel_noise, "Trial pixel noise sigma (px)");
  sub->add_option("--outlier-share", o->outlier_share, "Trial share of outlier matches [0, 1)");
  sub->add_option("--min-inliers", o->min_inliers, "Trial inliers needed for success");
  sub->add_option("--max-position-error", o->max_position_error,
                  "Trial success: camera centre error below this (map units)");
  sub->add_option("--max-rotation-error-deg", o->max_rotation_error_deg,
                  "Trial success: rotation error below this (degrees)");
  sub->add_flag("--motion-prior", o->motion_prior,
                "Trials start from a perturbed true pose (tracker) instead of cold RANSAC");
  sub->add_flag("--ceres", o->ceres, "Also compute t_opt_ceres via ceres::Covariance");
  sub->add_flag("--json", o->json, "Print one JSON document");
  sub->footer(
      "Examples:\n"
      "  amloc map synth --seed 3 -o room.amap\n"
      "  amloc criteria room.amap --pose 0,0,1.2,0.5,-0.5,0.5,-0.5 --json\n"
      "  amloc criteria room.amap --poses poses.csv --trials 20 --seed 7\n"
      "  amloc criteria ../shared/datasets/colmap/table-14 --poses p.csv --ceres\n"
      "Non-finite values (singular information) print as null in --json.");
  sub->callback([o] { RunCriteria(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(criteria, 40, amloc::cli::Setup);
