// `amloc ba`: keyframe bundle adjustment of a map (lib/amloc/ba).
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/ba/bundle_adjustment.h"
#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/map/map_io.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

struct BaCliOptions {
  std::string map, out, format, loss = "trivial", covariance = "none", summary;
  std::string solver = "auto", gauge = "first-and-baseline";
  int local_window = 0;
  bool refine_intrinsics = false, autodiff = false, json = false;
  BundleAdjustmentOptions ba;
};

// "huber:1.0", "cauchy:2", "trivial".
void ParseLoss(const std::string& text, BundleAdjustmentOptions* o) {
  const auto colon = text.find(':');
  const std::string name = text.substr(0, colon);
  if (name == "trivial" || name == "none") {
    o->loss = BaLoss::kTrivial;
  } else if (name == "huber") {
    o->loss = BaLoss::kHuber;
  } else if (name == "cauchy") {
    o->loss = BaLoss::kCauchy;
  } else {
    throw InputError("--loss", "", "name", "unknown loss '" + name + "' (trivial, huber, cauchy)");
  }
  if (colon != std::string::npos) {
    o->loss_scale_px = ParseDouble(text.substr(colon + 1), {"--loss", ""}, "scale");
    if (!(o->loss_scale_px > 0)) throw InputError("--loss", "", "scale", "must be > 0 px");
  }
}

nlohmann::json SummaryJson(const BundleAdjustmentSummary& s, const BaCliOptions& o) {
  return {{"map", o.map},
          {"output", s.success ? nlohmann::json(o.out) : nlohmann::json(nullptr)},
          {"success", s.success},
          {"termination", s.termination},
          {"message", s.message},
          {"solver", s.linear_solver},
          {"sparse_library", s.sparse_library},
          {"jacobians", o.ba.analytic_jacobians ? "analytic" : "autodiff"},
          {"loss", BaLossName(o.ba.loss)},
          {"loss_scale_px", o.ba.loss_scale_px},
          {"gauge", s.gauge},
          {"threads", s.num_threads},
          {"local_window", o.local_window},
          {"initial_cost", s.initial_cost},
          {"final_cost", s.final_cost},
          {"initial_rmse_px", s.initial_rmse_px},
          {"final_rmse_px", s.final_rmse_px},
          {"iterations", s.iterations},
          {"num_residual_blocks", s.num_residual_blocks},
          {"num_residuals", s.num_residuals},
          {"num_parameter_blocks", s.num_parameter_blocks},
          {"num_parameters", s.num_parameters},
          {"num_effective_parameters", s.num_effective_parameters},
          {"num_variable_keyframes", s.num_variable_keyframes},
          {"num_constant_keyframes", s.num_constant_keyframes},
          {"num_variable_points", s.num_variable_points},
          {"num_variable_cameras", s.num_variable_cameras},
          {"observations_skipped_behind_camera", s.observations_skipped},
          {"outlier_threshold_px", o.ba.outlier_threshold_px},
          {"observations_removed", s.observations_removed},
          {"points_dropped", s.points_dropped},
          {"covariance", BaCovarianceName(o.ba.covariance)},
          {"covariance_status", CovarianceStatusName(s.covariance_status)},
          {"covariance_message", s.covariance_message},
          {"num_point_covariances", s.num_point_covariances},
          {"num_pose_covariances", s.num_pose_covariances},
          {"time_s", s.time_s},
          {"time_phases_s",
           {{"setup", s.setup_time_s},
            {"preprocessor", s.preprocessor_time_s},
            {"minimizer", s.minimizer_time_s},
            {"residual_evaluation", s.residual_evaluation_time_s},
            {"jacobian_evaluation", s.jacobian_evaluation_time_s},
            {"linear_solver", s.linear_solver_time_s},
            {"postprocessor", s.postprocessor_time_s},
            {"covariance", s.covariance_time_s}}}};
}

