// `amloc sim ...`: utilities of the built-in simulator (lib/amloc/sim).
//
//   amloc sim world    --world lab [--seed N] [--json]
//   amloc sim render   --world lab [--body x,y,z,yaw_deg | --pose P] -o frame.png
//                      [--depth depth.png] [--noise S] [--blur N --from-body ...]
//   amloc sim features --world lab [--body ... | --pose P | --poses FILE] [-o f.csv]
//   amloc sim faults   --seed N [--all-on] [--duration S] [--json]
#include <cstdio>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/core/timer.h"
#include "amloc/sim/faults.h"
#include "amloc/sim/features.h"
#include "amloc/sim/render.h"
#include "amloc/sim/vehicle.h"
#include "amloc/sim/world.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

using namespace amloc::sim;

struct WorldArgs {
  std::string world = "lab";
  int64_t seed = -1;  // < 0: the world file's own seed
};

void AddWorldOptions(CLI::App* sub, WorldArgs* w) {
  sub->add_option("--world", w->world,
                  "Built-in world (lab, stairs, random) or a world YAML file")
      ->capture_default_str();
  sub->add_option("--seed", w->seed, "Seed of a generator world (random); default: the file's");
}

World LoadWorldArgs(const WorldArgs& w) {
  if (w.seed < -1) throw InputError("--seed", "", "seed", "must be >= 0");
  return w.seed >= 0 ? LoadWorld(w.world, static_cast<uint64_t>(w.seed)) : LoadWorld(w.world);
}

// The simulated vehicle's forward camera (its centre camera_offset ahead of
// the body origin, as the flying vehicle's: VehicleOptions).
Rigid3d VehicleCamFromBody() { return ForwardCamFromBody(VehicleOptions().camera_offset); }

// "x,y,z,yaw_deg" -> the forward camera's world_from_cam.
Rigid3d CamPoseFromBody(const std::string& text, const std::string& option) {
  const auto fields = SplitDelimited(text, ',');
  if (fields.size() != 4)
    throw InputError(option, "", option, "expected x,y,z,yaw_deg (4 numbers)");
  const ParseContext ctx{option, ""};
  const Eigen::Vector3d p(ParseDouble(fields[0], ctx, "x"), ParseDouble(fields[1], ctx, "y"),
                          ParseDouble(fields[2], ctx, "z"));
  const double yaw = ParseDouble(fields[3], ctx, "yaw_deg") * M_PI / 180.0;
  return (VehicleCamFromBody() * WorldFromBody(p, yaw).Inverse()).Inverse();
}

// The camera pose (world_from_cam) from --pose or --body, else the start.
std::vector<PoseRecord> QueryPoses(const World& world, const std::string& pose,
                                   const std::string& poses, const std::string& body) {
  const int given = !pose.empty() + !poses.empty() + !body.empty();
  if (given > 1) throw InputError("--pose/--poses/--body", "", "", "give at most one of them");
  if (!body.empty()) return {PoseRecord{0, CamPoseFromBody(body, "--body")}};
  if (!pose.empty() || !poses.empty()) return PosesFromOptions(pose, poses);
  const Rigid3d start = VehicleCamFromBody() *
                        WorldFromBody(world.start_position, world.start_yaw).Inverse();
  return {PoseRecord{0, start.Inverse()}};
}

nlohmann::json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// ---- world -------------------------------------------------------------------

struct WorldOptions {
  WorldArgs world;
  bool json = false;
  bool surfaces = false;
};

