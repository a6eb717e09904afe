// `amloc render-figure MAP ... -o fig.png`: a top-view PNG of a map with
// candidate poses coloured by a score (the paper's Fig. 1 and 9), drawn with
// OpenCV. Reads the same inputs as `amloc view` (cmd_view.cc).
#include <cstdio>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/viz/figure.h"
#include "amloc/viz/inputs.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {

// Defined in cmd_view.cc.
void AddSceneOptions(CLI::App* sub, std::string* map, viz::SceneInputs* in);
viz::VizScene LoadScene(const std::string& map_path, const viz::SceneInputs& inputs);
nlohmann::json SceneSummaryJson(const viz::VizScene& s);

namespace {

struct FigureCliOptions {
  std::string map;
  viz::SceneInputs scene;
  viz::FigureOptions figure;
  std::string bounds;
  std::string out;
  bool json = false;
};

void Run(const FigureCliOptions& o) {
  viz::FigureOptions fo = o.figure;
  if (!o.bounds.empty()) {
    const auto f = SplitDelimited(o.bounds, ',');
    if (f.size() != 4) throw InputError("--bounds", "", "", "expected a_min,a_max,b_min,b_max");
    const ParseContext ctx{"--bounds", ""};
    fo.bounds = std::array<double, 4>{ParseDouble(f[0], ctx, "a_min"), ParseDouble(f[1], ctx, "a_max"),
                                      ParseDouble(f[2], ctx, "b_min"), ParseDouble(f[3], ctx, "b_max")};
  }
  if (const std::string p = fo.Check(); !p.empty()) throw InputError("render-figure", "", "", p);
  const viz::VizScene scene = LoadScene(o.map, o.scene);
  const viz::RgbImage img = viz::RenderTopView(scene, fo);
  viz::WritePng(o.out, img);
  nlohmann::json j = SceneSummaryJson(scene);
  j["output"] = o.out;
  j["width"] = img.width;
  j["height"] = img.height;
  if (o.json) {
    PrintJson(j);
  } else {
    std::printf("figure of %s -> %s (%dx%d px)\n", o.map.c_str(), o.out.c_str(), img.width,
                img.height);
  }
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "render-figure", "A top-view PNG of a map with poses coloured by a score (paper Fig. 1, 9)");
  sub->footer(
      "Looking down the map's up direction (x right, y up for a z-up map): occupied OctoMap\n"
      "cells light grey, map points dark grey, trajectory orange, keyframe frustums blue,\n"
      "candidate poses as discs coloured by --score (red 0, yellow 0.5, green 1 of the range;\n"
      "black tick = viewing direction), plan: chosen pose magenta ring, path from --start,\n"
      "goal cyan ring; colour bar on the right. See docs/viz.md.\n\n"
      "Examples:\n"
      "  amloc render-figure room.amap --poses poses.csv -o fig.png\n"
      "  amloc render-figure room.amap --plan plan.json --start P --octomap room.bt -o plan.png\n"
      "  amloc render-figure room.amap --poses poses.csv --score likelihood --bounds -1,4,-3,3 "
      "-o l.png");
  auto o = std::make_shared<FigureCliOptions>();
  AddSceneOptions(sub, &o->map, &o->scene);
  sub->add_option("-o,--out", o->out, "Output PNG file")->required();
  sub->add_option("--width", o->figure.width_px, "Image width (px)")->capture_default_str();
  sub->add_option("--bounds", o->bounds,
                  "a_min,a_max,b_min,b_max of the view in metres (default: everything drawn)");
  sub->add_option("--pose-radius", o->figure.pose_radius_px, "Pose disc radius (px)")
      ->capture_default_str();
  sub->add_option("--point-radius", o->figure.point_radius_px, "Map point radius (px)")
      ->capture_default_str();
  sub->add_flag("--point-colours", o->figure.point_colours,
                "Map points in their own colours (default dark grey)");
  sub->add_option("--title", o->figure.title, "Title drawn top left");
  sub->add_flag("--json", o->json, "Print a JSON summary on stdout");
  sub->callback([o] { Run(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(render_figure, 91, amloc::cli::Setup);
