// `amloc recognition`: measure feature recognition probability against the
// viewing angle and the relative scale (paper Fig. 7), and fit the model of
// Eqs. (5)-(6) that `amloc quality --recognition-model` reads.
//
//   amloc recognition measure [--texture IMG]... [--procedural N] [--seeds N]
//                             [--real DIR]... [--pipelines ptam,orb,sift] -o M.csv
//   amloc recognition fit M.csv --pipeline ptam -o MODEL.json
//   amloc recognition render (--texture IMG | --procedural-seed N)
//                            (--angle DEG | --scale S) -o VIEW.png
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/progress.h"
#include "amloc/core/timer.h"
#include "amloc/recognition/fit.h"
#include "amloc/recognition/measurement.h"
#include "amloc/recognition/planar_target.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

using namespace amloc::recognition;

struct MeasureCli {
  std::vector<std::string> textures;
  int procedural = -1;  // -1: 1 if no --texture/--real, else 0
  uint64_t procedural_seed = 1;
  int seeds = 1;
  std::vector<std::string> real;
  std::string pipelines = "ptam,orb,sift";
  std::string output;
  bool json = false;
  PlanarProtocolOptions planar;
  PipelineOptions pipeline;
  bool no_arc = false, no_closer = false, no_away = false;
};

std::vector<PipelineKind> ParsePipelines(const std::string& text) {
  std::vector<PipelineKind> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto kind = PipelineFromName(item);
    if (!kind) {
      throw InputError("--pipelines", "", item, "unknown pipeline (ptam, orb, sift)");
    }
    out.push_back(*kind);
  }
  if (out.empty()) throw InputError("--pipelines", "", "", "no pipeline given");
  return out;
}

void RunMeasure(MeasureCli o) {
  Timer timer;
  if (o.output.empty()) throw InputError("-o", "", "", "an output CSV path is required");
  const auto kinds = ParsePipelines(o.pipelines);
  o.planar.run_arc = !o.no_arc;
  o.planar.run_closer = !o.no_closer;
  o.planar.run_away = !o.no_away;
  o.planar.Check();
  o.pipeline.Check();
  if (o.seeds < 1) throw InputError("--seeds", "", "", "must be >= 1");
  const int procedural = o.procedural >= 0 ? o.procedural
                                           : (o.textures.empty() && o.real.empty() ? 1 : 0);
  std::vector<Texture> textures;
  for (int i = 0; i < procedural; ++i) {
    textures.push_back(MakeProceduralTexture(o.procedural_seed + i));
  }
  const double aspect = o.planar.target.width_m / o.planar.target.height_m;
  for (const auto& path : o.textures) {
    // Name: parent folder + file stem (e.g. "graf-img1"), commas removed.
    const std::filesystem::path p(path);
    std::string name = p.parent_path().filename().string();
    name = (name.empty() ? "" : name + "-") + p.stem().string();
    for (char& c : name) if (c == ',' || c == ' ') c = '_';
    textures.push_back(LoadTexture(path, name, aspect));
  }
  for (const auto& dir : o.real) {
    if (!std::filesystem::is_directory(dir)) throw InputError(dir, "", "--real", "not a directory");
  }
  std::vector<MeasurementRecord> records;
  const size_t jobs = kinds.size() * (textures.size() * o.seeds + o.real.size());
  ProgressBar bar("recognition measure", jobs);
  nlohmann::json per_job = nlohmann::json::array();
  for (const PipelineKind kind : kinds) {
    for (const auto& tex : textures) {
      for (int s = 0; s < o.seeds; ++s) {
        Timer t;
        auto r = MeasurePlanar(tex, static_cast<uint64_t>(s + 1), kind, o.pipeline, o.planar);
        LOG(INFO) << PipelineName(kind) << " " << tex.name << " seed " << s + 1 << ": "
                  << r.size() << " records in " << t.ElapsedSeconds() << " s";
        per_job.push_back({{"pipeline", PipelineName(kind)}, {"texture", tex.name},
                           {"seed", s + 1}, {"seconds", t.ElapsedSeconds()}});
        records.insert(records.end(), r.begin(), r.end());
        bar.Advance();
      }
    }
    for (const auto& dir : o.real) {
      Timer t;
      auto r = MeasureRealSequence(dir, kind, o.pipeline);
      per_job.push_back({{"pipeline", PipelineName(kind)}, {"real", dir},
                         {"seconds", t.ElapsedSeconds()}});
      records.insert(records.end(), r.begin(), r.end());
      bar.Advance();
    }
  }
  bar.Finish();
  WriteMeasurementsCsv(records, o.output);
  if (o.json) {
    PrintJson({{"output", o.output},
               {"records", records.size()},
               {"textures", textures.size()},
               {"seeds", o.seeds},
               {"real_sequences", o.real.size()},
               {"jobs", per_job},
               {"seconds", timer.ElapsedSeconds()}});
  } else {
    std::cout << "wrote " << records.size() << " measurement records to " << o.output << " ("
              << timer.ElapsedSeconds() << " s)" << std::endl;
  }
}