void RunWorld(const WorldOptions& o) {
  const World w = LoadWorldArgs(o.world);
  Eigen::Vector3d lo, hi;
  w.Bounds(&lo, &hi);
  const auto landmarks = SampleLandmarks(w);
  nlohmann::json j;
  j["name"] = w.name;
  j["description"] = w.description;
  j["bounds_min"] = Vec(lo);
  j["bounds_max"] = Vec(hi);
  j["size"] = Vec(hi - lo);
  j["start_position"] = Vec(w.start_position);
  j["start_yaw_deg"] = w.start_yaw * 180.0 / M_PI;
  j["texel_size"] = w.texel_size;
  j["num_surfaces"] = w.surfaces.size();
  j["num_landmarks"] = landmarks.size();
  double area = 0;
  for (const auto& s : w.surfaces) area += s.Area();
  j["surface_area_m2"] = area;
  nlohmann::json tex = nlohmann::json::array();
  for (const auto& t : w.textures) {
    tex.push_back({{"name", t.name}, {"type", TextureTypeName(t.spec.type)},
                   {"base", t.spec.base}, {"contrast", t.spec.contrast},
                   {"density", t.spec.density}});
  }
  j["textures"] = tex;
  if (o.surfaces || o.json) {
    nlohmann::json surf = nlohmann::json::array();
    for (const auto& s : w.surfaces)
      surf.push_back({{"name", s.name}, {"origin", Vec(s.origin)},
                      {"edge_u", Vec(s.u_axis * s.size_u)}, {"edge_v", Vec(s.v_axis * s.size_v)},
                      {"normal", Vec(s.normal)},
                      {"texture", w.textures[static_cast<size_t>(s.texture)].name}});
    j["surfaces"] = surf;
  }
  if (o.json) {
    PrintJson(j);
    return;
  }
  std::printf("world %s: %s\n", w.name.c_str(), w.description.c_str());
  std::printf("  extent     [%.2f %.2f %.2f] .. [%.2f %.2f %.2f] m\n", lo.x(), lo.y(), lo.z(),
              hi.x(), hi.y(), hi.z());
  std::printf("  start      (%.2f, %.2f, %.2f), yaw %.1f deg\n", w.start_position.x(),
              w.start_position.y(), w.start_position.z(), w.start_yaw * 180.0 / M_PI);
  std::printf("  surfaces   %zu (%.1f m^2)\n", w.surfaces.size(), area);
  std::printf("  landmarks  %zu\n", landmarks.size());
  for (const auto& t : w.textures)
    std::printf("  texture    %-12s %-8s base %.2f contrast %.2f density %.1f /m^2\n",
                t.name.c_str(), TextureTypeName(t.spec.type).c_str(), t.spec.base,
                t.spec.contrast, t.spec.density);
  if (o.surfaces)
    for (const auto& s : w.surfaces)
      std::printf("  surface    %-20s %.2f x %.2f m, normal (%.2f, %.2f, %.2f)\n", s.name.c_str(),
                  s.size_u, s.size_v, s.normal.x(), s.normal.y(), s.normal.z());
}

// ---- render ------------------------------------------------------------------

struct RenderCliOptions {
  WorldArgs world;
  std::string pose, body, from_pose, from_body;
  std::string output, depth_output;
  double noise = 0.0;
  int blur = 1;
  int threads = 1;
  uint64_t noise_seed = 1;
  uint64_t frame = 0;
  bool json = false;
};