void Run(BaCliOptions& o) {
  ParseLoss(o.loss, &o.ba);
  const auto solver = BaLinearSolverFromName(o.solver);
  if (!solver) throw InputError("--solver", "", "", "unknown solver '" + o.solver + "'");
  o.ba.linear_solver = *solver;
  const auto gauge = BaGaugeFromName(o.gauge);
  if (!gauge) throw InputError("--gauge", "", "", "unknown gauge '" + o.gauge + "'");
  o.ba.gauge = *gauge;
  const auto cov = BaCovarianceFromName(o.covariance);
  if (!cov) throw InputError("--covariance", "", "", "unknown value '" + o.covariance + "'");
  o.ba.covariance = *cov;
  if (o.refine_intrinsics) o.ba.refine_focal = o.ba.refine_distortion = true;
  o.ba.analytic_jacobians = !o.autodiff;
  const std::string problem = o.ba.Check();
  if (!problem.empty()) throw InputError("amloc ba", "", "options", problem);
  const std::optional<std::string> format_name =
      o.format.empty() ? std::nullopt : std::optional<std::string>(o.format);
  // Decide the output format before the (long) solve, so a bad OUT fails fast.
  OutputMapFormat(o.out, format_name);

  Map map = LoadMap(o.map);
  const BundleAdjustmentConfig config = o.local_window > 0
                                            ? BundleAdjustmentConfig::LocalWindow(map, o.local_window)
                                            : BundleAdjustmentConfig::Global(map);
  const BundleAdjustmentSummary s = BundleAdjust(o.ba, config, &map);
  if (s.success) SaveMap(map, o.out, format_name);
  const nlohmann::json j = SummaryJson(s, o);
  if (!o.summary.empty()) WriteJsonFile(o.summary, j);
  if (o.json) {
    PrintJson(j);
  } else {
    std::printf("%s\n", s.BriefReport().c_str());
    if (s.success) std::printf("wrote %s\n", o.out.c_str());
  }
  if (!s.success) {
    std::fprintf(stderr, "amloc ba: solve failed (%s): %s; no output written\n",
                 s.termination.c_str(), s.message.c_str());
    throw Exit{1};
  }
}

void Setup(CLI::App& app) {
  auto o = std::make_shared<BaCliOptions>();
  auto* sub = app.add_subcommand(
      "ba",
      "Bundle-adjust a map: refine keyframe poses (cam_from_world) and points by\n"
      "minimising the reprojection error (Ceres, analytic Jacobians, SuiteSparse), with\n"
      "an optional robust loss, outlier removal and covariance export. MAP is any format\n"
      "the map readers take (a BAL problem file included); OUT's format is chosen as in\n"
      "`amloc map convert`. A failing solve reports Ceres' termination, writes no output\n"
      "and exits 1.");
  sub->footer(
      "Examples:\n"
      "  amloc ba map.amap -o refined.amap\n"
      "  amloc ba problem-49-7776-pre.txt -o ladybug.amap --refine-intrinsics --threads 2\n"
      "  amloc ba map.amap -o refined.amap --local-window 5 --loss huber:1.0 --outliers 4\n"
      "  amloc ba map.amap -o refined.amap --covariance all --summary ba.json --json");
  sub->add_option("MAP", o->map, "Input map (any format)")->required();
  sub->add_option("-o,--output", o->out, "Output map path")->required();
  sub->add_option("--format", o->format, "Output format (native, colmap-text, colmap-bin)")
      ->check(CLI::IsMember({"native", "colmap-text", "colmap-bin"}));
  sub->add_option("--local-window", o->local_window,
                  "Optimise only the N most recent keyframes (by id) and their points, other "
                  "observing keyframes constant (0 = global BA)")
      ->capture_default_str();
  sub->add_option("--loss", o->loss, "Robust loss NAME[:SCALE_PX]: trivial, huber:1.0, cauchy:1.0")
      ->capture_default_str();
  sub->add_option("--outliers", o->ba.outlier_threshold_px,
                  "After convergence remove observations above this error (px), drop points "
                  "left with < 2 observations and solve again (0 = off)")
      ->capture_default_str();
  sub->add_flag("--refine-intrinsics", o->refine_intrinsics,
                "Refine focal length(s) and distortion per camera (principal point fixed)");
  sub->add_option("--covariance", o->covariance,
                  "Export marginal covariances: none, points (3x3 world), poses (6x6 "
                  "[dtheta, dt] of cam_from_world), all")
      ->check(CLI::IsMember({"none", "points", "poses", "all"}))
      ->capture_default_str();
  sub->add_option("--threads", o->ba.num_threads, "Ceres threads")->capture_default_str();
  sub->add_option("--max-iterations", o->ba.max_iterations, "Levenberg-Marquardt iteration limit")
      ->capture_default_str();
  sub->add_option("--solver", o->solver,
                  "Linear solver: auto (dense-schur up to 100 camera blocks, else "
                  "sparse-schur), sparse-schur (SuiteSparse), dense-schur, iterative-schur "
                  "(SCHUR_JACOBI)")
      ->check(CLI::IsMember({"auto", "sparse-schur", "dense-schur", "iterative-schur"}))
      ->capture_default_str();
  sub->add_option("--gauge", o->gauge,
                  "Gauge: first-and-baseline (first keyframe fixed, distance of the first two "
                  "centres fixed), two-keyframes, none")
      ->check(CLI::IsMember({"first-and-baseline", "two-keyframes", "none"}))
      ->capture_default_str();
  sub->add_flag("--autodiff", o->autodiff, "Automatic instead of analytic Jacobians");
  sub->add_option("--summary", o->summary, "Write the summary JSON to this file");
  sub->add_flag("--json", o->json, "Print the summary as one JSON document on stdout");
  sub->callback([o] { Run(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(ba, 50, amloc::cli::Setup);