struct FitCli {
  std::vector<std::string> inputs;
  std::string output;
  bool json = false;
  bool no_normalize = false;
  FitOptions fit;
};

void RunFit(FitCli o) {
  if (o.output.empty()) throw InputError("-o", "", "", "an output model path is required");
  o.fit.normalize = !o.no_normalize;
  std::vector<MeasurementRecord> records;
  for (const auto& path : o.inputs) {
    const auto r = ReadMeasurementsCsv(path);
    records.insert(records.end(), r.begin(), r.end());
  }
  const FitSummary summary = FitRecognitionModel(records, o.fit);
  WriteModelFile(summary.model, o.output);
  if (o.json) {
    nlohmann::json j = nlohmann::json::parse(summary.ToJson());
    j["output"] = o.output;
    j["model_s0"] = summary.model.s0;
    j["angle_model"] = summary.model.angle_model;
    j["angle_exponent"] = summary.model.angle_exponent;
    PrintJson(j);
  } else {
    std::cout << summary.BriefReport() << "wrote " << o.output << std::endl;
  }
}

struct RenderCli {
  std::string texture;
  int64_t procedural_seed = -1;
  double angle = 0.0;
  double scale = 0.0;
  uint64_t seed = 1;
  std::string output;
  PlanarProtocolOptions planar;
};

void RunRender(const RenderCli& o) {
  if (o.output.empty()) throw InputError("-o", "", "", "an output PNG path is required");
  o.planar.Check();
  Texture tex;
  if (!o.texture.empty()) {
    tex = LoadTexture(o.texture, "texture", o.planar.target.width_m / o.planar.target.height_m);
  } else {
    tex = MakeProceduralTexture(o.procedural_seed >= 0 ? static_cast<uint64_t>(o.procedural_seed) : 1);
  }
  if (o.scale < 0) {
    throw InputError("--scale", "", "", "must be > 0");
  }
  const Rigid3d pose = o.scale > 0 ? AxisView(o.scale * o.planar.source_distance)
                                   : ArcView(o.angle * M_PI / 180.0, o.planar.arc_radius);
  double visible = 0;
  const GrayImage image =
      RenderTarget(tex.image, o.planar.target, o.planar.camera, pose, o.planar.render, o.seed, &visible);
  if (visible <= 0) {
    throw InputError("--angle/--scale", "", "", "the target never enters the view");
  }
  WriteGrayImagePng(image, o.output);
  std::cout << "wrote " << o.output << " (" << image.width << "x" << image.height << ", "
            << static_cast<int>(100 * visible + 0.5) << "% of the target in view)" << std::endl;
}

void AddPlanarOptions(CLI::App* sub, PlanarProtocolOptions* p) {
  sub->add_option("--focal", p->camera.focal, "Virtual camera focal length, px")->capture_default_str();
  sub->add_option("--width", p->camera.width, "Virtual image width, px")->capture_default_str();
  sub->add_option("--height", p->camera.height, "Virtual image height, px")->capture_default_str();
  sub->add_option("--target-width", p->target.width_m, "Target width, m")->capture_default_str();
  sub->add_option("--target-height", p->target.height_m, "Target height, m")->capture_default_str();
  sub->add_option("--distance", p->source_distance, "Reference view distance, m")->capture_default_str();
  sub->add_option("--arc-radius", p->arc_radius, "Arc radius of the angle series, m")->capture_default_str();
  sub->add_option("--noise", p->render.noise_sigma, "Pixel noise sigma, grey levels")->capture_default_str();
}