void RunRender(const RenderCliOptions& o) {
  if (o.output.empty()) throw InputError("-o", "", "output", "give the output PNG path");
  const World w = LoadWorldArgs(o.world);
  const Rigid3d world_from_cam = QueryPoses(w, o.pose, "", o.body).front().world_from_cam;
  Rigid3d open_world_from_cam = world_from_cam;
  if (!o.from_pose.empty() && !o.from_body.empty())
    throw InputError("--from-pose/--from-body", "", "", "give at most one of them");
  if (!o.from_pose.empty()) open_world_from_cam = ParsePoseString(o.from_pose, "--from-pose");
  if (!o.from_body.empty()) open_world_from_cam = CamPoseFromBody(o.from_body, "--from-body");
  RenderOptions ro;
  ro.noise_stddev = o.noise;
  ro.motion_blur_samples = o.blur;
  ro.num_threads = o.threads;
  ro.seed = o.noise_seed;
  ro.Check();
  Timer bake;
  const Renderer renderer(w);
  const double bake_ms = bake.ElapsedMs();
  const Camera cam = ArDroneFrontCamera();
  GrayImage img;
  DepthImage depth;
  Timer render;
  renderer.RenderFrame(cam, open_world_from_cam.Inverse(), world_from_cam.Inverse(), o.frame, ro,
                       &img, &depth);
  const double render_ms = render.ElapsedMs();
  WritePng(o.output, img);
  if (!o.depth_output.empty()) WriteDepthPng(o.depth_output, depth);
  double mean = 0, dmin = 1e30, dmax = 0;
  size_t hits = 0;
  for (uint8_t p : img.data) mean += p;
  for (float d : depth.data)
    if (d > 0) {
      ++hits;
      dmin = std::min<double>(dmin, d);
      dmax = std::max<double>(dmax, d);
    }
  mean /= static_cast<double>(img.data.size());
  nlohmann::json j;
  j["world"] = w.name;
  j["image"] = o.output;
  if (!o.depth_output.empty()) j["depth"] = o.depth_output;
  j["width"] = img.width;
  j["height"] = img.height;
  j["pose"] = PoseToJson(world_from_cam);
  j["mean_intensity"] = mean;
  j["hit_fraction"] = static_cast<double>(hits) / static_cast<double>(depth.data.size());
  j["depth_min_m"] = hits ? dmin : 0.0;
  j["depth_max_m"] = dmax;
  j["timing_ms"] = {{"bake", bake_ms}, {"render", render_ms}};
  if (o.json) {
    PrintJson(j);
    return;
  }
  std::printf("rendered %s (%dx%d) of world %s: mean %.1f, depth %.2f..%.2f m, render %.1f ms "
              "(textures baked in %.0f ms)\n",
              o.output.c_str(), img.width, img.height, w.name.c_str(), mean, hits ? dmin : 0.0,
              dmax, render_ms, bake_ms);
}

// ---- features ----------------------------------------------------------------

struct FeaturesCliOptions {
  WorldArgs world;
  std::string pose, poses, body;
  std::string output;
  double pixel_noise = 0.5;
  uint64_t seed = 1;
  bool no_occlusion = false;
  bool no_recognition = false;
  bool json = false;
};

void RunFeatures(const FeaturesCliOptions& o) {
  const World w = LoadWorldArgs(o.world);
  const auto poses = QueryPoses(w, o.pose, o.poses, o.body);
  FeatureOptions fo;
  fo.seed = o.seed;
  fo.pixel_noise = o.pixel_noise;
  fo.check_occlusion = !o.no_occlusion;
  fo.use_recognition = !o.no_recognition;
  fo.Check();
  const FeatureSimulator sim(w);
  const Camera cam = ArDroneFrontCamera();
  std::ostringstream csv;
  csv.precision(10);
  csv << "pose_id,landmark_id,x,y,x_true,y_true,depth,level,probability\n";
  nlohmann::json per_pose = nlohmann::json::array();
  Timer timer;
  for (size_t i = 0; i < poses.size(); ++i) {
    const FeatureFrame f =
        sim.Observe(cam, poses[i].world_from_cam.Inverse(), static_cast<uint64_t>(i), fo);
    for (const SimFeature& s : f.features)
      csv << poses[i].id << ',' << s.landmark_id << ',' << s.xy.x() << ',' << s.xy.y() << ','
          << s.xy_true.x() << ',' << s.xy_true.y() << ',' << s.depth << ','
          << static_cast<int>(s.level) << ',' << s.probability << '\n';
    per_pose.push_back({{"id", poses[i].id},
                        {"in_image", f.summary.num_in_image},
                        {"occluded", f.summary.num_occluded},
                        {"rejected", f.summary.num_rejected},
                        {"detected", f.summary.num_detected}});
  }
  const double ms = timer.ElapsedMs();
  if (!o.output.empty()) WriteFileAtomically(o.output, csv.str());
  nlohmann::json j;
  j["world"] = w.name;
  j["num_landmarks"] = sim.landmarks().size();
  j["num_poses"] = poses.size();
  j["poses"] = per_pose;
  if (!o.output.empty()) j["output"] = o.output;
  j["ms_per_frame"] = ms / static_cast<double>(poses.size());
  if (o.json) {
    PrintJson(j);
    return;
  }
  if (o.output.empty()) {
    std::fputs(csv.str().c_str(), stdout);
    return;
  }
  std::printf("world %s: %zu landmarks, %zu poses -> %s (%.3f ms per frame)\n", w.name.c_str(),
              sim.landmarks().size(), poses.size(), o.output.c_str(),
              ms / static_cast<double>(poses.size()));
  for (const auto& p : per_pose)
    std::printf("  pose %lld: %zu in image, %zu occluded, %zu not recognised, %zu features\n",
                static_cast<long long>(p["id"].get<int64_t>()), p["in_image"].get<size_t>(),
                p["occluded"].get<size_t>(), p["rejected"].get<size_t>(),
                p["detected"].get<size_t>());
}

