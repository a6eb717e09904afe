// `amloc fly`: the online flight mode (lib/amloc/online, docs/online.md).
//
//   amloc fly --world lab --goals FILE [--link sim] [--seed N] [--slam features|orb]
//             [--planner paper|naive] [--quality-source paper|d-opt|e-opt|t-opt]
//             [--realtime] [--max-duration S] -o DIR
//   amloc fly --link mavlink:udp://HOST:PORT --video URL --camera FILE|fx,fy,cx,cy,w,h
//             --goals FILE [--dry-run] -o DIR
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/parse.h"
#include "amloc/map/pose_io.h"
#include "amloc/online/control.h"
#include "amloc/online/feature_slam.h"
#include "amloc/online/flight_loop.h"
#include "amloc/online/real_links.h"
#include "amloc/online/sim_link.h"
#include "amloc/online/video_source.h"
#include "amloc/planning/quality_source.h"
#include "amloc/sim/faults.h"
#include "amloc/sim/world.h"
#include "amloc/slam/sequence.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

namespace fs = std::filesystem;
using namespace amloc::online;

struct FlyCliOptions {
  std::string preset;
  std::string command_line;  // CommandLineOf, for report.json
  std::string world = "lab";
  std::string goals;
  std::string link = "sim";
  int64_t seed = 1;
  std::string slam = "features";
  std::string planner = "paper";
  std::string quality_source = "paper";
  std::optional<double> criterion_threshold;
  bool or_paper_quality = false;
  double min_quality = 0.35;
  double improvement_quality = 0.4;
  bool paper_rules = false;
  bool exploration_memory = false;
  bool loss_memory = false;
  bool final_approach = false;
  int final_approach_attempts = online::FlightOptions().final_approach_attempts;
  int final_approach_min_found = online::FlightOptions().final_approach_min_found;
  int final_approach_retry_keyframes = online::FlightOptions().final_approach_retry_keyframes;
  double final_approach_min_ratio = online::FlightOptions().final_approach_min_ratio;
  bool final_approach_body_position = false;
  double final_approach_ratio_max_likelihood =
      online::FlightOptions().final_approach_ratio_max_likelihood;
  int final_approach_ratio_min_found = online::FlightOptions().final_approach_ratio_min_found;
  bool goal_space_exploration = false;
  bool goal_space_corridor = false;
  double goal_space_distance = 1.0;
  bool new_keyframe_exploration = false;
  double exploration_reach = 0.0;
  bool no_motion_prior = false;
  bool keyframes_when_good = false;
  double keyframe_distance = online::FeatureSlamOptions().keyframe_distance_m;
  double keyframe_angle = online::FeatureSlamOptions().keyframe_angle_deg;
  double reloc_max_rotation = 0.0;
  int reloc_gate_frames = online::FeatureSlamOptions().reloc_gate_frames;
  bool no_recovery_retreat = false;
  bool recovery_turn = false;
  int recovery_turn_yaws = online::FlightOptions().recovery_turn_yaws;
  double recovery_turn_dwell = online::FlightOptions().recovery_turn_dwell_s;
  double recovery_turn_delay = online::FlightOptions().recovery_turn_delay_s;
  bool no_accel_bias = false;
  // The flight loop's own defaults, so that --help and FlightOptions agree.
  double avoidance_trigger_margin = online::FlightOptions().avoidance_trigger_margin_m;
  double collision_margin = online::FlightOptions().collision_margin_m;
  double hold_damping = online::FlightOptions().hold_damping;
  double hold_damping_washout = online::FlightOptions().hold_damping_washout_s;
  bool hold_damping_from_zero = false;
  bool wind_antiwindup = false;
  double approach_gain = online::FlightOptions().approach_gain;
  double flight_damping = online::FlightOptions().flight_damping;
  double hold_damping_sigmas = online::FlightOptions().hold_damping_sigmas;
  double fix_sigma_good = online::FlightOptions().fix_sigma_good_m;
  double fix_sigma_poor = online::FlightOptions().fix_sigma_poor_m;
  bool fix_sigma_from_tracker = false;
  std::string navdata;  // "", velocity, altitude, velocity,altitude
  double navdata_velocity_sigma = online::FlightOptions().navdata_velocity_sigma_mps;
  double navdata_altitude_sigma = online::FlightOptions().navdata_altitude_sigma_m;
  std::string navdata_map;  // "", velocity, altitude, velocity,altitude
  double navdata_map_sigma = online::FlightOptions().navdata_map_sigma;
  double imu_consistency_window = online::FlightOptions().imu_consistency_window_s;
  double imu_consistency_sigmas = online::FlightOptions().imu_consistency_sigmas;
  bool scale_estimation = false;
  int scale_min_windows = ScaleEstimatorOptions().min_windows;
  double scale_max_sigma = ScaleEstimatorOptions().max_relative_sigma;
  double scale_max_sigma_per_correction = ScaleEstimatorOptions().max_sigma_per_correction;
  double start_rest_sigmas = online::FlightOptions().start_rest_sigmas;
  double narrow_collision_margin = online::FlightOptions().narrow_collision_margin_m;
  bool realtime = false;
  double max_duration = 600.0;
  std::string output;
  std::string faults = "none";
  std::string free_size = "1.2,1.6,2.0";
  std::string start;
  double replan_period = 10.0;
  std::string init_direction = "left";
  std::string dead_reckoning = "auto";
  std::string commands;
  std::string control;
  int snapshot_every = 5;
  double resolution = 0.1;
  bool free_subcells = false;
  bool free_subcells_targets = false;
  bool free_subcells_narrow = false;
  ViewCarvingCli view_carving;
  bool no_plots = false;
  bool json = false;
  // Real links.
  std::string drone_host;
  int drone_port = 0, local_port = 0, state_port = 0, video_port = 0;
  bool dry_run = false;
  std::string video;   // MAVLink: the vehicle's video stream URL
  double video_latency = 0.0;  // s, capture to decode (real links' video)
  std::string camera;  // camera file or fx,fy,cx,cy,w,h
};

Eigen::Vector3d ParseTriple(const std::string& text, const std::string& option) {
  const auto f = SplitDelimited(text, ',');
  if (f.size() != 3) throw InputError(option, "", option, "expected three numbers a,b,c");
  const ParseContext ctx{option, ""};
  return Eigen::Vector3d(ParseDouble(f[0], ctx, "1"), ParseDouble(f[1], ctx, "2"),
                         ParseDouble(f[2], ctx, "3"));
}

// --camera: a camera file (amloc slam's formats, slam/sequence.h) or inline
// "fx,fy,cx,cy,w,h" (pinhole, no distortion; cx, cy in OpenCV's convention,
// the centre of the top-left pixel at (0, 0), as in the text calib files:
// 0.5 is added to follow amloc's).
Camera ParseFlyCamera(const std::string& value) {
  if (fs::exists(value)) return slam::ReadCameraFile(value);
  const auto f = SplitDelimited(value, ',');
  if (f.size() != 6) {
    throw InputError("--camera", "", "camera",
                     "'" + value + "' is neither a camera file nor fx,fy,cx,cy,w,h");
  }
  const ParseContext ctx{"--camera", ""};
  const double fx = ParseDouble(f[0], ctx, "fx"), fy = ParseDouble(f[1], ctx, "fy");
  const double cx = ParseDouble(f[2], ctx, "cx"), cy = ParseDouble(f[3], ctx, "cy");
  const int64_t w = ParseInt(f[4], ctx, "w"), h = ParseInt(f[5], ctx, "h");
  if (w <= 0 || h <= 0 || w > 100000 || h > 100000)
    throw InputError("--camera", "", "w,h", "image size must be positive");
  Camera camera = Camera::Pinhole(1, static_cast<int>(w), static_cast<int>(h), fx, fy, cx + 0.5,
                                  cy + 0.5);
  std::string field;
  const std::string why = camera.Check(&field);
  if (!why.empty()) throw InputError("--camera", "", field, why);
  return camera;
}