void Setup(CLI::App& app) {
  auto* rec = app.add_subcommand(
      "recognition",
      "Measure feature recognition probability vs viewing angle and scale (paper Fig. 7) "
      "and fit the recognition model (Eqs. 5-6)");
  rec->require_subcommand(1);
  rec->footer(
      "Examples:\n"
      "  amloc recognition measure -o m.csv                 # embedded texture, all pipelines\n"
      "  amloc recognition measure --texture ../shared/datasets/oxford-affine/graf/img1.png \\\n"
      "      --real ../shared/datasets/oxford-affine/graf --procedural 2 --seeds 2 -o m.csv\n"
      "  amloc recognition fit m.csv [more.csv...] --pipeline ptam -o ptam_model.json\n"
      "  amloc quality MAP --poses P.csv --recognition-model ptam_model.json\n"
      "  amloc recognition render --angle 60 -o view.png");

  {
    auto o = std::make_shared<MeasureCli>();
    auto* sub = rec->add_subcommand(
        "measure",
        "Run the planar-target protocol (arc, closer, away) on textures and the real-image "
        "protocol on Oxford-style sequences; write one CSV record per pipeline, texture, seed, "
        "view and pyramid level");
    sub->add_option("--texture", o->textures, "Photo(s) mapped onto the 1 m x 0.5 m target (repeatable)")
        ->check(CLI::ExistingFile);
    sub->add_option("--procedural", o->procedural,
                    "Number of embedded procedural textures (default 1 when no --texture/--real)");
    sub->add_option("--procedural-seed", o->procedural_seed, "Seed of the first procedural texture")
        ->capture_default_str();
    sub->add_option("--seeds", o->seeds, "Repeats (render-noise seeds 1..N) per texture")->capture_default_str();
    sub->add_option("--real", o->real, "Oxford-style folder (img1..N + H1toNp) (repeatable)");
    sub->add_option("--pipelines", o->pipelines, "Comma-separated: ptam, orb, sift")->capture_default_str();
    sub->add_option("-o,--output", o->output, "Output CSV")->required();
    sub->add_flag("--json", o->json, "Print a JSON summary on stdout");
    AddPlanarOptions(sub, &o->planar);
    sub->add_option("--arc-step", o->planar.arc_step_deg, "Arc step, degrees")->capture_default_str();
    sub->add_option("--arc-max", o->planar.arc_max_deg, "Largest arc angle, degrees (range is +-)")
        ->each([o](const std::string& v) { o->planar.arc_min_deg = -std::stod(v); });
    sub->add_option("--closer-min", o->planar.closer_min_scale, "Smallest s of the closer series")->capture_default_str();
    sub->add_option("--away-max", o->planar.away_max_scale, "Largest s of the away series")->capture_default_str();
    sub->add_option("--steps-per-octave", o->planar.scale_steps_per_octave, "Scale samples per factor 2")->capture_default_str();
    sub->add_flag("--no-arc", o->no_arc, "Skip the viewing-angle series");
    sub->add_flag("--no-closer", o->no_closer, "Skip the decreasing-distance series");
    sub->add_flag("--no-away", o->no_away, "Skip the increasing-distance series");
    sub->add_option("--ncc", o->pipeline.ptam_ncc_threshold, "PTAM NCC threshold")->capture_default_str();
    sub->add_option("--tolerance", o->pipeline.tolerance, "Recognised within this many px (at the match's scale)")->capture_default_str();
    sub->add_option("--search-radius", o->pipeline.search_radius, "Search radius, px at the candidate's scale")->capture_default_str();
    sub->add_option("--max-features", o->pipeline.max_features, "ORB/SIFT keypoints per image")->capture_default_str();
    sub->callback([o] { RunMeasure(*o); });
  }
  {
    auto o = std::make_shared<FitCli>();
    auto* sub = rec->add_subcommand(
        "fit",
        "Fit Eq. (6) breakpoints (per level, level 0 alone, and jointly under S_l = S0 2^l) and "
        "the angle model (cos vs cos^k) to a measurement CSV; write the model JSON");
    sub->add_option("measurements", o->inputs, "Measurement CSV(s) of `amloc recognition measure`")
        ->required()->check(CLI::ExistingFile);
    sub->add_option("--pipeline", o->fit.pipeline, "Pipeline to fit (required if the CSV has several)");
    sub->add_option("-o,--output", o->output, "Output model JSON")->required();
    sub->add_flag("--json", o->json, "Print the fit report as JSON on stdout");
    sub->add_flag("--no-normalize", o->no_normalize, "Fit raw ratios (no identical-view plateau division)");
    sub->add_option("--min-recognisable", o->fit.min_recognisable, "Drop curve points pooled from fewer features")->capture_default_str();
    sub->add_option("--s0-from", o->fit.s0_from, "Model s0: joint (all levels) or level0")->capture_default_str();
    sub->add_flag("--explicit-levels", o->fit.explicit_levels, "Write free per-level fits as \"levels\"");
    sub->callback([o] { RunFit(*o); });
  }
  {
    auto o = std::make_shared<RenderCli>();
    auto* sub = rec->add_subcommand("render", "Render one view of the planar target to a PNG (inspection)");
    sub->add_option("--texture", o->texture, "Photo for the target (default: procedural)");
    sub->add_option("--procedural-seed", o->procedural_seed, "Seed of the procedural texture");
    sub->add_option("--angle", o->angle, "Arc view at this angle, degrees");
    sub->add_option("--scale", o->scale, "Axis view at s * distance (overrides --angle)");
    sub->add_option("--seed", o->seed, "Noise seed")->capture_default_str();
    sub->add_option("-o,--output", o->output, "Output PNG")->required();
    AddPlanarOptions(sub, &o->planar);
    sub->callback([o] { RunRender(*o); });
  }
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(recognition, 60, amloc::cli::Setup);