// ---- faults ------------------------------------------------------------------

struct FaultsCliOptions {
  uint64_t seed = 1;
  bool all_on = false;
  double duration = 600;
  double drop = -1, lag_rate = -1, occlusion_rate = -1, gust_rate = -1;
  double lag_max = -1, latency = -1;
  bool json = false;
};

void RunFaults(const FaultsCliOptions& o) {
  FaultOptions fo = o.all_on ? FaultOptions::AllOn(o.seed) : FaultOptions();
  fo.seed = o.seed;
  if (o.drop >= 0) fo.frame_drop_probability = o.drop;
  if (o.lag_rate >= 0) fo.lag_rate_per_min = o.lag_rate;
  if (o.lag_max >= 0) fo.lag_max_s = o.lag_max;
  if (o.latency >= 0) fo.latency_s = o.latency;
  if (o.occlusion_rate >= 0) fo.occlusion_rate_per_min = o.occlusion_rate;
  if (o.gust_rate >= 0) fo.gust_rate_per_min = o.gust_rate;
  if (!(o.duration > 0)) throw InputError("--duration", "", "duration", "must be > 0");
  fo.horizon_s = o.duration;
  const FaultSchedule s(fo);
  const auto frames = static_cast<uint64_t>(o.duration * kArDroneFrameRate);
  uint64_t dropped = 0;
  for (uint64_t f = 0; f < frames; ++f) dropped += s.FrameDropped(f) ? 1 : 0;
  nlohmann::json ev = nlohmann::json::array();
  for (const FaultEvent& e : s.events()) {
    nlohmann::json je = {{"kind", FaultKindName(e.kind)}, {"start_s", e.start}, {"end_s", e.end}};
    if (e.kind == FaultKind::kGust) je["wind_peak"] = Vec(e.wind_peak);
    ev.push_back(je);
  }
  nlohmann::json j;
  j["seed"] = o.seed;
  j["duration_s"] = o.duration;
  j["frames"] = frames;
  j["dropped_frames"] = dropped;
  j["events"] = ev;
  if (o.json) {
    PrintJson(j);
    return;
  }
  std::printf("fault schedule, seed %llu, %.0f s: %llu of %llu frames dropped, %zu events\n",
              static_cast<unsigned long long>(o.seed), o.duration,
              static_cast<unsigned long long>(dropped), static_cast<unsigned long long>(frames),
              s.events().size());
  for (const FaultEvent& e : s.events())
    std::printf("  %-9s %8.2f .. %8.2f s\n", FaultKindName(e.kind).c_str(), e.start, e.end);
}

