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
  j["timing_ms"] = {{"synthesize", synth_ms}, {"write", write_ms}, {"read", read_ms}};
  j["total_ms"] = total.ElapsedMs();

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
  std::printf("  timings           synthesize %.1f ms, write %.1f ms, read+validate %.1f ms\n",
              synth_ms, write_ms, read_ms);
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "demo",
      "Main job on an embedded default (a seeded synthetic room), no data needed");
  sub->footer(
      "Generates a seeded synthetic room, writes it as a native snapshot, reads it back,\n"
      "validates it and summarises what the toolkit does with it.\n\n"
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
