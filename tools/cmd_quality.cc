// `amloc quality`: localization quality of query poses on a saved map
// (paper Sec. III, Eq. 1-9; see docs/measures.md).
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/parse.h"
#include "amloc/core/timer.h"
#include "amloc/measures/localization_quality.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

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
};

void RunQuality(const QualityCliOptions& o) {
  const int num_reference = (!o.reference_pose.empty() ? 1 : 0) + (o.reference_id ? 1 : 0) +
                            (!o.s0_max.empty() ? 1 : 0);
  if (num_reference > 1) {
    throw InputError("--reference-pose/--reference-id/--s0-max", "", "",
                     "give at most one of --reference-pose, --reference-id, --s0-max");
  }
  const std::vector<PoseRecord> poses = PosesFromOptions(o.pose, o.poses);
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
      "      --recognition-model fitted.json");
  sub->add_option("MAP", o->map, "Map: native snapshot, COLMAP model folder or BAL file")
      ->required();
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
  sub->add_flag("--json", o->json, "Print one JSON document on stdout");
  sub->callback([o] { RunQuality(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(quality, 30, amloc::cli::Setup);