void Setup(CLI::App& app) {
  auto* sim = app.add_subcommand(
      "sim",
      "Built-in simulator: worlds, rendered frames, feature-level frames, fault schedules.\n"
      "Examples:\n"
      "  amloc sim world --world lab\n"
      "  amloc sim render --world lab --body 0,0,1.2,0 -o frame.png --depth depth.png\n"
      "  amloc sim render --world stairs --body 1,0,1.2,0 --from-body 0.9,0,1.2,-5 --blur 4 "
      "--noise 2 -o blurred.png\n"
      "  amloc sim features --world lab --body 0,0,1.2,90 -o features.csv\n"
      "  amloc sim faults --seed 3 --all-on --duration 600 --json");
  sim->require_subcommand(1);

  {
    auto o = std::make_shared<WorldOptions>();
    auto* sub = sim->add_subcommand("world", "Describe a world (extent, start, textures, surfaces)");
    AddWorldOptions(sub, &o->world);
    sub->add_flag("--surfaces", o->surfaces, "List every surface");
    sub->add_flag("--json", o->json, "Print one JSON document on stdout");
    sub->callback([o] { RunWorld(*o); });
  }
  {
    auto o = std::make_shared<RenderCliOptions>();
    auto* sub = sim->add_subcommand(
        "render",
        "Render the AR.Drone forward camera (640x360, f = 560 px) by ray casting.\n"
        "Pose: --body x,y,z,yaw_deg (vehicle body; the camera looks along body x, its centre\n"
        "0.2 m ahead of the body origin as on the simulated vehicle) or --pose (world_from_cam);\n"
        "default: the vehicle at the world's start.");
    AddWorldOptions(sub, &o->world);
    sub->add_option("--pose", o->pose, "Camera pose world_from_cam: tx,ty,tz,qw,qx,qy,qz");
    sub->add_option("--body", o->body,
                    "Vehicle body pose x,y,z,yaw_deg (the camera 0.2 m ahead of it)");
    sub->add_option("--from-pose", o->from_pose, "Shutter-open camera pose (motion blur)");
    sub->add_option("--from-body", o->from_body, "Shutter-open body pose (motion blur)");
    sub->add_option("-o,--output", o->output, "Output grey PNG")->required();
    sub->add_option("--depth", o->depth_output, "Also write depth as 16-bit PNG in mm");
    sub->add_option("--noise", o->noise, "Gaussian pixel noise (grey levels)");
    sub->add_option("--blur", o->blur, "Motion-blur sub-frames (1 = none)");
    sub->add_option("--noise-seed", o->noise_seed, "Seed of the pixel noise");
    sub->add_option("--frame", o->frame, "Frame index (varies the noise)");
    sub->add_option("--threads", o->threads, "Rendering threads");
    sub->add_flag("--json", o->json, "Print one JSON document on stdout");
    sub->callback([o] { RunRender(*o); });
  }
  {
    auto o = std::make_shared<FeaturesCliOptions>();
    auto* sub = sim->add_subcommand(
        "features",
        "Feature-level frames: landmarks projected with occlusion and the recognition\n"
        "model (|cos alpha| x piecewise-linear scale), ground-truth ids. CSV columns:\n"
        "pose_id,landmark_id,x,y,x_true,y_true,depth,level,probability");
    AddWorldOptions(sub, &o->world);
    AddPoseOptions(sub, &o->pose, &o->poses);
    sub->add_option("--body", o->body,
                    "Vehicle body pose x,y,z,yaw_deg (the camera 0.2 m ahead of it)");
    sub->add_option("-o,--output", o->output, "Output CSV (default: stdout)");
    sub->add_option("--pixel-noise", o->pixel_noise, "Pixel noise sigma (px)");
    sub->add_option("--feature-seed", o->seed, "Seed of recognition draws and noise");
    sub->add_flag("--no-occlusion", o->no_occlusion, "Skip the occlusion ray casts");
    sub->add_flag("--no-recognition", o->no_recognition, "Detect every visible landmark");
    sub->add_flag("--json", o->json, "Print one JSON summary on stdout");
    sub->callback([o] { RunFeatures(*o); });
  }
  {
    auto o = std::make_shared<FaultsCliOptions>();
    auto* sub = sim->add_subcommand("faults", "Print a seeded fault schedule");
    sub->add_option("--seed", o->seed, "Seed");
    sub->add_flag("--all-on", o->all_on,
                  "Preset: 2% drops, lags 1..20 s every 5 min, 80+-40 ms latency, occlusions, "
                  "gusts");
    sub->add_option("--duration", o->duration, "Horizon (s)");
    sub->add_option("--drop", o->drop, "Frame drop probability");
    sub->add_option("--lag-rate", o->lag_rate, "Link lags per minute");
    sub->add_option("--lag-max", o->lag_max, "Longest lag (s)");
    sub->add_option("--latency", o->latency, "Video latency (s)");
    sub->add_option("--occlusion-rate", o->occlusion_rate, "Occlusions per minute");
    sub->add_option("--gust-rate", o->gust_rate, "Wind gusts per minute");
    sub->add_flag("--json", o->json, "Print one JSON document on stdout");
    sub->callback([o] { RunFaults(*o); });
  }
}

}  // namespace

AMLOC_REGISTER_COMMAND(sim, 90, Setup);

}  // namespace amloc::cli