std::string Quote(const std::string& x) {
  std::string q = "'";
  for (char c : x) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// tools/plot_flight.py next to the built-in worlds' source tree, or
// $AMLOC_PLOT_FLIGHT.
std::string PlotScript() {
  if (const char* env = std::getenv("AMLOC_PLOT_FLIGHT")) return env;
  const fs::path p = fs::path(sim::BuiltinWorldsDir()) / ".." / ".." / "tools" / "plot_flight.py";
  return fs::exists(p) ? fs::weakly_canonical(p).string() : std::string();
}

// `amloc fly --preset NAME` (docs/online.md, "Presets"): the option sets the
// flight experiments found best, so that a flight needs no dozen flags. Each
// is the variant of experiments/flight/ named in its comment; an option
// given on the command line wins over the preset's.
struct FlyPreset {
  const char* name;
  const char* summary;
  std::vector<PresetEntry> common, features, orb;  // features / orb: by --slam
};

const std::vector<PresetEntry>& CalibratedEntries() {
  // Variant paper-q-fa-subn (experiments.yaml, the main batch): the paper's
  // planner with thresholds calibrated on our simulator, the final approach
  // on tracking, sub-cell free evidence in the narrow-margin cycle.
  static const std::vector<PresetEntry> e = {
      {"--planner", "paper"},        {"--new-keyframe-exploration", ""},
      {"--min-quality", "0.20"},     {"--improve-quality", "0.25"},
      {"--final-approach", ""},      {"--free-subcells-narrow", ""}};
  return e;
}

const std::vector<FlyPreset>& FlyPresets() {
  static const std::vector<FlyPreset> presets = {
      {"calibrated", "the main batch's variant paper-q-fa-subn", CalibratedEntries(), {}, {}},
      {"recommended",
       "the best variants of sessions 18-23: features paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc, "
       "orb orb-paper-q-fa-subn-nav-fs-ic-vc",
       CalibratedEntries(),
       {{"--final-approach-retry-keyframes", "2"},
        {"--final-approach-min-ratio", "0.4"},
        {"--final-approach-body-position", ""},
        {"--recovery-turn", ""},
        {"--keyframes-when-good", ""},
        {"--view-carving", ""},
        {"--flight-damping", "1"},
        {"--scale-estimation", ""}},
       {{"--navdata", "velocity,altitude"},
        {"--fix-sigma-good", "0.05"},
        {"--fix-sigma-poor", "0.15"},
        {"--imu-consistency-window", "1"},
        {"--view-carving", ""}}},
  };
  return presets;
}

std::vector<PresetEntry> PresetEntries(const FlyPreset& p, const std::string& slam) {
  std::vector<PresetEntry> e = p.common;
  const auto& extra = slam == "orb" ? p.orb : p.features;
  e.insert(e.end(), extra.begin(), extra.end());
  return e;
}

void Run(const FlyCliOptions& o) {
  if (o.output.empty()) throw InputError("-o", "", "output", "an output directory is required");
  if (o.seed < 0) throw InputError("--seed", "", "seed", "must be >= 0");
  if (!(o.max_duration > 0)) throw InputError("--max-duration", "", "max-duration", "must be > 0");
  if (o.slam != "features" && o.slam != "orb")
    throw InputError("--slam", "", "slam", "must be features or orb");
  if (o.planner != "paper" && o.planner != "naive")
    throw InputError("--planner", "", "planner", "must be paper or naive");
  const auto quality_source = QualitySourceFromName(o.quality_source);
  if (!quality_source)
    throw InputError("--quality-source", "", "quality-source",
                     "must be paper, d-opt, e-opt or t-opt");
  if (o.criterion_threshold && !std::isfinite(*o.criterion_threshold))
    throw InputError("--criterion-threshold", "", "criterion-threshold", "must be finite");
  if (o.criterion_threshold && *quality_source == QualitySource::kPaper)
    throw InputError("--criterion-threshold", "", "criterion-threshold",
                     "needs --quality-source d-opt, e-opt or t-opt");
  if (o.or_paper_quality && *quality_source == QualitySource::kPaper)
    throw InputError("--or-paper-quality", "", "or-paper-quality",
                     "needs --quality-source d-opt, e-opt or t-opt");
  if (o.faults != "none" && o.faults != "all-on")
    throw InputError("--faults", "", "faults", "must be none or all-on");
  if (o.init_direction != "left" && o.init_direction != "right")
    throw InputError("--init-direction", "", "init-direction", "must be left or right");
  if (o.dead_reckoning != "auto" && o.dead_reckoning != "imu" && o.dead_reckoning != "odometry")
    throw InputError("--dead-reckoning", "", "dead-reckoning", "must be auto, imu or odometry");
  if (o.paper_rules && o.new_keyframe_exploration)
    throw InputError("--new-keyframe-exploration", "", "new-keyframe-exploration",
                     "contradicts --paper-rules (which turns it off)");
  if (!(o.exploration_reach == 0.0 || o.exploration_reach > 1.0))
    throw InputError("--exploration-reach", "", "exploration-reach", "must be 0 (off) or > 1");
  if (o.exploration_reach > 0.0 && !o.new_keyframe_exploration)
    throw InputError("--exploration-reach", "", "exploration-reach",
                     "needs --new-keyframe-exploration (it searches for a new keyframe)");
  if (o.paper_rules && o.exploration_memory)
    throw InputError("--exploration-memory", "", "exploration-memory",
                     "contradicts --paper-rules (which turns it off)");
  if (o.paper_rules && o.final_approach)
    throw InputError("--final-approach", "", "final-approach",
                     "contradicts --paper-rules (the paper's rules only)");
  if (o.final_approach_attempts < 0)
    throw InputError("--final-approach-attempts", "", "final-approach-attempts",
                     "must be a count >= 0");
  if (o.final_approach_retry_keyframes < 0)
    throw InputError("--final-approach-retry-keyframes", "", "final-approach-retry-keyframes",
                     "must be a count >= 0");
  if (!(o.final_approach_min_ratio >= 0 && o.final_approach_min_ratio <= 1))
    throw InputError("--final-approach-min-ratio", "", "final-approach-min-ratio",
                     "must be a share in [0, 1]");
  if (!(o.final_approach_ratio_max_likelihood >= 0) ||
      !std::isfinite(o.final_approach_ratio_max_likelihood))
    throw InputError("--final-approach-ratio-max-likelihood", "",
                     "final-approach-ratio-max-likelihood", "must be a number >= 0");
  if (o.final_approach_ratio_min_found < 0)
    throw InputError("--final-approach-ratio-min-found", "", "final-approach-ratio-min-found",
                     "must be a count >= 0");
  if (o.final_approach_min_found < 0)
    throw InputError("--final-approach-min-found", "", "final-approach-min-found",
                     "must be a count >= 0");
  {
    const FlightOptions d;
    for (const auto& [name, changed] :
         {std::pair<const char*, bool>{"--final-approach-attempts",
                                       o.final_approach_attempts != d.final_approach_attempts},
          {"--final-approach-min-found", o.final_approach_min_found != d.final_approach_min_found},
          {"--final-approach-retry-keyframes",
           o.final_approach_retry_keyframes != d.final_approach_retry_keyframes},
          {"--final-approach-min-ratio", o.final_approach_min_ratio != d.final_approach_min_ratio},
          {"--final-approach-body-position", o.final_approach_body_position},
          {"--final-approach-ratio-max-likelihood",
           o.final_approach_ratio_max_likelihood != d.final_approach_ratio_max_likelihood},
          {"--final-approach-ratio-min-found",
           o.final_approach_ratio_min_found != d.final_approach_ratio_min_found}})
      if (changed && !o.final_approach)
        throw InputError(name, "", name + 2, "needs --final-approach (the approach it changes is off)");
  }
  if (!(o.keyframe_distance > 0.0))
    throw InputError("--keyframe-distance", "", "keyframe-distance", "must be > 0");
  if (!(o.keyframe_angle > 0.0 && o.keyframe_angle < 180.0))
    throw InputError("--keyframe-angle", "", "keyframe-angle", "must be in (0, 180)");
  if (o.slam != "features") {
    const online::FeatureSlamOptions defaults;
    if (o.keyframe_distance != defaults.keyframe_distance_m)
      throw InputError("--keyframe-distance", "", "keyframe-distance",
                       "applies to --slam features only");
    if (o.keyframe_angle != defaults.keyframe_angle_deg)
      throw InputError("--keyframe-angle", "", "keyframe-angle",
                       "applies to --slam features only");
  }
  if (o.keyframes_when_good && o.slam != "features")
    throw InputError("--keyframes-when-good", "", "keyframes-when-good",
                     "is an option of --slam features (the ORB front end keeps its own rule)");
  if (!(o.reloc_max_rotation >= 0) || !(o.reloc_max_rotation < 180))
    throw InputError("--reloc-max-rotation", "", "reloc-max-rotation",
                     "must be an angle in [0, 180) degrees (0: off)");
  if (o.reloc_gate_frames < 2)
    throw InputError("--reloc-gate-frames", "", "reloc-gate-frames", "must be a count >= 2");
  if (o.reloc_max_rotation > 0 && o.slam != "features")
    throw InputError("--reloc-max-rotation", "", "reloc-max-rotation",
                     "is an option of --slam features (the ORB front end relocalises its own way)");
  if (o.recovery_turn_yaws < 2)
    throw InputError("--recovery-turn-yaws", "", "recovery-turn-yaws", "must be a count >= 2");
  if (!(o.recovery_turn_dwell > 0) || !std::isfinite(o.recovery_turn_dwell))
    throw InputError("--recovery-turn-dwell", "", "recovery-turn-dwell", "must be a time > 0 (s)");
  if (!(o.recovery_turn_delay >= 0) || !std::isfinite(o.recovery_turn_delay))
    throw InputError("--recovery-turn-delay", "", "recovery-turn-delay", "must be a time >= 0 (s)");
  {
    const FlightOptions d;
    for (const auto& [name, changed] :
         {std::pair<const char*, bool>{"--recovery-turn-yaws",
                                       o.recovery_turn_yaws != d.recovery_turn_yaws},
          {"--recovery-turn-dwell", o.recovery_turn_dwell != d.recovery_turn_dwell_s},
          {"--recovery-turn-delay", o.recovery_turn_delay != d.recovery_turn_delay_s}})
      if (changed && !o.recovery_turn)
        throw InputError(name, "", name + 2, "needs --recovery-turn (the turn it changes is off)");
  }
  if (o.paper_rules && o.loss_memory)
    throw InputError("--loss-memory", "", "loss-memory",
                     "contradicts --paper-rules (the paper's rules only)");
  if (!(o.hold_damping_washout > 0 && std::isfinite(o.hold_damping_washout)))
    throw InputError("--hold-damping-washout", "", "hold-damping-washout",
                     "must be a time > 0 (s)");
  if (o.hold_damping_from_zero && !(o.hold_damping > 0))
    throw InputError("--hold-damping-from-zero", "", "hold-damping-from-zero",
                     "needs --hold-damping > 0 (the damping it changes is off)");
  if (!(o.hold_damping_sigmas >= 0) || !std::isfinite(o.hold_damping_sigmas))
    throw InputError("--hold-damping-sigmas", "", "hold-damping-sigmas", "must be a number >= 0");
  if (o.hold_damping_sigmas > 0 && !(o.hold_damping > 0))
    throw InputError("--hold-damping-sigmas", "", "hold-damping-sigmas",
                     "needs --hold-damping > 0 (the damping it changes is off)");
  for (const auto& [name, v] : {std::pair<const char*, double>{"--fix-sigma-good", o.fix_sigma_good},
                                 {"--fix-sigma-poor", o.fix_sigma_poor}})
    if (!(v > 0) || !std::isfinite(v))
      throw InputError(name, "", name + 2, "must be a standard deviation > 0 (m)");
  for (const auto& [name, v] : {std::pair<const char*, const std::string&>{"--navdata", o.navdata},
                                 {"--navdata-map", o.navdata_map}})
    if (!v.empty() && v != "velocity" && v != "altitude" && v != "velocity,altitude" &&
        v != "altitude,velocity")
      throw InputError(name, "", name + 2,
                       "'" + v + "' is not one of velocity, altitude, velocity,altitude");
  for (const auto& [name, v] :
       {std::pair<const char*, double>{"--navdata-velocity-sigma", o.navdata_velocity_sigma},
        {"--navdata-altitude-sigma", o.navdata_altitude_sigma},
        {"--navdata-map-sigma", o.navdata_map_sigma}})
    if (!(v > 0) || !std::isfinite(v))
      throw InputError(name, "", name + 2, "must be a standard deviation > 0");
  if (!(o.imu_consistency_window >= 0) || !std::isfinite(o.imu_consistency_window))
    throw InputError("--imu-consistency-window", "", "imu-consistency-window",
                     "must be a time >= 0 (s; 0: off)");
  if (!(o.imu_consistency_sigmas > 0) || !std::isfinite(o.imu_consistency_sigmas))
    throw InputError("--imu-consistency-sigmas", "", "imu-consistency-sigmas",
                     "must be a number > 0");
  if (o.scale_min_windows < 2)
    throw InputError("--scale-min-windows", "", "scale-min-windows",
                     "must be >= 2 (got " + std::to_string(o.scale_min_windows) + ")");
  if (!(o.scale_max_sigma > 0) || !std::isfinite(o.scale_max_sigma))
    throw InputError("--scale-max-sigma", "", "scale-max-sigma", "must be a number > 0");
  if (!(o.scale_max_sigma_per_correction >= 0) || !std::isfinite(o.scale_max_sigma_per_correction))
    throw InputError("--scale-max-sigma-per-correction", "", "scale-max-sigma-per-correction",
                     "must be a number >= 0");
  if (!(o.start_rest_sigmas >= 0) || !std::isfinite(o.start_rest_sigmas))
    throw InputError("--start-rest-sigmas", "", "start-rest-sigmas", "must be a number >= 0");
  if (fs::exists(o.output) && !fs::is_directory(o.output))
    throw InputError(o.output, "", "-o", "exists and is not a directory");

  const bool sim_link = o.link == "sim";
  const bool mavlink_link = o.link == "mavlink" || o.link.rfind("mavlink:", 0) == 0;
  if (sim_link && (!o.video.empty() || !o.camera.empty()))
    throw InputError(o.video.empty() ? "--camera" : "--video", "", "link",
                     "--video and --camera are for real links (the simulator has its camera)");
  if (!o.video.empty() && !mavlink_link)
    throw InputError("--video", "", "video",
                     "--video URL is for mavlink links (the Tello's video is on --video-port)");
  if (mavlink_link && !o.video.empty() && o.camera.empty())
    throw InputError("--camera", "", "camera",
                     "--video needs the camera's intrinsics: --camera FILE or fx,fy,cx,cy,w,h");
  if (mavlink_link && o.video.empty() && !o.camera.empty())
    throw InputError("--video", "", "video",
                     "--camera given without --video URL: the mavlink link carries no video "
                     "of its own");
  if (!o.video.empty() && ClassifyVideoUrl(o.video) == VideoUrlKind::kFile &&
      !fs::is_regular_file(o.video))
    throw InputError(o.video, "", "video", "no such video file (and not a URL: udp://, rtsp://, "
                                           "FILE.sdp, /dev/videoN)");
  if (sim_link && o.video_latency != 0.0)
    throw InputError("--video-latency", "", "video-latency",
                     "is for real links' video (the simulator stamps its frames at capture)");
  if (mavlink_link && o.video.empty() && o.video_latency != 0.0)
    throw InputError("--video-latency", "", "video-latency",
                     "given without --video URL: the mavlink link then has no video");
  std::optional<Camera> camera;
  if (!o.camera.empty()) camera = ParseFlyCamera(o.camera);
  std::unique_ptr<sim::World> world;
  if (sim_link) world = std::make_unique<sim::World>(sim::LoadWorld(o.world, static_cast<uint64_t>(o.seed)));

  std::vector<Goal> goals;
  if (!o.goals.empty()) {
    goals = GoalsFromPoses(ReadPosesCsv(o.goals));
    if (goals.empty()) throw InputError(o.goals, "", "", "no goals in the file");
  } else if (world) {
    goals = BuiltinGoals(*world);
  } else {
    throw InputError("--goals", "", "goals", "required with a real link");
  }

  FlightOptions fo;
  fo.localizer.kind = o.slam;
  fo.localizer.features.seed = static_cast<uint64_t>(o.seed);
  fo.localizer.features.motion_prior = !o.no_motion_prior;
  fo.localizer.features.keyframes_when_good_only = o.keyframes_when_good;
  fo.localizer.features.keyframe_distance_m = o.keyframe_distance;
  fo.localizer.features.keyframe_angle_deg = o.keyframe_angle;
  fo.localizer.features.reloc_max_rotation_deg = o.reloc_max_rotation;
  fo.localizer.features.reloc_gate_frames = o.reloc_gate_frames;
  fo.recovery_retreat = !o.no_recovery_retreat;
  fo.recovery_turn = o.recovery_turn;
  fo.recovery_turn_yaws = o.recovery_turn_yaws;
  fo.recovery_turn_dwell_s = o.recovery_turn_dwell;
  fo.recovery_turn_delay_s = o.recovery_turn_delay;
  fo.dead_reckoning_filter.estimate_accel_bias = !o.no_accel_bias;
  fo.hold_damping = o.hold_damping;
  fo.hold_damping_washout_s = o.hold_damping_washout;
  fo.hold_damping_from_zero = o.hold_damping_from_zero;
  fo.wind_antiwindup = o.wind_antiwindup;
  fo.approach_gain = o.approach_gain;
  fo.flight_damping = o.flight_damping;
  fo.hold_damping_sigmas = o.hold_damping_sigmas;
  fo.fix_sigma_good_m = o.fix_sigma_good;
  fo.fix_sigma_poor_m = o.fix_sigma_poor;
  fo.fix_sigma_from_tracker = o.fix_sigma_from_tracker;
  fo.navdata_velocity = o.navdata.find("velocity") != std::string::npos;
  fo.navdata_altitude = o.navdata.find("altitude") != std::string::npos;
  fo.navdata_velocity_sigma_mps = o.navdata_velocity_sigma;
  fo.navdata_altitude_sigma_m = o.navdata_altitude_sigma;
  fo.navdata_map_velocity = o.navdata_map.find("velocity") != std::string::npos;
  fo.navdata_map_altitude = o.navdata_map.find("altitude") != std::string::npos;
  fo.navdata_map_sigma = o.navdata_map_sigma;
  fo.imu_consistency_window_s = o.imu_consistency_window;
  fo.imu_consistency_sigmas = o.imu_consistency_sigmas;
  fo.scale_estimation = o.scale_estimation;
  fo.scale.min_windows = o.scale_min_windows;
  fo.scale.max_relative_sigma = o.scale_max_sigma;
  fo.scale.max_sigma_per_correction = o.scale_max_sigma_per_correction;
  fo.start_rest_sigmas = o.start_rest_sigmas;
  fo.avoidance_trigger_margin_m = o.avoidance_trigger_margin;
  fo.collision_margin_m = o.collision_margin;
  fo.narrow_collision_margin_m = o.narrow_collision_margin;
  fo.localizer.orb.seed = static_cast<uint64_t>(o.seed);
  fo.planner = o.planner;
  fo.planner_options.quality_source = *quality_source;
  fo.planner_options.criterion_threshold = o.criterion_threshold;
  fo.planner_options.quality_max_with_paper = o.or_paper_quality;
  fo.planner_options.min_quality = o.min_quality;
  fo.planner_options.improvement_quality = o.improvement_quality;
  if (o.new_keyframe_exploration) {
    // The feature SLAM's own keyframe rule.
    fo.planner_options.exploration_keyframe_distance = fo.localizer.features.keyframe_distance_m;
    fo.planner_options.exploration_keyframe_angle =
        fo.localizer.features.keyframe_angle_deg * M_PI / 180.0;
  }
  fo.planner_options.exploration_reach = o.exploration_reach;
  fo.exploration_memory = o.exploration_memory;
  fo.loss_memory = o.loss_memory;
  fo.final_approach_on_tracking = o.final_approach;
  fo.final_approach_attempts = o.final_approach_attempts;
  fo.final_approach_min_found = o.final_approach_min_found;
  fo.final_approach_retry_keyframes = o.final_approach_retry_keyframes;
  fo.final_approach_min_ratio = o.final_approach_min_ratio;
  fo.final_approach_body_position = o.final_approach_body_position;
  fo.final_approach_ratio_max_likelihood = o.final_approach_ratio_max_likelihood;
  fo.final_approach_ratio_min_found = o.final_approach_ratio_min_found;
  fo.planner_options.goal_space_exploration = o.goal_space_exploration;
  fo.planner_options.goal_space_corridor = o.goal_space_corridor;
  fo.planner_options.goal_space_distance = o.goal_space_distance;
  if (o.paper_rules) {
    fo.planner_options.exploration_keyframe_distance = 0.0;
    fo.planner_options.exploration_keyframe_angle = 0.0;
    fo.planner_options.goal_yaw_tiebreak = false;
    fo.exploration_memory = false;
  }
  fo.occupancy.initial_free_size = ParseTriple(o.free_size, "--free-size");
  fo.occupancy.resolution = o.resolution;
  fo.occupancy.free_subcells = o.free_subcells || o.free_subcells_targets || o.free_subcells_narrow;
  fo.subcells_narrow_only = o.free_subcells_narrow;
  ApplyViewCarvingOptions(o.view_carving, &fo.occupancy);
  fo.planner_options.trajectory_cell_test = o.free_subcells_targets;
  fo.max_duration_s = o.max_duration;
  fo.replan_period_s = o.replan_period;
  fo.init_direction = o.init_direction == "left" ? 1.0 : -1.0;
  fo.dead_reckoning = o.dead_reckoning;
  fo.snapshot_every = o.snapshot_every;
  fo.realtime = o.realtime;
  fo.progress = true;
  fo.output_dir = o.output;
  fo.command_line = o.command_line;

  std::unique_ptr<DroneLink> link;
  if (sim_link) {
    SimLinkOptions so = DefaultSimLinkOptions(static_cast<uint64_t>(o.seed), o.slam == "features",
                                              o.slam == "orb");
    if (o.faults == "all-on") {
      const uint64_t fault_seed = so.drone.faults.seed;
      so.drone.faults = sim::FaultOptions::AllOn(fault_seed);
    }
    so.drone.faults.horizon_s = o.max_duration + 300.0;
    fo.start_position = world->start_position;
    fo.start_yaw = world->start_yaw;
    fo.camera_offset = so.drone.vehicle.camera_offset;
    link = std::make_unique<SimDroneLink>(*world, so);
  } else {
    RealLinkOptions ro;
    ro.drone_host = o.drone_host;
    ro.drone_port = o.drone_port;
    ro.local_port = o.local_port;
    ro.state_port = o.state_port;
    ro.video_port = o.video_port;
    ro.dry_run = o.dry_run;
    ro.video_url = o.video;
    ro.video_latency_s = o.video_latency;
    ro.camera = camera;
    link = MakeRealLink(o.link, ro);
    link->set_dry_run(o.dry_run);
    fo.start_position = Eigen::Vector3d(0, 0, 1.0);
    fo.start_yaw = 0.0;
    fo.camera_offset = Eigen::Vector3d(0.05, 0, 0);
  }
  if (!o.start.empty()) {
    const auto f = SplitDelimited(o.start, ',');
    if (f.size() != 4) throw InputError("--start", "", "start", "expected x,y,z,yaw_deg");
    const ParseContext ctx{"--start", ""};
    fo.start_position = Eigen::Vector3d(ParseDouble(f[0], ctx, "x"), ParseDouble(f[1], ctx, "y"),
                                        ParseDouble(f[2], ctx, "z"));
    fo.start_yaw = ParseDouble(f[3], ctx, "yaw_deg") * M_PI / 180.0;
  }
  const std::string problem = fo.Check();
  if (!problem.empty()) throw InputError("amloc fly", "", "", problem);

  // Before the output folder, so that a bad path leaves nothing behind.
  std::unique_ptr<ControlSocket> control;
  if (!o.control.empty()) {
    control = std::make_unique<ControlSocket>(o.control);
    std::fprintf(stderr, "amloc fly: control socket %s (one command per line: %s)\n",
                 o.control.c_str(), "pause, resume, stop, estop, takeover, release, goal, status");
  }
  const bool created_output = !fs::exists(o.output);
  fs::create_directories(o.output);
  FlightLoop loop(link.get(), fo, world.get());
  // Client commands (online/control.h): --commands FILE, lines appended
  // while flying, read once per tick; --control PATH, a Unix-domain socket
  // polled once per tick, one reply per line.
  std::streamoff commands_offset = 0;
  int64_t commands_line = 0;
  int64_t control_commands = 0;  // lines received on the socket, all clients
  int64_t next_goal_id = 1000;
  TickRecord last_tick;
  bool have_tick = false;
  auto run_command = [&](const std::string& line, const std::string& source,
                         const std::string& record) {
    try {
      return ApplyControlCommand(ParseControlCommand(line, source, record), &loop, &next_goal_id,
                                 have_tick ? &last_tick : nullptr);
    } catch (const InputError& e) {
      return std::string("error: ") + e.what();
    }
  };
  if (!o.commands.empty() || control) {
    loop.on_tick = [&](const TickRecord& tick) {
      last_tick = tick;
      have_tick = true;
      if (control) {
        control->Poll([&](const std::string& line) {
          return run_command(line, o.control, "command " + std::to_string(++control_commands));
        });
      }
      if (o.commands.empty()) return;
      std::ifstream in(o.commands);
      if (!in) return;
      in.seekg(commands_offset);
      std::string line;
      while (in.good() && std::getline(in, line)) {
        if (in.eof()) break;  // an incomplete last line: read it next time
        commands_offset = in.tellg();
        const std::string reply =
            run_command(line, o.commands, "line " + std::to_string(++commands_line));
        // The file has no one to answer: errors and status lines go to stderr.
        if (reply.rfind("error: ", 0) == 0)
          std::fprintf(stderr, "amloc fly: %s (ignored)\n", reply.c_str());
        else if (!reply.empty() && reply != "ok")
          std::fprintf(stderr, "amloc fly: %s\n", reply.c_str());
      }
    };
  }
  FlightReport r;
  try {
    r = loop.Run(goals);
  } catch (...) {
    // No flight (e.g. the drone did not answer): leave no empty directory.
    std::error_code ec;
    if (created_output && fs::is_empty(o.output, ec)) fs::remove(o.output, ec);
    throw;
  }

  std::vector<std::string> plots;
  if (!o.no_plots) {
    const std::string script = PlotScript();
    if (script.empty()) {
      std::fprintf(stderr, "amloc fly: plots skipped: tools/plot_flight.py not found "
                           "(set AMLOC_PLOT_FLIGHT)\n");
    } else {
      const std::string cmd = "/usr/bin/python3 " + Quote(script) + " " + Quote(o.output) + " 1>&2";
      if (std::system(cmd.c_str()) != 0)
        std::fprintf(stderr, "amloc fly: plots failed (/usr/bin/python3 %s %s)\n", script.c_str(),
                     o.output.c_str());
      else
        for (const char* p : {"top_view.png", "modes.png", "quality.png"})
          if (fs::exists(fs::path(o.output) / p)) plots.push_back((fs::path(o.output) / p).string());
    }
  }

  if (o.json) {
    std::ifstream in(fs::path(o.output) / "report.json");
    std::stringstream ss;
    ss << in.rdbuf();
    nlohmann::json j = nlohmann::json::parse(ss.str());
    j["output"] = o.output;
    j["plots"] = plots;
    PrintJson(j);
    return;
  }
  std::printf("flight %s: %zu of %zu goals in %.1f s (simulated), %s\n",
              r.success ? "succeeded" : "failed", r.goals_reached, r.goals_total, r.duration_s,
              r.end_reason.c_str());
  std::printf("  collisions %llu, localization losses %lld (recoveries %lld, relocalised %lld), "
              "exploration entries %lld, planner cycles %lld\n",
              static_cast<unsigned long long>(r.collisions),
              static_cast<long long>(r.localization_losses), static_cast<long long>(r.recoveries),
              static_cast<long long>(r.relocalisations),
              static_cast<long long>(r.exploration_entries),
              static_cast<long long>(r.planner_cycles));
  std::printf("  map %zu keyframes, %zu points", r.map_keyframes, r.map_points);
  if (r.map_wall_rms_m) std::printf(", RMS to walls %.3f m", *r.map_wall_rms_m);
  if (r.map_wall_median_m && r.map_wall_far_share)
    std::printf(" (median %.3f m, %.1f %% beyond %.1f m)", *r.map_wall_median_m,
                100.0 * *r.map_wall_far_share, kMapWallFarM);
  if (r.position_rmse_m) std::printf(", position RMSE %.3f m", *r.position_rmse_m);
  if (!r.goal_true_errors_m.empty()) {
    std::printf("\n  true distance from each reached goal (m):");
    for (size_t i = 0; i < r.goal_true_errors_m.size(); ++i)
      std::printf("%s %.2f", i ? "," : "", r.goal_true_errors_m[i]);
    std::printf(" (reached on the estimate, within %.2f m)", r.goal_tolerance_m);
  }
  if (!r.goal_view_landmarks.empty()) {
    std::printf("\n  the world's landmarks in each goal's view:");
    for (size_t i = 0; i < r.goal_view_landmarks.size(); ++i)
      std::printf("%s %lld", i ? "," : "", static_cast<long long>(r.goal_view_landmarks[i]));
    std::printf(" (below about 40 rarely reached: docs/flight-experiments.md, 'Session 14')");
  }
  if (o.scale_estimation) {
    std::printf("\n  metric scale: %lld correction(s), map scaled by %.4f in all",
                static_cast<long long>(r.scale_corrections), r.scale_applied);
    if (r.scale_lambda)
      std::printf("; IMU estimate at the end %.4f +- %.4f over %lld windows", *r.scale_lambda,
                  *r.scale_sigma, static_cast<long long>(r.scale_windows));
  }
  std::printf("\n  link silences %lld (%.1f s), wall time %.1f s\n",
              static_cast<long long>(r.link_silences), r.link_silence_s, r.wall_time_s);
  std::printf("  written: %s/{report.json,ticks.csv,plans.csv,map.amap,octomap.bt,maps/}%s\n",
              o.output.c_str(), plots.empty() ? "" : " + PNG plots");
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand("fly", "Fly a drone (simulated by default) to goal poses");
  sub->footer(
      "The online flight mode (paper Sec. V-VI): frames -> SLAM -> map + OctoMap -> planner\n"
      "(every 10 s and on any mode change) -> pose controller -> velocity commands. Take-off,\n"
      "then a sideways initialisation manoeuvre gives the first two keyframes and the metric\n"
      "scale. Modes, emergencies first: localization recovery (lost: back toward the closest\n"
      "keyframe on IMU dead reckoning), collision avoidance, localization improvement,\n"
      "strategic exploration, goal striving.\n\n"
      "Goals: pose CSV (id,tx,ty,tz,qw,qx,qy,qz) of the body (x forward, z up) in the world's\n"
      "z-up frame; position and yaw are used. Without --goals, a short built-in list.\n"
      "DIR receives report.json, ticks.csv (per tick), plans.csv (per planning cycle),\n"
      "map.amap + octomap.bt (final), maps/ (snapshots as the flight goes), keyframes.csv,\n"
      "map_points.csv, scene.json and the plots top_view.png, modes.png, quality.png\n"
      "(docs/online.md describes every field).\n\n"
      "Examples:\n"
      "  amloc fly --world lab -o out/fly\n"
      "  amloc fly --world lab --goals datasets/goals/lab_360.csv --seed 3 -o out/lab360\n"
      "  amloc fly --preset recommended --world stairs --goals datasets/goals/stairs_upper.csv \\\n"
      "      --free-size 1.2,1.6,2 -o out/stairs\n"
      "  amloc fly --world stairs --goals datasets/goals/stairs_upper.csv --planner naive -o out/s\n"
      "  amloc fly --world random --seed 17 --faults all-on --max-duration 300 -o out/r17\n"
      "  amloc fly --world lab --slam orb --max-duration 120 -o out/orb\n"
      "  amloc fly --link tello --goals goals.csv --dry-run -o out/tello\n"
      "  amloc fly --link mavlink:udp://:14540 --video udp://@0.0.0.0:5600 --camera cam.yaml \\\n"
      "      --slam orb --goals goals.csv --dry-run -o out/px4\n"
      "  amloc fly --link mavlink:udp://:14540 --video px4.sdp --camera 277,277,160,120,320,240 \\\n"
      "      --slam orb --goals goals.csv -o out/px4\n\n"
      "MAVLink carries no video: --video URL names the vehicle's stream (raw H.264 datagrams\n"
      "udp://@0.0.0.0:PORT, rtsp://..., an SDP file for RTP such as PX4 SITL's UDP 5600,\n"
      "/dev/videoN, or a video file played in real time; docs/links.md) and --camera its\n"
      "intrinsics: a camera file as for amloc slam (YAML model/width/height/params, EuRoC\n"
      "sensor.yaml) or fx,fy,cx,cy,w,h (pinhole, OpenCV pixel convention). Frames are resized\n"
      "to w x h. A mavlink flight without --video stops after connecting: no camera. Real\n"
      "video wants --slam orb (the features localizer takes the simulator's feature frames).");
  auto o = std::make_shared<FlyCliOptions>();
  std::vector<std::string> preset_names;
  std::string preset_help =
      "A named option set; an option given here as well wins over the preset's "
      "(docs/online.md, 'Presets'):";
  for (const FlyPreset& p : FlyPresets()) {
    preset_names.push_back(p.name);
    const std::string features = PresetCommandLine(PresetEntries(p, "features"));
    const std::string orb = PresetCommandLine(PresetEntries(p, "orb"));
    preset_help += std::string("\n  ") + p.name + " (" + p.summary + "):\n    " + features;
    if (orb != features) preset_help += "\n    with --slam orb: " + orb;
  }
  CLI::Option* preset_option =
      sub->add_option("--preset", o->preset, preset_help)->check(CLI::IsMember(preset_names));
  sub->add_option("--world", o->world, "Built-in world (lab, stairs, random) or a world YAML file")
      ->capture_default_str();
  sub->add_option("--goals", o->goals, "Goal poses CSV (id,tx,ty,tz,qw,qx,qy,qz; body poses)");
  sub->add_option("--link", o->link,
                  "sim (in process), tello, or mavlink:udp://HOST:PORT")
      ->capture_default_str();
  sub->add_option("--seed", o->seed,
                  "Seed of the simulated flight (sensors, faults, random world)")
      ->capture_default_str();
  sub->add_option("--slam", o->slam,
                  "Localization: features (fast, feature-level frames) or orb (rendered images)")
      ->capture_default_str();
  sub->add_option("--planner", o->planner,
                  "paper (perception-aware modes) or naive (straight to the goal)")
      ->capture_default_str();
  sub->add_option("--quality-source", o->quality_source,
                  "What the planner uses as localization quality: paper, or the calibrated "
                  "d-opt, e-opt, t-opt score of the pose's Fisher information (baselines, "
                  "docs/planning.md)")
      ->capture_default_str();
  sub->add_option("--criterion-threshold", o->criterion_threshold,
                  "With --quality-source d-opt|e-opt|t-opt: the criterion value h_0 that scores "
                  "q_min (default: its ROC-optimal threshold on the ablation rooms; the "
                  "simulator's: docs/flight-experiments.md, 'Session 25')");
  sub->add_flag("--or-paper-quality", o->or_paper_quality,
                "With --quality-source d-opt|e-opt|t-opt: a pose's quality is the larger of the "
                "criterion's score and the paper's Q (docs/planning.md, 'Baseline quality "
                "sources')");
  sub->add_option("--min-quality", o->min_quality,
                  "q_min: least localization quality of goal-striving and exploration poses and "
                  "their trajectories; below it at the current pose, localization improvement "
                  "(paper: 0.35)")
      ->capture_default_str();
  sub->add_option("--improve-quality", o->improvement_quality,
                  "q_improve: least quality of a localization-improvement keyframe (paper: 0.4)")
      ->capture_default_str();
  sub->add_flag("--new-keyframe-exploration", o->new_keyframe_exploration,
                "Strategic exploration ranks first the poses where the SLAM takes a new "
                "keyframe (--keyframe-distance / --keyframe-angle from every keyframe; "
                "docs/planning.md, 'Flight extensions')");
  sub->add_option("--exploration-reach", o->exploration_reach,
                  "With --new-keyframe-exploration: when no feasible grid candidate gives a new "
                  "keyframe, search a grid this many times wider (position step and range) for "
                  "one before dropping the rule; 0: off (docs/planning.md, 'Flight extensions')")
      ->capture_default_str();
  sub->add_flag("--exploration-memory", o->exploration_memory,
                "Exploration does not go back to the destinations it already reached for the "
                "current goal (docs/planning.md, 'Flight extensions')");
  sub->add_flag("--loss-memory", o->loss_memory,
                "Goal striving and exploration avoid the poses where tracking was lost on the way "
                "to the current goal (0.3 m, 0.4 rad; docs/planning.md, 'Flight extensions')");
  sub->add_flag("--final-approach", o->final_approach,
                "Near the goal, when the predicted Q stops the planner (no yaw step toward the "
                "goal's yaw keeps Q >= q_min, or no candidate within the last 0.5 m), fly it on "
                "the SLAM's tracking while at least --final-approach-min-found points are found, "
                "instead of exploring "
                "(docs/planning.md, 'Flight extensions')");
  sub->add_option("--final-approach-attempts", o->final_approach_attempts,
                  "With --final-approach: the most approaches per goal")
      ->capture_default_str();
  sub->add_option("--final-approach-retry-keyframes", o->final_approach_retry_keyframes,
                  "With --final-approach: beyond --final-approach-attempts, one more approach each "
                  "time the map has grown by this many keyframes since the last (0: never)")
      ->capture_default_str();
  sub->add_option("--final-approach-min-found", o->final_approach_min_found,
                  "With --final-approach: the least map points found that starts an approach and "
                  "keeps it going")
      ->capture_default_str();
  sub->add_option("--final-approach-min-ratio", o->final_approach_min_ratio,
                  "With --final-approach: fewer points than --final-approach-min-found will do if "
                  "they are at least this share of the points the tracker attempted (a barely "
                  "textured view, not an occlusion; 0: off)")
      ->capture_default_str();
  sub->add_option("--final-approach-ratio-min-found", o->final_approach_ratio_min_found,
                  "With --final-approach-min-ratio: the least points found even then")
      ->capture_default_str();
  sub->add_option("--final-approach-ratio-max-likelihood", o->final_approach_ratio_max_likelihood,
                  "With --final-approach-min-ratio: only when exploration offers fewer new points "
                  "than this (its target's likelihood L) as the approach starts")
      ->capture_default_str();
  sub->add_flag("--final-approach-body-position", o->final_approach_body_position,
                "With --final-approach: the body within the goal tolerance of the goal's position "
                "is the position reached (the planner's test is on the camera, 0.2 m ahead), and "
                "the turn toward the goal's yaw follows");
  sub->add_flag("--goal-space-exploration", o->goal_space_exploration,
                "Near the goal (--goal-space-distance), when goal striving has no candidate and "
                "the goal's own collision ball touches unknown cells, exploration aims at the "
                "potential points whose rays cross those cells, then at views of them, before the "
                "paper's mask (docs/planning.md, 'Flight extensions')");
  sub->add_flag("--goal-space-corridor", o->goal_space_corridor,
                "With --goal-space-exploration: the unknown cells of every ball on the straight "
                "line from the vehicle to the goal, not only of the goal's");
  sub->add_option("--goal-space-distance", o->goal_space_distance,
                  "With --goal-space-exploration: the largest distance to the goal (m) at which it "
                  "acts")
      ->capture_default_str();
  sub->add_flag("--paper-rules", o->paper_rules,
                "Goal striving and exploration with the paper's rules only: no goal-yaw "
                "tie-break, no new-keyframe exploration, no exploration or loss memory, no final "
                "approach (docs/planning.md, "
                "'Flight extensions')");
  sub->add_flag("--no-motion-prior", o->no_motion_prior,
                "Track without the soft IMU pose prior in the pose refinement (--slam features: "
                "the tracker before session 6; --slam orb: before session 17; docs/online.md)");
  sub->add_option("--keyframe-distance", o->keyframe_distance,
                  "--slam features: a keyframe where the camera centre is more than this (m) "
                  "from every keyframe (with --new-keyframe-exploration also the planner's "
                  "rule; docs/online.md, 'Localization', Keyframes)")
      ->capture_default_str();
  sub->add_option("--keyframe-angle", o->keyframe_angle,
                  "--slam features: ... or where the view axis is more than this (deg) from "
                  "every keyframe's")
      ->capture_default_str();
  sub->add_flag("--keyframes-when-good", o->keyframes_when_good,
                "--slam features: a keyframe only while tracking is good (PTAM's rule); by "
                "default a fall of the points found makes one while tracking is poor too "
                "(docs/online.md, 'Localization', Keyframes)");
  sub->add_option("--reloc-max-rotation", o->reloc_max_rotation,
                  "--slam features: while lost, take no relocalised pose whose rotation is more "
                  "than DEG degrees from the dead reckoning's (level body, the gyro's yaw); a view "
                  "of few points can also fit a second, wrong pose (0: off; docs/online.md, "
                  "'Localization', Relocalisation)")
      ->default_val(o->reloc_max_rotation)
      ->type_name("DEG");
  sub->add_option("--reloc-gate-frames", o->reloc_gate_frames,
                  "With --reloc-max-rotation: take a pose once the gate has refused, on N frames "
                  "in a row, poses that differ alike from the dead reckoning's (which may be "
                  "the wrong one)")
      ->default_val(o->reloc_gate_frames);
  sub->add_flag("--no-recovery-retreat", o->no_recovery_retreat,
                "When lost and no keyframe's path is free, hold at once instead of retreating "
                "along the flown trajectory (the recovery before session 8; docs/online.md)");
  sub->add_flag("--recovery-turn", o->recovery_turn,
                "While lost and holding (no free path to a keyframe, at the recovery target, or "
                "hovering after the recovery's time-out), turn in place through "
                "--recovery-turn-yaws yaws, best first by the localization quality Q there, the "
                "yaw held last (docs/online.md, 'Localization recovery')");
  sub->add_option("--recovery-turn-yaws", o->recovery_turn_yaws,
                  "With --recovery-turn: yaws per sweep, evenly spaced from the yaw held")
      ->capture_default_str();
  sub->add_option("--recovery-turn-dwell", o->recovery_turn_dwell,
                  "With --recovery-turn: seconds at each yaw before the next")
      ->capture_default_str();
  sub->add_option("--recovery-turn-delay", o->recovery_turn_delay,
                  "With --recovery-turn: seconds of holding before the first turn")
      ->capture_default_str();
  sub->add_flag("--no-accel-bias", o->no_accel_bias,
                "IMU dead reckoning without the accelerometer bias estimated from the visual "
                "fixes (before session 9; docs/online.md, 'The loop', accelerometer bias)");
  sub->add_option("--hold-damping", o->hold_damping,
                  "While lost and holding, cancel this fraction (1: all) of what the IMU says "
                  "moved the vehicle beyond the last command (gusts, the coast into the hold; "
                  "0: off, the default; docs/online.md, 'Localization recovery')")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub->add_option("--hold-damping-washout", o->hold_damping_washout,
                  "Time constant of the wash-out that --hold-damping subtracts from the "
                  "disturbance, so that the dead reckoning's slow velocity drift is not flown "
                  "(s, > 0; docs/online.md, 'Localization recovery')")
      ->capture_default_str();
  sub->add_flag("--hold-damping-from-zero", o->hold_damping_from_zero,
                "--hold-damping's wash-out starts at zero, so that what moves the vehicle when "
                "the hold starts (a gust already blowing) is cancelled too (docs/online.md, "
                "'Localization recovery')");
  sub->add_option("--flight-damping", o->flight_damping,
                  "Gust damping in flight (0: off): while flying and recovering, the command "
                  "cancels this fraction of the velocity the IMU dead reckoning made beyond the "
                  "last command (our addition; docs/online.md, 'Wind')")
      ->capture_default_str();
  sub->add_option("--approach-gain", o->approach_gain,
                  "Approach limit (1/s; 0: off): toward the trajectory's target the command is at "
                  "most K times the distance left, so a wound-up wind term does not fly the "
                  "vehicle past the target the planner checked; goes with --flight-damping "
                  "(our addition; docs/online.md, 'Approach limit')")
      ->capture_default_str();
  sub->add_flag("--wind-antiwindup", o->wind_antiwindup,
                "The controller's wind integral loses its component along the error when the "
                "error turns against it (the vehicle past its reference after a gust dropped), "
                "so the P term brakes (docs/online.md, 'Wind')");
  sub->add_option("--hold-damping-sigmas", o->hold_damping_sigmas,
                  "--hold-damping's dead band is at least this many standard deviations of the "
                  "dead reckoning's velocity (the fix filter's, growing while lost), so that what "
                  "it cannot tell from its own error is not flown against (>= 0, 0: off)")
      ->capture_default_str();
  sub->add_option("--fix-sigma-good", o->fix_sigma_good,
                  "Standard deviation (m) the fix filter gives a visual fix with tracking good "
                  "(the feature back end's; docs/online.md, 'The loop')")
      ->capture_default_str();
  sub->add_option("--fix-sigma-poor", o->fix_sigma_poor,
                  "The same with tracking poor (m)")
      ->capture_default_str();
  sub->add_flag("--fix-sigma-from-tracker", o->fix_sigma_from_tracker,
                "A fix's sigma adds the tracker's own position covariance (its largest "
                "eigenvalue, from the image alone) to --fix-sigma-good/--fix-sigma-poor "
                "(docs/online.md, 'Fix sigmas from the tracker')");
  sub->add_option("--navdata", o->navdata,
                  "Fuse the link's own navdata into the dead reckoning: velocity (body x, y; a "
                  "downward optical flow), altitude (above the start; a barometer), or "
                  "velocity,altitude (the simulator has both; docs/online.md, 'Navdata')");
  sub->add_option("--navdata-velocity-sigma", o->navdata_velocity_sigma,
                  "Standard deviation of a navdata velocity sample (m/s, > 0)")
      ->capture_default_str();
  sub->add_option("--navdata-altitude-sigma", o->navdata_altitude_sigma,
                  "Standard deviation of a navdata altitude sample (m, > 0)")
      ->capture_default_str();
  sub->add_option("--navdata-map", o->navdata_map,
                  "The navdata also holds the map: each keyframe keeps its camera centre by the "
                  "navdata alone and the local BA adds each keyframe's height (altitude) and the "
                  "displacement between consecutive keyframes (velocity, integrated) as priors: "
                  "altitude, velocity or velocity,altitude "
                  "(independent of --navdata; docs/online.md, 'Navdata in the map')");
  sub->add_option("--navdata-map-sigma", o->navdata_map_sigma,
                  "The integrated navdata velocity's drift per horizontal axis (m/sqrt(s), > 0): "
                  "a displacement over dt seconds has sigma navdata-map-sigma sqrt(dt)")
      ->capture_default_str();
  sub->add_option("--imu-consistency-window", o->imu_consistency_window,
                  "Compare the visual pose with the IMU alone over windows of this many seconds; "
                  "beyond --imu-consistency-sigmas the tracking is taken as lost and the dead "
                  "reckoning goes on from the IMU (s, >= 0, 0: off; docs/online.md, 'IMU "
                  "consistency')")
      ->capture_default_str();
  sub->add_option("--imu-consistency-sigmas", o->imu_consistency_sigmas,
                  "--imu-consistency-window's threshold, in standard deviations of the IMU-only "
                  "position and the fix (> 0)")
      ->capture_default_str();
  sub->add_flag("--scale-estimation", o->scale_estimation,
                "Estimate the map's metric scale from the IMU during the flight and correct the "
                "map when it is off (by 2 % or more, known to 1 %; IMU dead reckoning only; "
                "docs/online.md, 'Metric scale')");
  sub->add_option("--scale-min-windows", o->scale_min_windows,
                  "--scale-estimation corrects only after this many 2 s windows of good tracking "
                  "(>= 2)")
      ->capture_default_str();
  sub->add_option("--scale-max-sigma", o->scale_max_sigma,
                  "--scale-estimation corrects only when the estimate's relative standard "
                  "deviation is at most this (> 0)")
      ->capture_default_str();
  sub->add_option("--scale-max-sigma-per-correction", o->scale_max_sigma_per_correction,
                  "--scale-estimation also corrects when the estimate's standard deviation is "
                  "at most this fraction of the correction |lambda - 1| (a large error need not "
                  "be known to --scale-max-sigma; >= 0, 0: off)")
      ->capture_default_str();
  sub->add_option("--start-rest-sigmas", o->start_rest_sigmas,
                  "The initialisation's rest test: the IMU since the start rejects the rest when "
                  "a velocity component at the first keyframe exceeds this many standard "
                  "deviations, and the dead reckoning starts with that velocity (a gust in the "
                  "settle); 0: always assume rest (docs/online.md, 'Initialisation')")
      ->capture_default_str();
  sub->add_option("--collision-margin", o->collision_margin,
                  "Added to the vehicle's 0.3 m radius for every planned target and trajectory "
                  "(m, >= 0; docs/online.md, 'Collisions')")
      ->capture_default_str();
  sub->add_option("--narrow-collision-margin", o->narrow_collision_margin,
                  "When the collision margin leaves no safe pose, the planning cycle is planned "
                  "once more with this margin (m; negative or >= --collision-margin: off; "
                  "docs/online.md, 'Collisions')")
      ->capture_default_str();
  sub->add_option("--avoidance-trigger-margin", o->avoidance_trigger_margin,
                  "Collision avoidance starts when the ball of the vehicle radius plus this (m, "
                  "0 to the collision margin) around the current pose is not free")
      ->capture_default_str();
  sub->add_flag("--realtime", o->realtime, "Pace the simulation to the wall clock");
  sub->add_option("--max-duration", o->max_duration, "End (land) after this flight time (s)")
      ->capture_default_str();
  sub->add_option("-o,--output", o->output, "Output directory")->required();
  sub->add_option("--faults", o->faults,
                  "Simulator faults: none or all-on (drops, lags, latency, occlusions, gusts)")
      ->capture_default_str();
  sub->add_option("--free-size", o->free_size,
                  "Initial free cuboid FORWARD,SIDEWAYS,UP around the start (m)")
      ->capture_default_str();
  sub->add_option("--start", o->start,
                  "Start body pose x,y,z,yaw_deg (default: the world's start; real links 0,0,1,0)");
  sub->add_option("--replan-period", o->replan_period, "Planning period (s)")
      ->capture_default_str();
  sub->add_option("--init-direction", o->init_direction,
                  "Sideways initialisation manoeuvre: left or right")
      ->capture_default_str();
  sub->add_option("--dead-reckoning", o->dead_reckoning,
                  "Pose between fixes and the initialisation's metric baseline: imu, odometry "
                  "(the link's own, e.g. the autopilot's LOCAL_POSITION_NED) or auto (odometry "
                  "when the link has it: mavlink; else imu)")
      ->capture_default_str();
  sub->add_option("--commands", o->commands,
                  "Client commands file, read as it grows (one per line): pause, resume, "
                  "stop (land), estop (motors off), takeover VX VY VZ YAW_RATE (body FLU), "
                  "release (end a take-over), goal tx,ty,tz,qw,qx,qy,qz (append a body-pose "
                  "goal), status (docs/online.md, 'Hooks')");
  sub->add_option("--control", o->control,
                  "Local control socket (Unix domain, created at this path, removed at the end): "
                  "the --commands commands, one per line, each answered with a line (ok, "
                  "error: ..., or for status the last tick as JSON; docs/online.md, 'Hooks')");
  sub->add_option("--snapshot-every", o->snapshot_every,
                  "Write a map + OctoMap snapshot every N keyframes")
      ->capture_default_str();
  sub->add_option("--resolution", o->resolution, "OctoMap cell size (m)")->capture_default_str();
  auto* subcells_all = sub->add_flag(
      "--free-subcells", o->free_subcells,
      "Keep 4x4x4 sub-cell masks of the free evidence and treat a free cell's sub-cells no ray "
      "reached next to unknown or occupied space as such in every collision check "
      "(docs/planning.md, 'Occupancy')");
  auto* subcells_targets = sub->add_flag(
      "--free-subcells-targets", o->free_subcells_targets,
      "--free-subcells for the candidate poses and the current pose only; the planner checks "
      "trajectories with the cell test");
  auto* subcells_narrow = sub->add_flag(
      "--free-subcells-narrow", o->free_subcells_narrow,
      "--free-subcells in the narrow-margin cycle only (--narrow-collision-margin; "
      "docs/online.md, 'Collisions')");
  subcells_all->excludes(subcells_targets)->excludes(subcells_narrow);
  subcells_targets->excludes(subcells_narrow);
  AddViewCarvingOptions(sub, &o->view_carving);
  sub->add_flag("--no-plots", o->no_plots, "Do not run tools/plot_flight.py");
  sub->add_flag("--json", o->json, "Print the flight report as one JSON document on stdout");
  sub->add_option("--drone-host", o->drone_host, "Real links: drone address (default: the link's)");
  sub->add_option("--drone-port", o->drone_port, "Real links: drone port (0: default)");
  sub->add_option("--local-port", o->local_port, "Real links: local port (0: default)");
  sub->add_option("--state-port", o->state_port, "Tello: state port (0: 8890)");
  sub->add_option("--video-port", o->video_port, "Tello: video port (0: 11111)");
  sub->add_option("--video", o->video,
                  "MAVLink: the vehicle's video stream (udp://@0.0.0.0:5600, rtsp://..., FILE.sdp, "
                  "/dev/video0, a video file); needs --camera");
  sub->add_option("--video-latency", o->video_latency,
                  "Real links: the video's capture-to-decode latency (s, 0 to <5): frames are "
                  "stamped this much before they were decoded, so that the dead-reckoned pose "
                  "and the initialisation's baseline are read at the exposure (docs/online.md)")
      ->capture_default_str();
  sub->add_option("--camera", o->camera,
                  "Real links: camera intrinsics, a camera file (amloc slam --help) or "
                  "fx,fy,cx,cy,w,h (pinhole, OpenCV pixel convention); MAVLink: required with "
                  "--video; Tello: replaces the spec-sheet 960x720 f=683");
  sub->add_flag("--dry-run", o->dry_run,
                "Real links: talk to the drone but never arm, take off or move");
  preset_option->excludes("--paper-rules");  // which turns off extensions every preset has
  sub->callback([o, sub] {
    if (!o->preset.empty()) {
      for (const FlyPreset& p : FlyPresets()) {
        if (o->preset != p.name) continue;
        const std::vector<PresetEntry> entries = PresetEntries(p, o->slam);
        const std::vector<std::string> overridden = ApplyPreset(sub, entries);
        std::string kept;
        for (const std::string& name : overridden) kept += (kept.empty() ? "" : " ") + name;
        LOG(INFO) << "preset " << p.name << ": " << PresetCommandLine(entries)
                  << (kept.empty() ? "" : " (from the command line instead: " + kept + ")");
      }
    }
    o->command_line = CommandLineOf(*sub);
    Run(*o);
  });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(fly, 95, amloc::cli::Setup);
