#include "amloc/online/flight_loop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <iomanip>
#include <sstream>
#include <thread>
#include <tuple>

#include <Eigen/Eigenvalues>
#include <glog/logging.h>
#include <nlohmann/json.hpp>

#include "amloc/core/atomic_file.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/progress.h"
#include "amloc/map/map_io.h"
#include "amloc/occupancy/gravity_frame.h"
#include "amloc/online/fix_filter.h"
#include "amloc/online/link_odometry.h"
#include "amloc/planning/candidates.h"
#include "amloc/planning/quality_source.h"
#include "amloc/sim/features.h"
#include "amloc/sim/vehicle.h"
#include "amloc/slam/evaluation.h"

namespace amloc::online {
namespace fs = std::filesystem;
using slam::TrackingState;
using sim::WrapAngle;

// ---- Goals ---------------------------------------------------------------------

std::vector<Goal> GoalsFromPoses(const std::vector<PoseRecord>& poses) {
  std::vector<Goal> goals;
  for (const auto& p : poses) {
    Goal g;
    g.id = p.id;
    g.position = p.world_from_cam.translation;
    const Eigen::Vector3d x = p.world_from_cam.rotation * Eigen::Vector3d::UnitX();
    g.yaw = std::atan2(x.y(), x.x());
    goals.push_back(g);
  }
  return goals;
}

std::vector<Goal> BuiltinGoals(const sim::World& world) {
  auto goal = [](int64_t id, double x, double y, double z, double yaw_deg) {
    return Goal{id, Eigen::Vector3d(x, y, z), yaw_deg * M_PI / 180.0};
  };
  // Short flights that stay near the start (the barely textured lab's sparse
  // map carves little free space beyond the initial cuboid).
  if (world.name == "lab") return {goal(1, 0.3, 0.0, 1.2, 0.0)};
  if (world.name == "stairs") return {goal(1, 1.2, 0.0, 1.2, 0.0), goal(2, 2.0, 0.0, 1.4, 0.0)};
  const Eigen::Vector3d ahead =
      world.start_position + Eigen::Vector3d(std::cos(world.start_yaw), std::sin(world.start_yaw), 0);
  return {Goal{1, ahead, world.start_yaw}};
}

std::vector<int64_t> GoalViewLandmarks(const sim::World& world, const Camera& camera,
                                       const Eigen::Vector3d& camera_offset,
                                       const std::vector<Goal>& goals) {
  const sim::FeatureSimulator simulator(world);
  sim::FeatureOptions fo;
  fo.use_recognition = false;
  fo.pixel_noise = 0.0;
  const Rigid3d cam_from_body = sim::ForwardCamFromBody(camera_offset);
  std::vector<int64_t> out;
  for (const Goal& g : goals) {
    const Rigid3d cam_from_world =
        cam_from_body * sim::WorldFromBody(g.position, g.yaw).Inverse();
    out.push_back(static_cast<int64_t>(
        simulator.Observe(camera, cam_from_world, 0, fo).summary.num_detected));
  }
  return out;
}

PlannerOptions FlightPlannerOptions() {
  PlannerOptions o;
  o.refine = RefineAlgorithm::kCobyla;
  o.refine_max_evaluations = 60;
  o.num_threads = 1;
  o.goal_tolerance = 0.2;
  // New-keyframe exploration stays off (amloc fly --new-keyframe-exploration
  // turns it on with the feature SLAM's keyframe_distance_m 0.4 and
  // keyframe_angle_deg 15): with the body-ball collision checks it led the
  // demo flight into a pose where every trajectory fails (docs/planning.md).
  o.exploration_keyframe_distance = 0.0;
  o.exploration_keyframe_angle = 0.0;
  // Goals are poses: keep the yaw gained toward the goal's.
  o.goal_yaw_tiebreak = true;
  return o;
}

OccupancyOptions FlightOccupancyOptions(const FlightOptions& f) {
  OccupancyOptions oo = f.occupancy;
  oo.vehicle_radius += f.collision_margin_m;
  // A keyframe pose must not collide by its own unknown surroundings (the
  // free ball's purpose): the ball carved there is at least the checked one.
  oo.keyframe_free_radius = std::max(oo.keyframe_free_radius, oo.vehicle_radius);
  if (f.collision_at_body)
    oo.keyframe_free_centre_in_cam = sim::ForwardCamFromBody(f.camera_offset).translation;
  return oo;
}

std::string FlightOptions::Check() const {
  if (planner != "paper" && planner != "naive") return "planner must be paper or naive";
  if (!(tick_s > 0)) return "tick_s must be > 0";
  if (!(max_duration_s > 0)) return "max_duration_s must be > 0";
  if (!(replan_period_s > 0)) return "replan_period_s must be > 0";
  if (exploration_memory_size < 0) return "exploration_memory_size must be >= 0";
  if (final_approach_attempts < 0) return "final_approach_attempts must be >= 0";
  if (final_approach_retry_keyframes < 0) return "final_approach_retry_keyframes must be >= 0";
  if (final_approach_min_found < 0) return "final_approach_min_found must be >= 0";
  if (!(final_approach_min_ratio >= 0 && final_approach_min_ratio <= 1))
    return "final_approach_min_ratio must be in [0, 1]";
  if (final_approach_ratio_min_found < 0) return "final_approach_ratio_min_found must be >= 0";
  if (!(final_approach_ratio_max_likelihood >= 0))
    return "final_approach_ratio_max_likelihood must be >= 0";
  if (!(final_approach_distance_m >= 0)) return "final_approach_distance_m must be >= 0";
  if (!(final_approach_slack_s >= 0)) return "final_approach_slack_s must be >= 0";
  if (loss_memory_size < 0) return "loss_memory_size must be >= 0";
  if (!(init_speed > 0)) return "init_speed must be > 0";
  if (!(start_rest_sigmas >= 0 && start_rest_accel_density >= 0))
    return "start_rest_sigmas and start_rest_accel_density must be >= 0";
  if (scale_estimation && !scale.Check().empty()) return "scale: " + scale.Check();
  if (dead_reckoning != "auto" && dead_reckoning != "imu" && dead_reckoning != "odometry")
    return "dead_reckoning must be auto, imu or odometry";
  if (!(init_max_baseline_m > localizer.init_min_baseline_m))
    return "init_max_baseline_m must exceed the least baseline";
  if (!(max_speed > 0 && max_vertical_speed > 0 && max_yaw_rate > 0))
    return "controller limits must be > 0";
  if (!(recovery_timeout_s >= 0 && lost_land_timeout_s >= recovery_timeout_s))
    return "need 0 <= recovery_timeout_s <= lost_land_timeout_s";
  if (!(silence_hold_s > 0 && silence_land_s >= silence_hold_s))
    return "need 0 < silence_hold_s <= silence_land_s";
  if (snapshot_every < 1) return "snapshot_every must be >= 1";
  if (!(collision_margin_m >= 0)) return "collision_margin_m must be >= 0";
  if (std::isnan(narrow_collision_margin_m)) return "narrow_collision_margin_m must not be NaN";
  if (subcells_narrow_only && !occupancy.free_subcells)
    return "subcells_narrow_only needs occupancy.free_subcells";
  if (!(avoidance_trigger_margin_m >= 0 && avoidance_trigger_margin_m <= collision_margin_m))
    return "avoidance_trigger_margin_m must be in [0, collision_margin_m]";
  if (!(ki >= 0)) return "ki must be >= 0";
  if (!(flight_damping >= 0) || !std::isfinite(flight_damping))
    return "flight_damping must be >= 0 (0: off)";
  if (!(flight_damping_dead_band >= 0) || !std::isfinite(flight_damping_dead_band))
    return "flight_damping_dead_band must be >= 0 (m/s)";
  if (!(flight_damping_sigmas >= 0) || !std::isfinite(flight_damping_sigmas))
    return "flight_damping_sigmas must be >= 0";
  if (!(approach_gain >= 0) || !std::isfinite(approach_gain))
    return "approach_gain must be >= 0 (1/s; 0: off)";
  if (!(wind_dead_band_m >= 0)) return "wind_dead_band_m must be >= 0";
  if (!(max_command_speed >= max_speed)) return "max_command_speed must be >= max_speed";
  if (!(fix_sigma_good_m > 0 && fix_sigma_poor_m > 0)) return "fix sigmas must be > 0";
  if (!(navdata_velocity_sigma_mps > 0) || !std::isfinite(navdata_velocity_sigma_mps) ||
      !(navdata_altitude_sigma_m > 0) || !std::isfinite(navdata_altitude_sigma_m))
    return "navdata sigmas must be > 0";
  if (!(navdata_delay_s >= 0) || !std::isfinite(navdata_delay_s))
    return "navdata_delay_s must be >= 0";
  if (!(navdata_map_sigma > 0) || !std::isfinite(navdata_map_sigma))
    return "navdata_map_sigma must be > 0";
  if (!(brake_margin_m > -collision_margin_m - occupancy.vehicle_radius))
    return "brake_margin_m must leave a positive brake radius";
  if (!(hold_damping >= 0)) return "hold_damping must be >= 0";
  if (!(hold_damping_dead_band >= 0)) return "hold_damping_dead_band must be >= 0";
  if (!(hold_damping_washout_s > 0)) return "hold_damping_washout_s must be > 0";
  if (!(hold_damping_sigmas >= 0)) return "hold_damping_sigmas must be >= 0";
  if (!(imu_consistency_window_s >= 0) || !std::isfinite(imu_consistency_window_s))
    return "imu_consistency_window_s must be >= 0";
  if (!(imu_consistency_sigmas > 0) || !std::isfinite(imu_consistency_sigmas))
    return "imu_consistency_sigmas must be > 0";
  if (!(recovery_sigma_factor >= 0)) return "recovery_sigma_factor must be >= 0";
  if (!(recovery_retreat_min_m > 0)) return "recovery_retreat_min_m must be > 0";
  if (!(recovery_check_period_s > 0)) return "recovery_check_period_s must be > 0";
  const std::string df = dead_reckoning_filter.Check();
  if (!df.empty()) return "dead_reckoning_filter: " + df;
  const std::string p = planner_options.Check();
  if (!p.empty()) return "planner: " + p;
  const std::string o = occupancy.Check();
  if (!o.empty()) return "occupancy: " + o;
  return localizer.features.Check();
}

// ---- Evaluation ----------------------------------------------------------------

std::optional<double> MapWallRms(const Map& map,
                                 const std::map<keyframe_t, Eigen::Vector3d>& true_centres,
                                 const sim::World& world, bool aligned) {
  const auto s = MapWallDistances(map, true_centres, world, aligned);
  return s ? std::optional<double>(s->rms) : std::nullopt;
}

std::optional<MapWallStats> MapWallDistances(
    const Map& map, const std::map<keyframe_t, Eigen::Vector3d>& true_centres,
    const sim::World& world, bool aligned) {
  std::vector<Eigen::Vector3d> est, truth;
  for (const auto& [id, kf] : map.keyframes()) {
    const auto it = true_centres.find(id);
    if (it == true_centres.end()) continue;
    est.push_back(kf.Centre());
    truth.push_back(it->second);
  }
  if (map.points().empty()) return std::nullopt;
  std::optional<slam::Sim3d> align;
  if (aligned) {
    if (est.size() < 3) return std::nullopt;
    // Keyframe centres on (nearly) a line leave the rotation about it free.
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& t : truth) mean += t;
    mean /= static_cast<double>(truth.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& t : truth) cov += (t - mean) * (t - mean).transpose();
    const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues();
    const double n = static_cast<double>(truth.size());
    if (std::sqrt(std::max(0.0, ev[1]) / n) < 0.05) return std::nullopt;
    align = slam::UmeyamaAlignment(est, truth, true);
    if (!align) return std::nullopt;
  }
  std::vector<double> d;
  d.reserve(map.points().size());
  double sum = 0.0;
  for (const auto& [id, p] : map.points()) {
    const Eigen::Vector3d x = align ? *align * p.xyz : p.xyz;
    double best = 1e30;
    for (const auto& s : world.surfaces) best = std::min(best, sim::DistanceToSurface(s, x));
    sum += best * best;
    d.push_back(best);
  }
  const double n = static_cast<double>(d.size());
  MapWallStats out;
  out.rms = std::sqrt(sum / n);
  out.far_share =
      static_cast<double>(std::count_if(d.begin(), d.end(), [](double v) { return v > kMapWallFarM; })) / n;
  const size_t mid = d.size() / 2;
  std::nth_element(d.begin(), d.begin() + mid, d.end());
  out.median = d[mid];
  if (d.size() % 2 == 0) out.median = 0.5 * (out.median + *std::max_element(d.begin(), d.begin() + mid));
  return out;
}

namespace {

nlohmann::json Opt(const std::optional<double>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

nlohmann::json ReportToJson(const FlightReport& r) {
  nlohmann::json j;
  j["success"] = r.success;
  j["end_reason"] = r.end_reason;
  j["command_line"] = r.command_line;
  j["link"] = r.link;
  j["localizer"] = r.localizer;
  j["planner"] = r.planner;
  j["goal_tolerance_m"] = r.goal_tolerance_m;
  j["goal_yaw_tolerance_rad"] = r.goal_yaw_tolerance_rad;
  j["goals_total"] = r.goals_total;
  j["goals_reached"] = r.goals_reached;
  j["goal_times_s"] = r.goal_times_s;
  j["goal_view_landmarks"] = r.goal_view_landmarks;
  j["goal_true_errors_m"] = r.goal_true_errors_m;
  j["goal_true_yaw_errors_rad"] = r.goal_true_yaw_errors_rad;
  j["collisions"] = r.collisions;
  j["localization_losses"] = r.localization_losses;
  j["recoveries"] = r.recoveries;
  j["recoveries_successful"] = r.recoveries_successful;
  j["relocalisations"] = r.relocalisations;
  j["exploration_entries"] = r.exploration_entries;
  j["mode_entries"] = r.mode_entries;
  j["mode_time_s"] = r.mode_time_s;
  j["planner_cycles"] = r.planner_cycles;
  j["narrow_margin_plans"] = r.narrow_margin_plans;
  j["goal_space_plans"] = r.goal_space_plans;
  j["wide_exploration_plans"] = r.wide_exploration_plans;
  j["final_approaches"] = r.final_approaches;
  j["final_approaches_completed"] = r.final_approaches_completed;
  j["recovery_retreats"] = r.recovery_retreats;
  j["recovery_turns"] = r.recovery_turns;
  j["flight_damping_ticks"] = r.flight_damping_ticks;
  j["flight_damping_mean_mps"] = r.flight_damping_mean_mps;
  j["link_silences"] = r.link_silences;
  j["link_silence_s"] = r.link_silence_s;
  j["initialised"] = r.initialised;
  j["init_time_s"] = r.init_time_s;
  j["init_baseline_m"] = Opt(r.init_baseline_m);
  j["init_start_velocity"] = {r.init_start_velocity.x(), r.init_start_velocity.y(),
                              r.init_start_velocity.z()};
  j["dead_reckoning"] = r.dead_reckoning;
  j["accel_bias_estimate"] = {r.accel_bias_estimate.x(), r.accel_bias_estimate.y(),
                              r.accel_bias_estimate.z()};
  j["scale_lambda"] = r.scale_lambda ? nlohmann::json(*r.scale_lambda) : nlohmann::json(nullptr);
  j["scale_sigma"] = r.scale_sigma ? nlohmann::json(*r.scale_sigma) : nlohmann::json(nullptr);
  j["scale_windows"] = r.scale_windows;
  j["scale_corrections"] = r.scale_corrections;
  j["scale_applied"] = r.scale_applied;
  j["landed"] = r.landed;
  j["duration_s"] = r.duration_s;
  j["wall_time_s"] = r.wall_time_s;
  j["map_keyframes"] = r.map_keyframes;
  j["map_points"] = r.map_points;
  j["map_wall_rms_m"] = Opt(r.map_wall_rms_m);
  j["map_wall_rms_unaligned_m"] = Opt(r.map_wall_rms_unaligned_m);
  j["imu_inconsistencies"] = r.imu_inconsistencies;
  j["imu_rejected_fixes"] = r.imu_rejected_fixes;
  j["navdata_updates"] = r.navdata_updates;
  j["navdata_stale"] = r.navdata_stale;
  j["navdata_map_frames"] = r.navdata_map_frames;
  j["map_wall_median_m"] = Opt(r.map_wall_median_m);
  j["map_wall_far_share"] = Opt(r.map_wall_far_share);
  j["position_rmse_m"] = Opt(r.position_rmse_m);
  j["position_max_error_m"] = Opt(r.position_max_error_m);
  const auto& s = r.localizer_stats;
  j["localizer_stats"] = {{"frames", s.frames},         {"good", s.good},
                          {"poor", s.poor},             {"lost", s.lost},
                          {"keyframes", s.keyframes},   {"points", s.points},
                          {"relocalisations", s.relocalisations},
                          {"reloc_rotation_rejected", s.reloc_rotation_rejected},
                          {"reloc_rotation_overridden", s.reloc_rotation_overridden},
                          {"losses", s.losses},         {"ba_runs", s.ba_runs},
                          {"ba_centre_priors", s.ba_centre_priors},
                          {"ms_total", s.ms_total}};
  j["frames_received"] = r.frames_received;
  j["frames_processed"] = r.frames_processed;
  j["frames_late"] = r.frames_late;
  j["snapshots_written"] = r.snapshots_written;
  j["view_carved_cells"] = r.view_carved_cells;
  nlohmann::json ev = nlohmann::json::array();
  for (const auto& e : r.events) ev.push_back({{"time", e.time}, {"kind", e.kind}, {"message", e.message}});
  j["events"] = ev;
  return j;
}

std::string Fixed(double v, int digits = 4) {
  if (!std::isfinite(v)) return "nan";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

}  // namespace

std::string FlightReportJson(const FlightReport& report) { return ReportToJson(report).dump(2) + "\n"; }

void WriteTicksCsv(const std::string& path, const std::vector<TickRecord>& ticks) {
  std::ostringstream s;
  s << "time,phase,mode,true_x,true_y,true_z,true_yaw,has_estimate,est_x,est_y,est_z,est_yaw,"
       "target_x,target_y,target_z,target_yaw,cmd_vx,cmd_vy,cmd_vz,cmd_yaw_rate,quality,"
       "likelihood,collision,tracking,found,attempted,link,goal_index,keyframes,points,"
       "collisions,fix_sigma\n";
  for (const auto& t : ticks) {
    s << Fixed(t.time, 3) << "," << t.phase << "," << t.mode << ",";
    if (t.has_truth)
      s << Fixed(t.true_position.x()) << "," << Fixed(t.true_position.y()) << ","
        << Fixed(t.true_position.z()) << "," << Fixed(t.true_yaw) << ",";
    else
      s << ",,,,";
    s << (t.has_estimate ? 1 : 0) << ",";
    if (t.has_estimate)
      s << Fixed(t.est_position.x()) << "," << Fixed(t.est_position.y()) << ","
        << Fixed(t.est_position.z()) << "," << Fixed(t.est_yaw) << ",";
    else
      s << ",,,,";
    s << Fixed(t.target_position.x()) << "," << Fixed(t.target_position.y()) << ","
      << Fixed(t.target_position.z()) << "," << Fixed(t.target_yaw) << ","
      << Fixed(t.command.velocity.x()) << "," << Fixed(t.command.velocity.y()) << ","
      << Fixed(t.command.velocity.z()) << "," << Fixed(t.command.yaw_rate) << ","
      << Fixed(t.quality) << "," << Fixed(t.likelihood) << "," << Fixed(t.collision) << ","
      << t.tracking << "," << t.found << "," << t.attempted << "," << t.link << ","
      << t.goal_index << "," << t.keyframes << "," << t.points << "," << t.collisions << ","
      << (std::isfinite(t.fix_sigma) ? Fixed(t.fix_sigma) : std::string()) << "\n";
  }
  WriteFileAtomically(path, s.str());
}

// ---- The loop ------------------------------------------------------------------

namespace {

enum class Phase { kTakeoff, kSettle, kInit, kFly, kRecover, kHover, kLand, kDone };

std::string PhaseName(Phase p) {
  switch (p) {
    case Phase::kTakeoff: return "takeoff";
    case Phase::kSettle: return "settle";
    case Phase::kInit: return "init";
    case Phase::kFly: return "fly";
    case Phase::kRecover: return "recover";
    case Phase::kHover: return "hover";
    case Phase::kLand: return "land";
    case Phase::kDone: return "done";
  }
  return "?";
}

struct BodyPose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double yaw = 0.0;
};

// The straight reference trajectory of the controller.
struct Reference {
  BodyPose from, to;
  double t0 = 0.0, duration = 0.0;
  BodyPose At(double t, Eigen::Vector3d* v_ff, double* w_ff) const {
    const double a = duration > 0 ? std::clamp((t - t0) / duration, 0.0, 1.0) : 1.0;
    const double dyaw = WrapAngle(to.yaw - from.yaw);
    BodyPose p;
    p.position = from.position + a * (to.position - from.position);
    p.yaw = WrapAngle(from.yaw + a * dyaw);
    const bool moving = a < 1.0 && duration > 0;
    *v_ff = moving ? Eigen::Vector3d((to.position - from.position) / duration)
                   : Eigen::Vector3d::Zero();
    *w_ff = moving ? dyaw / duration : 0.0;
    return p;
  }
  bool Finished(double t) const { return t >= t0 + duration; }
};

}  // namespace

struct FlightLoop::Impl {
  DroneLink* link;
  FlightOptions o;
  const sim::World* world;
  Rigid3d cam_from_body;
  GravityFrame gravity;

  std::unique_ptr<Localizer> localizer;
  OccupancyMap occupancy;
  std::unique_ptr<Map> snapshot;
  std::unique_ptr<MeasuresEvaluator> evaluator;
  // The planner's Q when quality_source is a D/E/T baseline (the loop's own
  // checks then use the same score as the planner).
  std::unique_ptr<CriterionQualityEvaluator> criterion;
  const PlanningEvaluator& QualityEvaluator() const {
    return criterion ? static_cast<const PlanningEvaluator&>(*criterion) : *evaluator;
  }
  uint64_t snapshot_version = ~0ULL;
  size_t last_snapshot_keyframes = 0;

  // Estimation.
  std::deque<LinkImu> imu_buffer;
  std::deque<LinkNavdata> navdata_pending;  // FlightOptions::navdata_*
  std::deque<LinkNavdata> navdata_recent;   // the last 5 s of it (the monitors')
  std::optional<NavdataOdometry> navdata_odometry;  // FlightOptions::navdata_map_*
  std::optional<sim::DeadReckoning> dr;
  // Dead reckoning on the link's odometry instead (FlightOptions::dead_reckoning).
  bool use_odometry = false;
  OdometryPropagator odometry;
  // The dead-reckoned state after each IMU sample (and at the last fix).
  struct DrSample {
    double time = 0.0;
    BodyPose pose;
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  };
  std::deque<DrSample> dr_history;
  // The IMU integrated from the loop's first sample until the first keyframe
  // (FlightOptions::start_rest_sigmas): the velocity after each sample, when
  // the integration began, and whether no sample is missing since.
  std::optional<sim::DeadReckoning> start_dr;
  std::deque<std::pair<double, Eigen::Vector3d>> start_dr_velocity;
  double start_dr_from = 0.0;
  bool start_dr_complete = true;
  // Fuses the fixes with the dead reckoning and says how uncertain the
  // dead-reckoned position is (fix_filter.h).
  FixFilter fix_filter;
  // The map's metric scale from the IMU (FlightOptions::scale_estimation),
  // and its window count when last looked at.
  ScaleEstimator scale_estimator;
  int scale_checked_windows = 0;
  bool has_estimate = false;
  TrackingState tracking = TrackingState::kNotInitialized;
  int found = 0, attempted = 0;
  BodyPose last_good;
  // IMU consistency monitors (FlightOptions::imu_consistency_window_s):
  // IMU-only dead reckonings started from the fused state at fixes a
  // quarter window apart, so that one of them starts near the onset of a
  // motion the visual tracking misses.
  struct Monitor {
    sim::DeadReckoning dr;
    FixFilter filter;
    Eigen::Vector3d bias = Eigen::Vector3d::Zero();
    double start = 0.0, time = 0.0;  // its start, its last sample
  };
  std::deque<Monitor> monitors;
  // Lost by the consistency test, until a pose agrees with the IMU again.
  bool imu_lost = false;
  double tick_fix_sigma = std::numeric_limits<double>::quiet_NaN();  // this tick's fix (TickRecord)
  int64_t last_frame_index = -1;
  double last_data_time = 0.0;
  std::map<int64_t, Eigen::Vector3d> true_centre_of_frame;

  // Behaviour.
  Phase phase = Phase::kTakeoff;
  std::string mode = "takeoff";
  double phase_start = 0.0;
  Reference ref;
  bool has_ref = false;
  PlanMode plan_mode = PlanMode::kAuto;
  std::string trigger_class;  // "avoid", "improve", "normal"
  double last_plan_time = -1e30;
  bool last_plan_ok = false;
  bool new_goal_pending = true;
  // The current target is a final approach on tracking (FlightOptions::
  // final_approach_on_tracking), and how many the current goal has had.
  bool final_approach = false;
  int final_approaches_for_goal = 0;
  // The snapshot's keyframes when the last approach started
  // (final_approach_retry_keyframes).
  size_t final_approach_keyframes = 0;
  // The current approach may go on with FlightOptions::
  // final_approach_min_ratio's fewer points (exploration offered less than
  // final_approach_ratio_max_likelihood new points when it started).
  bool final_approach_relaxed = false;
  // Where the current final approach started, and whether the vehicle is
  // flying back there (the approach ended on bad tracking).
  BodyPose final_approach_from;
  bool final_approach_returning = false;
  // Exploration memory: the exploration targets reached for the current
  // goal (camera poses).
  std::vector<Rigid3d> explored;
  std::vector<Rigid3d> loss_poses;  // loss memory (camera poses)
  size_t goal_index = 0;
  double goal_start_time = 0.0;
  double lost_since = -1.0;
  bool init_first_done = false;
  bool init_first_waiting = false;
  std::string last_init_note;
  Eigen::Vector3d init_start = Eigen::Vector3d::Zero();
  double quality = -1, likelihood = -1, collision = -1;
  std::deque<std::pair<double, double>> recent_quality;  // (time, Q)
  bool silent = false;
  double silent_since = 0.0;
  int takeoff_attempts = 0;
  bool paused = false;  // paused or taken over (the integral term waits)
  // The integral term of the controller (world, horizontal; FlightOptions::ki).
  Eigen::Vector3d integral = Eigen::Vector3d::Zero();
  std::optional<uint64_t> collisions_before_landing;
  // Recovery: the time of the last path check, and whether the vehicle holds.
  double recovery_checked_at = -1e30;
  bool recovery_holding = false;
  // The recovery turn (FlightOptions::recovery_turn): since when the loss's
  // hold lasts (< 0: not holding), the yaws still to turn to (best first)
  // and the one being turned to, reached since turn_at_since (< 0: not yet).
  double hold_since = -1.0;
  std::vector<double> turn_yaws;
  bool turn_active = false;
  double turn_yaw = 0.0;
  double turn_at_since = -1.0;
  int turn_sweeps = 0;
  // Gust damping of a lost hold (FlightOptions::hold_damping): active since
  // the hold's first tick; the wash-out (low-pass) of the disturbance.
  bool damping = false;
  Eigen::Vector3d damping_ref = Eigen::Vector3d::Zero();
  // The velocity command of the last tick in the world frame (by the
  // dead-reckoned yaw; zero when nothing was sent).
  Eigen::Vector3d last_command_world = Eigen::Vector3d::Zero();
  // The ball radius the trajectory being flown was planned with (set with
  // it); the retreat target and its ball, taken when tracking is lost
  // (FlightOptions::recovery_retreat).
  double segment_radius = 0.0;
  bool has_retreat = false;
  BodyPose retreat_to;
  double retreat_radius = 0.0;
  bool recovery_retreating = false;

  FlightReport report;
  std::vector<Goal> goals;

  Impl(DroneLink* l, const FlightOptions& opts, const sim::World* w)
      : link(l), o(opts), world(w), occupancy(FlightOccupancyOptions(opts)),
        fix_filter(opts.dead_reckoning_filter), scale_estimator(opts.scale) {
    cam_from_body = sim::ForwardCamFromBody(o.camera_offset);
    if (o.collision_at_body) o.planner_options.collision_centre_in_cam = cam_from_body.translation;
    o.planner_options.current_collision_radius =
        o.occupancy.vehicle_radius + o.avoidance_trigger_margin_m;
  }
  Rigid3d CamPose(const BodyPose& b) const {
    return sim::WorldFromBody(b.position, b.yaw) * cam_from_body.Inverse();
  }
  BodyPose BodyOf(const Rigid3d& world_from_cam) const {
    const Rigid3d wb = world_from_cam * cam_from_body;
    const Eigen::Vector3d x = wb.rotation * Eigen::Vector3d::UnitX();
    return BodyPose{wb.translation, std::atan2(x.y(), x.x())};
  }

  void Event(const std::string& kind, const std::string& message) {
    report.events.push_back(FlightEvent{link->Now(), kind, message});
    LOG(INFO) << "t=" << Fixed(link->Now(), 1) << " s " << kind << ": " << message;
  }

  void SetPhase(Phase p, const std::string& why) {
    if (p == phase) return;
    if (p == Phase::kLand) collisions_before_landing = link->State().collisions;
    phase = p;
    phase_start = link->Now();
    Event("phase", PhaseName(p) + (why.empty() ? "" : ": " + why));
  }

  // ---- Dead reckoning.
  static sim::ImuSample ToSample(const LinkImu& m) { return sim::ImuSample{m.time, m.dt, m.accel, m.gyro}; }

  BodyPose DrPose() const {
    if (use_odometry) return OdometryPoseAt(odometry.latest_time());
    // Before the dead reckoning starts there is no state to read (session
    // 19: the navdata odometry read an empty optional's storage here).
    THROW_CHECK_MSG(dr.has_value(), "the dead reckoning has not started");
    return BodyPose{dr->position(), dr->yaw()};
  }
  BodyPose OdometryPoseAt(double t) const {
    BodyPose b;
    odometry.PoseAt(t, &b.position, &b.yaw);
    return b;
  }

  BodyPose DrPoseAt(double t) const {
    if (use_odometry) return OdometryPoseAt(t);
    return DrSampleAt(t).pose;
  }
  // The IMU dead reckoning's state at time t (the last sample at or before t).
  DrSample DrSampleAt(double t) const {
    for (auto it = dr_history.rbegin(); it != dr_history.rend(); ++it)
      if (it->time <= t + 1e-9) return *it;
    if (!dr_history.empty()) return dr_history.front();
    return DrSample{t, DrPose(), dr ? dr->velocity() : Eigen::Vector3d::Zero()};
  }

  void Integrate(const LinkImu& m) {
    if (!dr) return;
    // The accelerometer bias the fixes estimated (zero if not estimated).
    sim::ImuSample sample = ToSample(m);
    sample.accel -= fix_filter.accel_bias();
    dr->Integrate(sample);
    dr_history.push_back(DrSample{m.time, DrPose(), dr->velocity()});
    while (dr_history.size() > 2 && dr_history.front().time < m.time - 5.0) dr_history.pop_front();
  }

  // ---- IMU consistency monitors.
  // Starts an IMU-only dead reckoning at the fix just taken at t (the fused
  // state there is dr_history's first sample) and brings it to now.
  void MonitorStart(double t) {
    if (!dr || dr_history.empty()) return;
    const DrSample& at = dr_history.front();
    Monitor m{sim::DeadReckoning(at.pose.position, at.velocity, at.pose.yaw), fix_filter,
              fix_filter.accel_bias(), t, t};
    monitors.push_back(std::move(m));
    // The IMU since, with the navdata in time order (if used).
    auto nd = navdata_recent.begin();
    while (nd != navdata_recent.end() && nd->time <= t + 1e-9) ++nd;
    for (const auto& s : imu_buffer) {
      if (s.time <= t + 1e-9) continue;
      for (; nd != navdata_recent.end() && nd->time <= s.time - s.dt + 1e-9; ++nd)
        MonitorNavdata(&monitors.back(), *nd);
      MonitorIntegrate(&monitors.back(), s);
    }
    for (; nd != navdata_recent.end(); ++nd) MonitorNavdata(&monitors.back(), *nd);
  }
  // A navdata sample (FlightOptions::navdata_*) as an update of a monitor's
  // dead reckoning at its last sample: the monitors are then vision-free,
  // not IMU-only.
  void MonitorNavdata(Monitor* mon, const LinkNavdata& n) {
    if (n.time < mon->start - 1e-9) return;
    Eigen::Vector3d p = mon->dr.position(), v = mon->dr.velocity();
    const double yaw = mon->dr.yaw();
    if (!NavdataInto(&mon->filter, n, std::max(mon->time, n.time), yaw, &p, &v)) return;
    mon->dr.Reset(p, v, yaw);
    mon->bias = mon->filter.accel_bias();
  }
  // The Kalman updates of `filter` by sample n at time t of a body with
  // yaw `yaw` (the velocity turned into the world by it) on the state *p,
  // *v; false if the sample has nothing the options use.
  bool NavdataInto(FixFilter* filter, const LinkNavdata& n, double t, double yaw,
                   Eigen::Vector3d* p, Eigen::Vector3d* v) const {
    const bool vel = o.navdata_velocity && n.has_velocity && n.velocity.allFinite();
    const bool alt = o.navdata_altitude && n.has_altitude && std::isfinite(n.altitude);
    if (!vel && !alt) return false;
    if (vel) {
      const double c = std::cos(yaw), sn = std::sin(yaw);
      filter->UpdateVelocity(t, 0, o.navdata_velocity_sigma_mps,
                             c * n.velocity.x() - sn * n.velocity.y(), yaw, p, v);
      filter->UpdateVelocity(t, 1, o.navdata_velocity_sigma_mps,
                             sn * n.velocity.x() + c * n.velocity.y(), yaw, p, v);
    }
    if (alt)
      filter->UpdatePosition(t, 2, o.navdata_altitude_sigma_m, o.start_position.z() + n.altitude,
                             yaw, p, v);
    return true;
  }
  void MonitorsNavdata(const LinkNavdata& n) {
    for (auto& mon : monitors) MonitorNavdata(&mon, n);
  }
  void MonitorIntegrate(Monitor* mon, const LinkImu& m) {
    sim::ImuSample sample = ToSample(m);
    sample.accel -= mon->bias;
    mon->dr.Integrate(sample);
    mon->time = m.time;
  }
  void MonitorsIntegrate(const LinkImu& m) {
    for (auto& mon : monitors) MonitorIntegrate(&mon, m);
  }
  // After the fix of a frame captured at t: check the monitors a window old,
  // start one if the last is a quarter window old, or declare the tracking
  // wrong (see FlightOptions).
  void MonitorCheck(double t, double fix_sigma) {
    const double w = o.imu_consistency_window_s;
    if (w <= 0 || use_odometry || !dr) return;
    while (!monitors.empty() && t - monitors.front().start >= w) {
      const Monitor& mon = monitors.front();
      const double d = (dr->position() - mon.dr.position()).norm();
      const double sigma_imu = mon.filter.PositionSigmaAt(mon.time);
      const double sigma = std::sqrt(sigma_imu * sigma_imu + fix_sigma * fix_sigma);
      if (d > o.imu_consistency_sigmas * sigma) {
        Inconsistent(mon, t, d, sigma);
        return;
      }
      monitors.pop_front();
    }
    if (monitors.empty() || t - monitors.back().start >= 0.25 * w - 1e-9) MonitorStart(t);
  }
  // Whether a pose at t lies within imu_consistency_sigmas of the dead
  // reckoning there (its sigma and the fix's).
  bool ImuAgrees(double t, const BodyPose& b, double fix_sigma) const {
    const double sd = fix_filter.PositionSigmaAt(t);
    const double sigma = std::sqrt(sd * sd + fix_sigma * fix_sigma);
    return (b.position - DrPoseAt(t).position).norm() <= o.imu_consistency_sigmas * sigma;
  }
  // `mon` by value: the monitors are cleared below.
  void Inconsistent(Monitor mon, double t, double d, double sigma) {
    ++report.imu_inconsistencies;
    imu_lost = true;
    Event("inconsistent", "visual tracking " + Fixed(d, 2) + " m from the IMU alone over " +
                              Fixed(t - mon.start, 1) + " s (" + Fixed(d / sigma, 1) +
                              " sigma): taken as lost, the dead reckoning goes on from the IMU");
    fix_filter = mon.filter;
    dr->Reset(mon.dr.position(), mon.dr.velocity(), dr->yaw());
    dr_history.clear();
    dr_history.push_back(DrSample{mon.time, DrPose(), dr->velocity()});
    last_good = DrPose();
    monitors.clear();
    localizer->Invalidate();
    if (tracking != TrackingState::kLost) {
      tracking = TrackingState::kLost;
      ++report.localization_losses;
      lost_since = link->Now();
      Event("lost", "tracking taken as lost (IMU consistency)");
    }
  }

  void IntegrateStart(const LinkImu& m) {
    if (!start_dr) {
      start_dr.emplace(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), o.start_yaw);
      start_dr_from = m.time - m.dt;
    } else if (m.time - start_dr_velocity.back().first > 1.5 * m.dt + 1e-9) {
      start_dr_complete = false;
    }
    start_dr->Integrate(ToSample(m));
    start_dr_velocity.emplace_back(m.time, start_dr->velocity());
    while (start_dr_velocity.size() > 2 && start_dr_velocity.front().first < m.time - 5.0)
      start_dr_velocity.pop_front();
  }

  // The velocity the dead reckoning starts with at the first keyframe
  // (captured at t): zero, unless the IMU since the start rejects the rest
  // (FlightOptions::start_rest_sigmas).
  Eigen::Vector3d StartVelocity(double t) const {
    if (o.start_rest_sigmas <= 0 || use_odometry || !start_dr || !start_dr_complete)
      return Eigen::Vector3d::Zero();
    Eigen::Vector3d v = start_dr_velocity.front().second;
    for (auto it = start_dr_velocity.rbegin(); it != start_dr_velocity.rend(); ++it)
      if (it->first <= t + 1e-9) {
        v = it->second;
        break;
      }
    const double sigma = o.start_rest_accel_density * std::sqrt(std::max(t - start_dr_from, 0.0));
    if (v.cwiseAbs().maxCoeff() <= o.start_rest_sigmas * sigma) return Eigen::Vector3d::Zero();
    return v;
  }

  // A visual (or known) fix of the body pose at time t whose position has
  // the standard deviation sigma (m). With the IMU: the dead-reckoned
  // position and velocity at t are corrected by the Kalman gain of
  // fix_filter (the velocity is not replaced by the difference of two noisy
  // fixes, which drifted the recovery of session 4 by 0.5-1 m), the yaw is
  // the fix's; then the IMU samples since t are integrated again. restart:
  // the fix starts the filter (the known start pose) with the velocity
  // restart_velocity.
  void Fix(double t, const BodyPose& b, double sigma, bool restart = false,
           const Eigen::Vector3d& restart_velocity = Eigen::Vector3d::Zero()) {
    if (use_odometry) {
      odometry.Fix(t, b.position, b.yaw);
      has_estimate = true;
      return;
    }
    Eigen::Vector3d p = b.position;
    Eigen::Vector3d v = restart ? restart_velocity : dr ? dr->velocity() : Eigen::Vector3d::Zero();
    if (dr && !restart && fix_filter.started()) {
      const DrSample prior = DrSampleAt(t);
      p = prior.pose.position;
      v = prior.velocity;
      fix_filter.Update(t, sigma, b.position, b.yaw, &p, &v);
    } else {
      fix_filter.Start(t, sigma);
    }
    if (!dr)
      dr.emplace(p, v, b.yaw);
    else
      dr->Reset(p, v, b.yaw);
    dr_history.clear();
    dr_history.push_back(DrSample{t, BodyPose{p, b.yaw}, v});
    for (const auto& m : imu_buffer)
      if (m.time > t + 1e-9) Integrate(m);
    has_estimate = true;
  }

  // ---- Navdata (FlightOptions::navdata_*).
  void ApplyNavdataUntil(double t) {
    while (!navdata_pending.empty() && navdata_pending.front().time <= t + 1e-9) {
      const LinkNavdata n = navdata_pending.front();
      navdata_pending.pop_front();
      // The yaw of the state before this sample's update (as NavdataUpdate);
      // none before the dead reckoning starts (DrPoseAt has no state then).
      if (navdata_odometry && (dr || use_odometry)) navdata_odometry->Add(n, DrPoseAt(n.time).yaw);
      NavdataUpdate(n);
    }
  }
  // One sample as a Kalman update of the dead-reckoned state at its time,
  // then the IMU since integrated again (as Fix).
  void NavdataUpdate(const LinkNavdata& n) {
    if (!dr || use_odometry || !fix_filter.started()) return;
    const bool used = (o.navdata_velocity && n.has_velocity) || (o.navdata_altitude && n.has_altitude);
    if (!used) return;
    if (n.time < fix_filter.time() - 1e-9) {
      ++report.navdata_stale;
      return;
    }
    const DrSample prior = DrSampleAt(n.time);
    Eigen::Vector3d p = prior.pose.position;
    Eigen::Vector3d v = prior.velocity;
    const double yaw = prior.pose.yaw;
    if (!NavdataInto(&fix_filter, n, n.time, yaw, &p, &v)) return;
    dr->Reset(p, v, yaw);
    dr_history.clear();
    dr_history.push_back(DrSample{n.time, BodyPose{p, yaw}, v});
    for (const auto& m : imu_buffer)
      if (m.time > n.time + 1e-9) Integrate(m);
    ++report.navdata_updates;
  }

  // ---- Map, occupancy, measures.
  void RefreshSnapshot() {
    if (!localizer || !localizer->initialised()) return;
    if (localizer->map_version() == snapshot_version) return;
    snapshot_version = localizer->map_version();
    auto m = std::make_unique<Map>(localizer->MapSnapshot());
    if (m->keyframes().empty() || m->points().empty()) return;
    occupancy.InsertKeyframes(*m);
    try {
      criterion.reset();
      evaluator = std::make_unique<MeasuresEvaluator>(*m, o.measures);
      if (o.planner_options.quality_source != QualitySource::kPaper) {
        CriterionQualityOptions co;
        co.source = o.planner_options.quality_source;
        co.calibration = PlannerCriterionCalibration(o.planner_options);
        co.max_with_base = o.planner_options.quality_max_with_paper;
        criterion = std::make_unique<CriterionQualityEvaluator>(*m, *evaluator, co);
      }
    } catch (const InputError& e) {
      Event("warning", std::string("measures not available on this snapshot: ") + e.what());
      evaluator.reset();
      criterion.reset();
    }
    snapshot = std::move(m);
    const size_t nk = snapshot->keyframes().size();
    if (!o.output_dir.empty() && nk / o.snapshot_every > last_snapshot_keyframes / o.snapshot_every) {
      char name[64];
      std::snprintf(name, sizeof(name), "kf_%06zu", nk);
      const fs::path dir = fs::path(o.output_dir) / "maps";
      fs::create_directories(dir);
      WriteNativeMap(*snapshot, (dir / (std::string(name) + ".amap")).string());
      occupancy.WriteBinary((dir / (std::string("octomap_") + (name + 3) + ".bt")).string());
      ++report.snapshots_written;
    }
    last_snapshot_keyframes = nk;
  }

  void ScoreCurrent() {
    if (!has_estimate || !snapshot) return;
    const Rigid3d wc = CamPose(DrPose());
    collision = occupancy.CollisionProbability(wc * o.planner_options.collision_centre_in_cam,
                                               o.planner_options.current_collision_radius,
                                               !o.subcells_narrow_only);
    if (evaluator) {
      quality = QualityEvaluator().Quality(wc.Inverse());
      recent_quality.emplace_back(link->Now(), quality);
      while (recent_quality.size() > 1 &&
             recent_quality.front().first < link->Now() - o.trigger_smoothing_s)
        recent_quality.pop_front();
      likelihood = evaluator->Likelihood(wc.Inverse(), nullptr);
    }
  }

  // The mode class the current pose triggers (Fig. 6), with hysteresis: an
  // avoidance lasts until C < c_avoid, an improvement until Q > q_improve
  // (the planner's own target thresholds), so that Q or C hovering at a
  // threshold does not flip the mode every frame.
  // Mean Q over the last trigger_smoothing_s (the raw Q of a sparse map
  // jumps by several hundredths from frame to frame).
  double SmoothedQuality() const {
    if (recent_quality.empty()) return quality;
    double sum = 0.0;
    for (const auto& [t, q] : recent_quality) sum += q;
    return sum / static_cast<double>(recent_quality.size());
  }
  std::string TriggerClass() const {
    const auto& p = o.planner_options;
    const double quality = SmoothedQuality();
    if (collision > p.max_collision + 1e-6) return "avoid";
    if (trigger_class == "avoid" && collision >= p.avoidance_collision) return "avoid";
    if (evaluator && quality < p.min_quality) return "improve";
    if (evaluator && trigger_class == "improve" && quality <= p.improvement_quality)
      return "improve";
    return "normal";
  }

  // ---- Frames.
  void ProcessFrame(const LinkFrame& f) {
    ++report.frames_processed;
    ApplyNavdataUntil(f.capture_time);
    if (f.has_truth)
      true_centre_of_frame[static_cast<int64_t>(f.index)] =
          f.true_cam_from_world.CentreOfCamFromWorld();
    if (phase == Phase::kInit) {
      if (!init_first_done) {
        // A feature-level frame with fewer features than the initialisation
        // must triangulate (a covered lens at the start) cannot be the
        // first keyframe: wait for the next (our choice; in session 9 random
        // seed 23's first frame had 14 features and seed 55's fell in an
        // occlusion, and every initialisation failed).
        if (o.localizer.kind == "features" &&
            static_cast<int>(f.features.size()) < o.localizer.features.init_min_points) {
          if (!init_first_waiting)
            Event("init", "frame " + std::to_string(f.index) + " has " +
                              std::to_string(f.features.size()) +
                              " features: waiting for a frame to be the first keyframe");
          init_first_waiting = true;
          return;
        }
        const BodyPose start{o.start_position, o.start_yaw};
        const Eigen::Vector3d v0 = StartVelocity(f.capture_time);
        report.init_start_velocity = v0;
        if (v0.squaredNorm() > 0)
          Event("init", "moving at the first keyframe: " + Fixed(v0.norm(), 3) +
                            " m/s on the IMU since the start (rest rejected at " +
                            Fixed(o.start_rest_sigmas, 1) + " sigma)");
        Fix(f.capture_time, start, o.fix_sigma_good_m, true, v0);
        std::string note;
        localizer->Initialise(f, CamPose(start), true, &note);
        init_first_done = true;
        init_start = start.position;
        Event("init", "first keyframe at the start pose (frame " + std::to_string(f.index) + ")");
        return;
      }
      const BodyPose prior = DrPoseAt(f.capture_time);
      std::string note;
      const bool ok = localizer->Initialise(f, CamPose(prior), false, &note);
      last_init_note = note;
      if (ok) {
        report.initialised = true;
        report.init_time_s = link->Now();
        report.init_baseline_m = (prior.position - init_start).norm();
        tracking = TrackingState::kGood;
        const Map m = localizer->MapSnapshot();
        // The latest keyframe's pose is the fix of this frame.
        const Keyframe& kf = m.keyframes().rbegin()->second;
        Fix(f.capture_time, BodyOf(kf.cam_from_world.Inverse()), o.fix_sigma_good_m);
        last_good = DrPose();
        occupancy.CarveFreeCuboid(CamPose(BodyPose{o.start_position, o.start_yaw}), gravity,
                                  o.occupancy.initial_free_size);
        Event("init", "initialised at baseline " +
                          Fixed((prior.position - init_start).norm(), 3) + " m: " + note + ", " +
                          std::to_string(m.points().size()) + " points");
        RefreshSnapshot();
        SetPhase(Phase::kFly, "initialised");
        goal_start_time = link->Now();
        Plan("initialised");
      }
      return;
    }
    if (!localizer->initialised()) return;
    const std::optional<Rigid3d> prior =
        has_estimate ? std::optional<Rigid3d>(CamPose(DrPoseAt(f.capture_time))) : std::nullopt;
    // The frame's camera centre by the navdata alone (FlightOptions::navdata_map_*).
    std::optional<WorldOdometry> odometry;
    if (navdata_odometry) odometry = navdata_odometry->At(f.capture_time);
    if (odometry) {
      // (a height-only odometry's horizontal is the body's estimate: unused)
      const double yaw = DrPoseAt(f.capture_time).yaw;
      const Eigen::Vector3d c =
          CamPose(BodyPose{Eigen::Vector3d(odometry->horizontal.x(), odometry->horizontal.y(),
                                           odometry->height),
                           yaw})
              .translation;
      odometry->horizontal = c.head<2>();
      odometry->height = c.z();
      ++report.navdata_map_frames;
    }
    const auto r = localizer->Track(f, prior, odometry ? &*odometry : nullptr);
    found = r.found;
    attempted = r.attempted;
    const TrackingState before = tracking;
    tracking = r.state;
    double fix_sigma = r.state == TrackingState::kGood ? o.fix_sigma_good_m : o.fix_sigma_poor_m;
    if (o.fix_sigma_from_tracker && r.has_pose && r.has_covariance) {
      const double lmax =
          Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(r.position_covariance).eigenvalues()(2);
      if (std::isfinite(lmax)) fix_sigma = std::sqrt(fix_sigma * fix_sigma + std::max(lmax, 0.0));
    }
    if (r.has_pose && imu_lost && !ImuAgrees(f.capture_time, BodyOf(r.world_from_cam), fix_sigma)) {
      // Lost by the IMU consistency test: a pose the IMU alone cannot have
      // come to is no relocalisation (a map bent by the wrong tracking puts
      // it back where it was).
      ++report.imu_rejected_fixes;
      localizer->Invalidate();
      tracking = TrackingState::kLost;
      return;
    }
    if (r.has_pose) {
      imu_lost = false;
      Fix(f.capture_time, BodyOf(r.world_from_cam), fix_sigma);
      tick_fix_sigma = fix_sigma;
      last_good = BodyOf(r.world_from_cam);
      // After a loss the monitors start anew; an in-frame relocalisation
      // (the ORB front end's) continues them: a wrong one is what they find.
      if (r.relocalised && before == TrackingState::kLost) monitors.clear();
      MonitorCheck(f.capture_time, fix_sigma);
    } else {
      monitors.clear();
    }
    if (o.scale_estimation) {
      if (r.has_pose && r.state == TrackingState::kGood && !r.relocalised)
        scale_estimator.AddFix(f.capture_time, BodyOf(r.world_from_cam).position);
      else
        scale_estimator.Break();
    }
    if (r.state == TrackingState::kLost && before != TrackingState::kLost) {
      ++report.localization_losses;
      lost_since = link->Now();
      if (o.loss_memory && has_estimate) {
        loss_poses.push_back(CamPose(DrPose()));
        if (loss_poses.size() > size_t(std::max(0, o.loss_memory_size)))
          loss_poses.erase(loss_poses.begin());
      }
      Event("lost", "tracking lost (" + std::to_string(r.found) + " of " +
                        std::to_string(r.attempted) + " found)");
    }
    if (r.relocalised) {
      ++report.relocalisations;
      // The ORB front end also relocalises inside one frame (its tracking
      // failed and relocalisation found the pose at once): the loop saw no
      // loss then.
      Event("relocalised", before == TrackingState::kLost
                               ? "after " + Fixed(link->Now() - lost_since, 1) + " s"
                               : std::string("within the frame (no loss)"));
    }
  }

  // ---- Metric scale (FlightOptions::scale_estimation).
  // Applies a correction when the IMU's estimate asks for one; true if it did.
  bool MaybeCorrectScale() {
    if (!o.scale_estimation || use_odometry || !dr || tracking != TrackingState::kGood) return false;
    if (scale_estimator.windows() == scale_checked_windows) return false;
    scale_checked_windows = scale_estimator.windows();
    const auto e = scale_estimator.Estimate();
    if (!e || !scale_estimator.WantsCorrection(*e)) return false;
    const double s = 1.0 / e->lambda;
    ApplyScale(s, CamPose(BodyPose{o.start_position, o.start_yaw}).translation);
    ++report.scale_corrections;
    report.scale_applied *= s;
    Event("scale", "map scaled by " + Fixed(s, 4) + " about the start camera centre (IMU: lambda " +
                       Fixed(e->lambda, 4) + " +- " + Fixed(e->sigma, 4) + " over " +
                       std::to_string(e->windows) + " windows, instrument correlation " +
                       Fixed(e->instrument_correlation, 3) + ")");
    return true;
  }
  // Scales the map and everything the loop keeps in its frame by s about c,
  // and rebuilds the OctoMap from the scaled map.
  void ApplyScale(double s, const Eigen::Vector3d& c) {
    const auto point = [&](Eigen::Vector3d& p) { p = c + s * (p - c); };
    const auto body = [&](BodyPose& b) { point(b.position); };
    localizer->Rescale(s, c);
    scale_estimator.Rescale(s, c);
    Eigen::Vector3d p = dr->position();
    point(p);
    dr->Reset(p, s * dr->velocity(), dr->yaw());
    for (DrSample& h : dr_history) {
      body(h.pose);
      h.velocity *= s;
    }
    body(last_good);
    body(ref.from);
    body(ref.to);
    body(final_approach_from);
    body(retreat_to);
    for (Rigid3d& wc : explored) point(wc.translation);
    for (Rigid3d& wc : loss_poses) point(wc.translation);
    occupancy = OccupancyMap(FlightOccupancyOptions(o));
    occupancy.CarveFreeCuboid(CamPose(BodyPose{o.start_position, o.start_yaw}), gravity,
                              o.occupancy.initial_free_size);
    snapshot_version = ~0ULL;
    RefreshSnapshot();
  }

  // ---- Planning.
  void SetTarget(const BodyPose& target) {
    const BodyPose from = has_estimate ? DrPose() : target;
    ref.from = from;
    ref.to = target;
    ref.t0 = link->Now();
    const Eigen::Vector3d d = target.position - from.position;
    ref.duration = std::max({d.head<2>().norm() / o.max_speed, std::abs(d.z()) / o.max_vertical_speed,
                             std::abs(WrapAngle(target.yaw - from.yaw)) / o.max_yaw_rate});
    has_ref = true;
  }

  void EnterMode(const std::string& m) {
    if (m != mode) {
      ++report.mode_entries[m];
      if (m == "explore") ++report.exploration_entries;
    }
    mode = m;
  }

  void GoalReached() {
    const double t = link->Now();
    report.goal_times_s.push_back(t - goal_start_time);
    ++report.goals_reached;
    const LinkState st = link->State();
    if (st.has_truth) {
      report.goal_true_errors_m.push_back((st.true_position - goals[goal_index].position).norm());
      report.goal_true_yaw_errors_rad.push_back(std::abs(WrapAngle(st.true_yaw - goals[goal_index].yaw)));
    }
    Event("goal", "goal " + std::to_string(goals[goal_index].id) + " reached after " +
                      Fixed(t - goal_start_time, 1) + " s");
    ++goal_index;
    goal_start_time = t;
    new_goal_pending = true;
    explored.clear();
    loss_poses.clear();
    final_approaches_for_goal = 0;
    if (goal_index >= goals.size()) {
      report.success = true;
      report.end_reason = "every goal reached";
      SetPhase(Phase::kLand, "every goal reached");
    }
  }

  void Plan(const std::string& trigger) {
    if (phase != Phase::kFly || goal_index >= goals.size()) return;
    // Every plan ends a final approach; this plan may start one.
    const bool was_final_approach = final_approach && !final_approach_returning;
    final_approach = false;
    final_approach_returning = false;
    const double t = link->Now();
    last_plan_time = t;
    ++report.planner_cycles;
    // The target just reached is ref.to, set with the mode by the last plan.
    if (o.exploration_memory && trigger == "target reached" && mode == "explore" && has_ref) {
      explored.push_back(CamPose(ref.to));
      if (explored.size() > size_t(std::max(0, o.exploration_memory_size)))
        explored.erase(explored.begin());
    }
    const Goal& goal = goals[goal_index];
    const BodyPose goal_body{goal.position, goal.yaw};
    const BodyPose cur = DrPose();
    PlanRecord rec;
    rec.time = t;
    rec.trigger = trigger;
    // The ball of this cycle's attempt (below), for the trajectory it sets.
    double plan_radius = occupancy.options().vehicle_radius;
    const auto t0 = std::chrono::steady_clock::now();
    auto finish = [&](const BodyPose& target, const std::string& m, const std::string& status,
                      const std::string& reason) {
      rec.mode = m;
      rec.status = status;
      last_plan_ok = status == "ok";
      rec.reason = reason;
      rec.target_position = target.position;
      rec.target_yaw = target.yaw;
      rec.current_quality = quality;
      rec.current_collision = collision;
      rec.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      plans_out->push_back(rec);
      // A target where the vehicle already is (hover, or the same pose
      // again): wait for the period or a mode change, do not replan on
      // "target reached" every tick.
      if (has_estimate && (target.position - cur.position).norm() <= o.target_tolerance_m &&
          std::abs(WrapAngle(target.yaw - cur.yaw)) <= o.target_tolerance_rad &&
          m != "improve" && m != "avoid")
        last_plan_ok = false;
      SetTarget(target);
      segment_radius = plan_radius;
      EnterMode(m);
    };
    // A final approach on tracking to `target` (FlightOptions::
    // final_approach_on_tracking); `why` gets the attempt's number.
    auto start_final_approach = [&](const BodyPose& target, const std::string& what,
                                    const std::string& why, bool relaxed) {
      final_approach_relaxed = relaxed;
      ++final_approaches_for_goal;
      ++report.final_approaches;
      final_approach = true;
      final_approach_keyframes = snapshot ? snapshot->keyframes().size() : 0;
      final_approach_from = cur;
      const std::string reason = "final approach on tracking" + what + " (attempt " +
                                 std::to_string(final_approaches_for_goal) + "): " + why;
      Event("final_approach", reason);
      trigger_class = TriggerClass();
      finish(target, "goal", "ok", reason);
    };
    if (o.planner == "naive") {
      if ((cur.position - goal.position).norm() <= o.planner_options.goal_tolerance &&
          std::abs(WrapAngle(goal.yaw - cur.yaw)) <= o.goal_yaw_tolerance_rad) {
        GoalReached();
        if (phase == Phase::kFly) Plan("next goal");
        return;
      }
      new_goal_pending = false;
      finish(goal_body, "goal", "ok", "naive: straight to the goal");
      return;
    }
    if (!snapshot || !evaluator) {
      finish(cur, "hover", "no_map", "no map snapshot yet");
      return;
    }
    const Rigid3d current_cam = CamPose(cur);
    const Rigid3d goal_cam = CamPose(goal_body);
    PlanMode forced = PlanMode::kAuto;
    if (new_goal_pending && o.explore_on_new_goal && TriggerClass() == "normal")
      forced = PlanMode::kExploration;
    new_goal_pending = false;
    // An improvement or avoidance target reached: that emergency is over
    // (the vehicle is at a keyframe pose), go on with the lower levels even
    // if Q at the reached pose falls short of the prediction (our choice).
    const bool after_emergency =
        trigger == "target reached" &&
        (plan_mode == PlanMode::kImprovement || plan_mode == PlanMode::kAvoidance);
    PlanResult r;
    // The margin the loop flies with first; if it leaves no safe pose, the
    // same cycle once more with narrow_collision_margin_m (a passage too
    // narrow for the wide ball).
    std::vector<double> radii = {0.0};  // 0: the occupancy's (vehicle + margin)
    if (o.narrow_collision_margin_m >= 0 && o.narrow_collision_margin_m < o.collision_margin_m)
      radii.push_back(o.occupancy.vehicle_radius + o.narrow_collision_margin_m);
    for (size_t attempt = 0; attempt < radii.size(); ++attempt) {
      try {
        PlannerOptions cycle_options = o.planner_options;
        cycle_options.collision_radius = radii[attempt];
        if (o.subcells_narrow_only) cycle_options.subcells = attempt > 0;
        plan_radius = radii[attempt] > 0 ? radii[attempt] : occupancy.options().vehicle_radius;
        if (o.exploration_memory) cycle_options.exploration_visited = explored;
        if (o.loss_memory) cycle_options.loss_poses = loss_poses;
        Planner planner(*snapshot, *evaluator, occupancy, cycle_options);
        if (after_emergency) {
          r = planner.Plan(current_cam, goal_cam, PlanMode::kGoalStriving);
          if (r.status == PlanStatus::kNoSafePose)
            r = planner.Plan(current_cam, goal_cam, PlanMode::kExploration);
          r.reason = "after the " + PlanModeName(plan_mode) + " target: " + r.reason;
        } else {
          r = planner.Plan(current_cam, goal_cam, forced);
        }
        // FlightOptions::final_approach_body_position: the body at the
        // goal's position, when goal striving has no candidate there, is the
        // position reached, whatever the camera's distance.
        const bool body_at_goal =
            o.final_approach_on_tracking && o.final_approach_body_position &&
            r.status != PlanStatus::kGoalReached && r.mode == PlanMode::kExploration &&
            forced != PlanMode::kExploration &&
            (cur.position - goal.position).norm() <= o.planner_options.goal_tolerance;
        if (r.status == PlanStatus::kGoalReached || body_at_goal) {
          const double yaw_err = WrapAngle(goal.yaw - cur.yaw);
          if (std::abs(yaw_err) <= o.goal_yaw_tolerance_rad) {
            if (was_final_approach) ++report.final_approaches_completed;
            GoalReached();
            if (phase == Phase::kFly) Plan("next goal");
            return;
          }
          // Turn toward the goal's yaw in place: the largest step of the
          // grid's yaw steps (up to its yaw range) whose samples, every
          // quality_sample_yaw, all keep Q >= q_min.
          const auto& po = o.planner_options;
          const VehicleState s0 = StateOf(planner.gravity(), current_cam);
          const int max_steps = po.grid.NumYaws() / 2;
          double tried = -1.0;
          for (int k = max_steps; k >= 1; --k) {
            const double step = std::min(std::abs(yaw_err), k * po.grid.step_yaw);
            if (std::abs(step - tried) < 1e-9) continue;
            tried = step;
            bool ok = true;
            double q_end = 0.0;
            const int n = std::max(1, static_cast<int>(std::ceil(step / po.quality_sample_yaw)));
            for (int i = 1; i <= n && ok; ++i) {
              VehicleState si = s0;
              si[3] = WrapAngle(s0[3] + std::copysign(step * i / n, yaw_err));
              q_end = QualityEvaluator().Quality(PoseOf(planner.gravity(), si).Inverse());
              ok = q_end >= po.min_quality;
            }
            if (!ok) continue;
            VehicleState s1 = s0;
            s1[3] = WrapAngle(s0[3] + std::copysign(step, yaw_err));
            rec.quality = q_end;
            finish(BodyOf(PoseOf(planner.gravity(), s1)), "goal", "ok",
                   "turning toward the goal's yaw by " + Fixed(std::copysign(step, yaw_err), 2) +
                       " rad");
            return;
          }
          // With final_approach_min_ratio: what exploration offers decides
          // whether the turn may go on with a barren view's few points.
          std::optional<PlanResult> explore;
          bool relaxed = false;
          if (o.final_approach_on_tracking && o.final_approach_min_ratio > 0) {
            explore = planner.Plan(current_cam, goal_cam, PlanMode::kExploration);
            relaxed = ExplorationOffersLittle(*explore);
          }
          if (FinalApproachAllowed(relaxed)) {
            // No yaw step keeps the predicted Q >= q_min: turn on the
            // SLAM's tracking instead.
            VehicleState s1 = s0;
            s1[3] = WrapAngle(s0[3] + yaw_err);
            const Rigid3d end = PoseOf(planner.gravity(), s1);
            rec.quality = QualityEvaluator().Quality(end.Inverse());
            start_final_approach(BodyOf(end), ": turn by " + Fixed(yaw_err, 2) + " rad",
                                 "no yaw step keeps Q >= " + Fixed(po.min_quality, 2) +
                                     ", Q at the goal's yaw " + Fixed(rec.quality, 3) +
                                     (relaxed ? RelaxedReason(*explore) : ""),
                                 relaxed);
            return;
          }
          r = explore ? std::move(*explore)
                      : planner.Plan(current_cam, goal_cam, PlanMode::kExploration);
          r.reason = "turning toward the goal's yaw needs exploration: " + r.reason;
        }
        if (r.status == PlanStatus::kNoSafePose &&
            (r.mode == PlanMode::kImprovement || r.mode == PlanMode::kAvoidance)) {
          // No keyframe to fall back to: the lower levels of the hierarchy
          // (our choice; the planner would leave the vehicle hovering).
          const std::string why = r.reason;
          for (PlanMode m : {PlanMode::kGoalStriving, PlanMode::kExploration}) {
            PlanResult f = planner.Plan(current_cam, goal_cam, m);
            if (f.status == PlanStatus::kOk) {
              f.reason = why + "; fell back to " + PlanModeName(m) + ": " + f.reason;
              r = std::move(f);
              break;
            }
          }
        }
      } catch (const InputError& e) {
        finish(cur, "hover", "error", e.what());
        return;
      }
      if (r.status != PlanStatus::kNoSafePose) {
        if (attempt > 0) {
          r.reason = "with the narrow margin " + Fixed(o.narrow_collision_margin_m, 2) +
                     " m (none safe with " + Fixed(o.collision_margin_m, 2) + " m): " + r.reason;
          ++report.narrow_margin_plans;
        }
        break;
      }
    }
    // Near the goal and goal striving has no candidate: the final approach
    // on tracking, if the straight path is free (FlightOptions).
    const double goal_left = (cur.position - goal.position).norm();
    // Not when the body is at the goal's position already: the planner's
    // test is on the camera, camera_offset ahead of the body, which a yaw
    // error beyond 60 degrees (with 0.2 m and 0.2 m) keeps farther than
    // goal_tolerance from the goal's camera, and such an approach, "over
    // 0.01 m", ended at once and spent one of the goal's attempts (the
    // plain lab's first goal spent its three in 5 s; session 20).
    if (o.final_approach_on_tracking && r.mode == PlanMode::kExploration &&
        forced != PlanMode::kExploration && goal_left <= o.final_approach_distance_m &&
        goal_left > o.planner_options.goal_tolerance) {
      const bool relaxed = o.final_approach_min_ratio > 0 && ExplorationOffersLittle(r);
      const bool allowed = FinalApproachAllowed(relaxed);
      BodyPose end;
      const double free =
          allowed ? FreeRetreat(cur, BodyPose{goal.position, cur.yaw}, plan_radius, &end) : 0.0;
      if (allowed && free >= goal_left - 1e-9) {
        // The position only: the goal's yaw, if it is not reached on
        // arrival, is the goal-reached branch's turn.
        const BodyPose target{goal.position, cur.yaw};
        rec.quality = QualityEvaluator().Quality(CamPose(target).Inverse());
        rec.goal_distance = 0.0;
        start_final_approach(target, " over " + Fixed(goal_left, 2) + " m",
                             "goal striving has no candidate (" + r.reason +
                                 "), the straight path is free, Q there " +
                                 Fixed(rec.quality, 3) + (relaxed ? RelaxedReason(r) : ""),
                             relaxed);
        return;
      }
      // Why not, in the plan's reason.
      if (!allowed)
        r.reason += "; no final approach: " +
                    (!FinalApproachBudget()
                         ? std::to_string(final_approaches_for_goal) + " made for this goal"
                         : "tracking " + slam::TrackingStateName(tracking) + ", " +
                               std::to_string(found) + " found");
      else
        r.reason += "; no final approach: the straight path is free for " + Fixed(free, 2) +
                    " of " + Fixed(goal_left, 2) + " m";
    }
    rec.quality = r.quality;
    rec.likelihood = r.likelihood;
    rec.collision = r.collision;
    rec.goal_distance = r.goal_distance;
    plan_mode = r.mode;
    trigger_class = TriggerClass();
    if (r.status == PlanStatus::kNoSafePose) {
      finish(cur, "hover", PlanStatusName(r.status), r.reason);
      return;
    }
    if (r.mode == PlanMode::kExploration && r.goal_space_cells > 0) ++report.goal_space_plans;
    if (r.mode == PlanMode::kExploration && r.wide_exploration) ++report.wide_exploration_plans;
    finish(BodyOf(r.world_from_cam), PlanModeName(r.mode), PlanStatusName(r.status), r.reason);
  }

  // ---- Control.
  VelocityCommand Control() {
    VelocityCommand c;
    if (!has_ref || !has_estimate) return c;
    const double t = link->Now();
    Eigen::Vector3d v_ff;
    double w_ff;
    const BodyPose r = ref.At(t, &v_ff, &w_ff);
    const BodyPose e = DrPose();
    const Eigen::Vector3d v_world = v_ff + o.kp * (r.position - e.position);
    const Eigen::Matrix3d R = sim::WorldFromBody(Eigen::Vector3d::Zero(), e.yaw).rotation.toRotationMatrix();
    c.velocity = R.transpose() * v_world;
    c.yaw_rate = w_ff + o.kp_yaw * WrapAngle(r.yaw - e.yaw);
    c = ClampVelocity(c, o.max_speed, o.max_vertical_speed, o.max_yaw_rate);
    if (o.ki > 0) {
      c.velocity += R.transpose() * integral;
      c = ClampVelocity(c, o.max_command_speed, o.max_vertical_speed, o.max_yaw_rate);
    }
    if (o.approach_gain > 0) {
      const Eigen::Vector3d to_target = ref.to.position - e.position;
      const double d = to_target.norm();
      if (d > 1e-6) {
        const Eigen::Vector3d n = to_target / d;
        const double allowed = o.approach_gain * d;
        Eigen::Vector3d v = R * c.velocity;
        v -= std::max(0.0, v.dot(n) - allowed) * n;
        c.velocity = R.transpose() * v;
        c = ClampVelocity(c, o.max_command_speed, o.max_vertical_speed, o.max_yaw_rate);
      }
    }
    if (o.brake && (o.planner != "naive" || o.brake_naive)) c.velocity = R.transpose() * Brake(e, R * c.velocity);
    return c;
  }

  // The controller's safety filter (our addition, issue 9): for every cell
  // that is not free (P > c_max: unknown or occupied) within
  // brake radius = the checked ball's radius (vehicle + margin) +
  // brake_margin_m of the ball's centre, nearest first, the commanded world
  // velocity v loses its component toward the cell's closest point,
  //   n = (x_cell - centre) / |x_cell - centre|,  v <- v - max(0, v . n) n,
  // so the vehicle never moves deeper into space the planner's ball must
  // not touch (a tracking lag, a gust, a jump of the estimate), it may only
  // slide along or move away. Two passes (a later projection may turn v back
  // toward an earlier cell).
  Eigen::Vector3d Brake(const BodyPose& e, Eigen::Vector3d v) const {
    if (!snapshot || v.squaredNorm() == 0.0) return v;
    const Eigen::Vector3d centre = BallCentre(e);
    const double rb = occupancy.options().vehicle_radius + o.brake_margin_m;
    const double res = occupancy.options().resolution;
    const double c_max = o.planner_options.max_collision;
    const Eigen::Vector3i lo = occupancy.CellIndex(centre.array() - rb);
    const Eigen::Vector3i hi = occupancy.CellIndex(centre.array() + rb);
    std::vector<std::pair<double, Eigen::Vector3d>> blocked;
    for (int i = lo.x(); i <= hi.x(); ++i)
      for (int j = lo.y(); j <= hi.y(); ++j)
        for (int k = lo.z(); k <= hi.z(); ++k) {
          const Eigen::Vector3i idx(i, j, k);
          const Eigen::Vector3d cell_lo = idx.cast<double>() * res;
          const Eigen::Vector3d cell_hi = cell_lo + Eigen::Vector3d::Constant(res);
          const Eigen::Vector3d x = centre.cwiseMax(cell_lo).cwiseMin(cell_hi);
          const double d = (x - centre).norm();
          if (d > rb || d < 1e-9) continue;
          if (occupancy.CellOccupancy(idx) <= c_max) continue;
          blocked.emplace_back(d, (x - centre) / d);
        }
    std::sort(blocked.begin(), blocked.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    for (int pass = 0; pass < 2; ++pass)
      for (const auto& [d, n] : blocked) {
        const double toward = v.dot(n);
        if (toward > 0) v -= toward * n;
      }
    return v;
  }

  // One step of the integral term after the tick's fixes: integrates the
  // horizontal error to the reference while flying or recovering with the
  // link up, else decays (a stale gust must not push the vehicle).
  void UpdateIntegral(double dt) {
    if (o.ki <= 0) return;
    // With the anti-windup, not while a lost hold sends zero velocity: the
    // term would wind up on the dead reckoning's error to a target it does
    // not fly to, and fly it at the relocalisation.
    const bool holding = o.wind_antiwindup && phase == Phase::kRecover && recovery_holding;
    if ((phase == Phase::kFly || phase == Phase::kRecover) && !silent && has_ref && has_estimate &&
        !paused && !holding) {
      Eigen::Vector3d v_ff;
      double w_ff;
      Eigen::Vector3d e = ref.At(link->Now(), &v_ff, &w_ff).position - DrPose().position;
      e.z() = 0.0;
      // Only the error beyond the dead band: the tracking lag of normal
      // flight (a few cm) does not wind the term up.
      const double n = e.norm();
      const double band = o.wind_dead_band_m;
      if (n > band) {
        if (o.wind_antiwindup && e.dot(integral) < 0.0)
          integral -= (integral.dot(e) / (n * n)) * e;
        integral += o.ki * dt * (1.0 - band / n) * e;
      } else {
        integral *= std::exp(-o.ki * dt);
      }
      const double limit = o.max_command_speed - o.max_speed;
      if (integral.norm() > limit) integral *= limit / integral.norm();
    } else {
      integral *= std::exp(-o.ki * dt);
    }
  }

  // ---- Recovery on dead reckoning.
  // The centre of the checked ball of a body pose (the body origin with
  // collision_at_body, else the camera centre), as in ScoreCurrent.
  Eigen::Vector3d BallCentre(const BodyPose& b) const {
    return CamPose(b) * o.planner_options.collision_centre_in_cam;
  }
  // The ball radius of the recovery checks for a path that ends at t_end:
  // the vehicle's (with the margin) + recovery_sigma_factor times the
  // dead-reckoned position's standard deviation then.
  double RecoveryRadius(double t_end) const {
    double r = occupancy.options().vehicle_radius;
    if (!use_odometry && fix_filter.started())
      r += o.recovery_sigma_factor * fix_filter.PositionSigmaAt(t_end);
    return r;
  }
  // C of the straight path from the estimate now to `target` with the
  // recovery ball (radius at the path's end, at the controller's speeds).
  double RecoveryPathCollision(const BodyPose& target, double* radius = nullptr) const {
    const BodyPose cur = DrPose();
    const Eigen::Vector3d d = target.position - cur.position;
    const double duration =
        std::max(d.head<2>().norm() / o.max_speed, std::abs(d.z()) / o.max_vertical_speed);
    const double r = RecoveryRadius(link->Now() + duration);
    if (radius) *radius = r;
    return occupancy.TrajectoryCollisionProbability(BallCentre(cur), BallCentre(target), r,
                                                    !o.subcells_narrow_only);
  }
  // How far the straight path cur -> to keeps C <= c_max for a ball of
  // `radius` (samples every resolution / 2 after cur, as the planner's
  // trajectory check: the ball where the vehicle already is does not count),
  // and the body pose there in *target (yaw: the
  // end's with the ball on the body origin, where a turn does not move it,
  // else interpolated like the position).
  double FreeRetreat(const BodyPose& cur, const BodyPose& to, double radius,
                     BodyPose* target) const {
    const double c_max = o.planner_options.max_collision;
    const double length = (to.position - cur.position).norm();
    const int n = std::max(1, static_cast<int>(std::ceil(length / (0.5 * occupancy.options().resolution))));
    const double dyaw = WrapAngle(to.yaw - cur.yaw);
    auto at = [&](double a) {
      BodyPose b;
      b.position = cur.position + a * (to.position - cur.position);
      b.yaw = o.collision_at_body ? to.yaw : WrapAngle(cur.yaw + a * dyaw);
      return b;
    };
    int last = 0;
    for (int i = 1; i <= n; ++i) {
      if (occupancy.CollisionProbability(BallCentre(at(double(i) / n)), radius,
                                         !o.subcells_narrow_only) > c_max)
        break;
      last = i;
    }
    *target = at(double(last) / n);
    return length * last / n;
  }
  // At the start of a recovery and every recovery_check_period_s: keep the
  // path toward the recovery target if it is free with the grown ball (C <=
  // c_max), else take the nearest keyframe (of at most 10, by distance to the
  // estimate) whose path is, else stop and hold (HoldCommand), turning in
  // place toward the target's yaw when the ball is on the body origin (a
  // turn does not move it).
  //
  // Before holding (recovery_retreat): back along the trajectory being flown
  // at the loss, toward its start, as far as the straight path there keeps
  // C <= c_max for the ball that trajectory was planned with (FreeRetreat),
  // if that is at least recovery_retreat_min_m; once per loss. Once
  // retreating, the periodic checks keep that ball; a retreat that is no
  // longer free holds.
  void CheckRecoveryPath(bool force) {
    const double now = link->Now();
    if (recovery_holding || !has_ref) return;
    if (!force && now - recovery_checked_at < o.recovery_check_period_s) return;
    recovery_checked_at = now;
    const double c_max = o.planner_options.max_collision;
    const BodyPose cur = DrPose();
    auto hold = [&](const std::string& why) {
      BodyPose h = cur;
      if (o.collision_at_body) h.yaw = ref.to.yaw;
      Event("recovery", why + ": stopping, holding with zero velocity");
      SetTarget(h);
      recovery_holding = true;
      recovery_retreating = false;
      EnterMode("recover_hold");
    };
    if (recovery_retreating) {
      BodyPose end;
      const double left = (ref.to.position - cur.position).norm();
      const double free = FreeRetreat(cur, ref.to, retreat_radius, &end);
      if (free < left - 1e-9)
        hold("retreat not free any more (free for " + Fixed(free, 2) + " of " + Fixed(left, 2) +
             " m, ball " + Fixed(retreat_radius, 2) + " m)");
      return;
    }
    double radius = 0.0;
    const double c = RecoveryPathCollision(ref.to, &radius);
    if (c <= c_max) return;
    std::vector<std::pair<double, BodyPose>> candidates;
    if (snapshot)
      for (const auto& [id, kf] : snapshot->keyframes()) {
        const BodyPose b = BodyOf(kf.cam_from_world.Inverse());
        if ((b.position - ref.to.position).norm() < 1e-6) continue;
        candidates.emplace_back((b.position - cur.position).norm(), b);
      }
    std::sort(candidates.begin(), candidates.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    if (candidates.size() > 10) candidates.resize(10);
    for (const auto& [d, b] : candidates) {
      double rb = 0.0;
      const double cb = RecoveryPathCollision(b, &rb);
      if (cb <= c_max) {
        Event("recovery", "path not free (C " + Fixed(c, 2) + ", ball " + Fixed(radius, 2) +
                              " m): toward the keyframe " + Fixed(d, 2) + " m away (C " +
                              Fixed(cb, 2) + ", ball " + Fixed(rb, 2) + " m)");
        SetTarget(b);
        return;
      }
    }
    std::string why = "no free path (C " + Fixed(c, 2) + ", ball " + Fixed(radius, 2) + " m)";
    if (o.recovery_retreat && has_retreat) {
      BodyPose target;
      const double back = (retreat_to.position - cur.position).norm();
      const double free = FreeRetreat(cur, retreat_to, retreat_radius, &target);
      if (free >= o.recovery_retreat_min_m) {
        Event("recovery", why + ": retreating along the flown trajectory toward its start, " +
                              Fixed(free, 2) + " of " + Fixed(back, 2) + " m back (ball " +
                              Fixed(retreat_radius, 2) + " m)");
        SetTarget(target);
        recovery_retreating = true;
        has_retreat = false;  // once per loss
        ++report.recovery_retreats;
        return;
      }
      why += "; the retreat toward the trajectory's start (" + Fixed(back, 2) + " m back) is free for " +
             Fixed(free, 2) + " m only (ball " + Fixed(retreat_radius, 2) + " m)";
    }
    hold(why);
  }

  // While a recovery holds: zero velocity (the link's own hold, as the
  // hover after a timed-out recovery), only the yaw turned toward the
  // target's by the yaw gain. Holding the dead-reckoned position with the P
  // and integral terms instead flew the vehicle 1 m in 8 s into an obstacle
  // (random seed 8): the dead reckoning drifts with the accelerometer bias
  // (0.03-0.05 m/s^2, b t^2 / 2), and the controller follows the drift.
  VelocityCommand HoldCommand() const {
    VelocityCommand c;
    if (!has_ref || !has_estimate) return c;
    c.yaw_rate = o.kp_yaw * WrapAngle(ref.to.yaw - DrPose().yaw);
    return ClampVelocity(c, o.max_speed, o.max_vertical_speed, o.max_yaw_rate);
  }

  bool RecoveryTurnOn() const { return o.recovery_turn && o.collision_at_body; }
  // The loss's turn state back to "not holding" (a new loss, relocalised).
  void ResetRecoveryTurn() {
    hold_since = -1.0;
    turn_yaws.clear();
    turn_active = false;
    turn_at_since = -1.0;
    turn_sweeps = 0;
  }
  // The yaws of one sweep from the dead-reckoned pose: recovery_turn_yaws
  // evenly spaced from the yaw held, that one last, the others by Q of the
  // camera there on the current map (higher first; equal Q: the smaller
  // turn first). Q knows the map's points, their viewing angle and scale,
  // not what hides them: the yaw held is where they were not found.
  void PlanRecoveryTurn(const BodyPose& cur) {
    const int n = o.recovery_turn_yaws;
    std::vector<std::tuple<double, double, double>> ranked;  // (-Q, |turn|, yaw)
    for (int k = 1; k < n; ++k) {
      const double turn = WrapAngle(2.0 * M_PI * k / n);
      const double yaw = WrapAngle(cur.yaw + turn);
      double q = 0.0;
      if (evaluator) q = QualityEvaluator().Quality(CamPose(BodyPose{cur.position, yaw}).Inverse());
      ranked.emplace_back(-q, std::abs(turn), yaw);
    }
    std::stable_sort(ranked.begin(), ranked.end());
    turn_yaws.clear();
    for (const auto& [nq, t, yaw] : ranked) turn_yaws.push_back(yaw);
    turn_yaws.push_back(cur.yaw);
    ++turn_sweeps;
  }
  // While lost and holding, with FlightOptions::recovery_turn: zero velocity
  // and the yaw toward the sweep's current yaw (HoldCommand before the delay).
  VelocityCommand RecoveryTurnCommand(double now) {
    if (hold_since < 0) hold_since = now;
    if (!has_estimate || now - hold_since < o.recovery_turn_delay_s) return HoldCommand();
    const BodyPose cur = DrPose();
    if (turn_active) {
      if (turn_at_since < 0 &&
          std::abs(WrapAngle(turn_yaw - cur.yaw)) <= o.recovery_turn_tolerance_rad)
        turn_at_since = now;
      if (turn_at_since >= 0 && now - turn_at_since >= o.recovery_turn_dwell_s) turn_active = false;
    }
    if (!turn_active) {
      if (turn_yaws.empty()) PlanRecoveryTurn(cur);
      turn_yaw = turn_yaws.front();
      turn_yaws.erase(turn_yaws.begin());
      turn_active = true;
      turn_at_since = -1.0;
      ++report.recovery_turns;
      const int n = o.recovery_turn_yaws;
      Event("recovery", "turning in place to yaw " + Fixed(turn_yaw, 2) + " rad (" +
                            std::to_string(n - int(turn_yaws.size())) + " of " + std::to_string(n) +
                            " of sweep " + std::to_string(turn_sweeps) + ")");
    }
    VelocityCommand c;
    c.yaw_rate = o.kp_yaw * WrapAngle(turn_yaw - cur.yaw);
    return ClampVelocity(c, o.max_speed, o.max_vertical_speed, o.max_yaw_rate);
  }

  // Gust damping while lost and holding (FlightOptions::hold_damping), a
  // disturbance observer on the IMU: what moved the vehicle beyond the last
  // command, d = v_DR - c_prev (world; a gust, the coast into the hold, the
  // onboard hold's pull back), less its wash-out (a first-order low-pass of
  // time constant hold_damping_washout_s, started at d on the hold's first
  // tick, so that the dead reckoning's velocity error at the loss is not
  // flown), is cancelled by the fraction
  // hold_damping beyond the dead band, within the controller's speed
  // limits. The slow drift of the dead reckoning (its velocity error at the
  // loss, what is left of the bias) is washed out instead of being
  // followed. (Opposing the measured velocity itself instead rang: the
  // link's velocity hold answers within a tick, so a gain above 1 on it
  // oscillated at the tick rate.)
  VelocityCommand DampGusts(VelocityCommand c, double now, double dt) {
    const Eigen::Vector3d d = dr->velocity() - last_command_world;
    if (!damping) {
      damping = true;
      // From zero (hold_damping_from_zero): what moves the vehicle at the
      // hold's start (a gust already blowing, the coast) is cancelled too.
      damping_ref = o.hold_damping_from_zero ? Eigen::Vector3d::Zero().eval() : d;
    } else if (dt > 0) {
      damping_ref += (1.0 - std::exp(-dt / o.hold_damping_washout_s)) * (d - damping_ref);
    }
    CancelDisturbance(d - damping_ref, o.hold_damping,
                      DampingBand(o.hold_damping_dead_band, o.hold_damping_sigmas, now), &c);
    return c;
  }

  // The dead band of a damping: `base`, at least `sigmas` times the fix
  // filter's velocity standard deviation at `now`.
  double DampingBand(double base, double sigmas, double now) const {
    if (sigmas > 0 && fix_filter.started())
      return std::max(base, sigmas * fix_filter.VelocitySigmaAt(now));
    return base;
  }
  // Adds -gain (1 - band / |d|) d to the command (d in the world frame;
  // horizontally within max_speed, vertically within max_vertical_speed)
  // when |d| > band; returns the size of what was added (0: nothing).
  double CancelDisturbance(const Eigen::Vector3d& d, double gain, double band,
                           VelocityCommand* c) const {
    const double n = d.norm();
    if (n <= band) return 0.0;
    Eigen::Vector3d u = -gain * (1.0 - band / n) * d;
    const double h = std::hypot(u.x(), u.y());
    if (h > o.max_speed) u.head<2>() *= o.max_speed / h;
    u.z() = std::clamp(u.z(), -o.max_vertical_speed, o.max_vertical_speed);
    c->velocity += Eigen::AngleAxisd(dr->yaw(), Eigen::Vector3d::UnitZ()).inverse() * u;
    return u.norm();
  }

  // Gust damping in flight (FlightOptions::flight_damping).
  VelocityCommand DampFlightGusts(VelocityCommand c, double now) {
    const double added = CancelDisturbance(
        dr->velocity() - last_command_world, o.flight_damping,
        DampingBand(o.flight_damping_dead_band, o.flight_damping_sigmas, now), &c);
    if (added == 0.0) return c;
    const int64_t k = ++report.flight_damping_ticks;
    report.flight_damping_mean_mps += (added - report.flight_damping_mean_mps) / double(k);
    return ClampVelocity(c, o.max_command_speed, o.max_vertical_speed, o.max_yaw_rate);
  }

  // Whether a final approach on tracking may start now (FlightOptions).
  bool FinalApproachAllowed(bool relaxed = false) const {
    return o.final_approach_on_tracking && tracking == TrackingState::kGood &&
           FinalApproachPointsOk(relaxed) && FinalApproachBudget();
  }

  // Enough points found for a final approach to start or go on
  // (FlightOptions::final_approach_min_found; relaxed: also
  // final_approach_min_ratio's fewer).
  bool FinalApproachPointsOk(bool relaxed) const {
    if (found >= o.final_approach_min_found) return true;
    return relaxed && o.final_approach_min_ratio > 0 &&
           found >= o.final_approach_ratio_min_found && attempted > 0 &&
           found >= o.final_approach_min_ratio * attempted;
  }

  // Exploration's target would triangulate fewer than
  // final_approach_ratio_max_likelihood new points (the paper's L): the map
  // cannot grow there, so the tracking's few points are all the approach
  // will get. No safe exploration target says nothing of that (in the rich
  // lab's first seconds there is none, and the view ahead is unmapped, not
  // barren), so it does not count.
  bool ExplorationOffersLittle(const PlanResult& explore) const {
    return explore.mode == PlanMode::kExploration && explore.status == PlanStatus::kOk &&
           explore.likelihood < o.final_approach_ratio_max_likelihood;
  }

  std::string RelaxedReason(const PlanResult& explore) const {
    return "; exploration offers L = " + Fixed(explore.likelihood, 2) + " < " +
           Fixed(o.final_approach_ratio_max_likelihood, 2) + ": on with " +
           Fixed(100.0 * o.final_approach_min_ratio, 0) + " % of the points attempted";
  }

  // The goal's attempts are left, or the map has grown by
  // final_approach_retry_keyframes since the last one started.
  bool FinalApproachBudget() const {
    if (final_approaches_for_goal < o.final_approach_attempts) return true;
    return o.final_approach_retry_keyframes > 0 && snapshot &&
           snapshot->keyframes().size() >=
               final_approach_keyframes + static_cast<size_t>(o.final_approach_retry_keyframes);
  }

  bool TargetReached() const {
    if (!has_ref || !ref.Finished(link->Now())) return false;
    const BodyPose e = DrPose();
    return (e.position - ref.to.position).norm() <= o.target_tolerance_m &&
           std::abs(WrapAngle(ref.to.yaw - e.yaw)) <= o.target_tolerance_rad;
  }

  std::vector<PlanRecord>* plans_out = nullptr;
};

FlightLoop::FlightLoop(DroneLink* link, const FlightOptions& options, const sim::World* world)
    : impl_(std::make_unique<Impl>(link, options, world)) {
  const std::string problem = options.Check();
  if (!problem.empty()) throw InputError("flight options", "", "", problem);
  impl_->plans_out = &plans_;
}

FlightLoop::~FlightLoop() = default;

void FlightLoop::RequestStop() { stop_ = true; }
void FlightLoop::EmergencyStop() { estop_ = true; }
void FlightLoop::SetPaused(bool paused) { paused_ = paused; }
void FlightLoop::TakeOver(const VelocityCommand& command) {
  std::lock_guard<std::mutex> lock(takeover_mutex_);
  takeover_command_ = command;
  takeover_ = true;
}
void FlightLoop::ReleaseTakeOver() { takeover_ = false; }
void FlightLoop::AddGoal(const Goal& goal) {
  std::lock_guard<std::mutex> lock(takeover_mutex_);
  pending_goals_.push_back(goal);
}

FlightReport FlightLoop::Run(const std::vector<Goal>& goals) {
  Impl& s = *impl_;
  DroneLink& link = *s.link;
  const FlightOptions& o = s.o;
  if (goals.empty()) throw InputError("--goals", "", "", "no goals");
  s.goals = goals;
  s.report.goals_total = goals.size();
  s.report.link = link.Describe();
  s.report.command_line = o.command_line;
  s.report.planner = o.planner;
  s.report.localizer = o.localizer.kind;
  s.report.goal_tolerance_m = o.planner_options.goal_tolerance;
  s.report.goal_yaw_tolerance_rad = o.goal_yaw_tolerance_rad;
  // Dead reckoning (and so the initialisation's metric baseline): the
  // link's own odometry when it has one (auto), else the IMU.
  if (o.dead_reckoning == "odometry" && !link.HasOdometry())
    throw InputError("--dead-reckoning", "", "odometry",
                     "link '" + link.Name() + "' has no odometry of its own (use imu)");
  s.use_odometry =
      o.dead_reckoning == "odometry" || (o.dead_reckoning == "auto" && link.HasOdometry());
  s.report.dead_reckoning = s.use_odometry ? "odometry" : "imu";
  const auto wall0 = std::chrono::steady_clock::now();
  if (!o.output_dir.empty()) fs::create_directories(o.output_dir);

  std::string error;
  if (!link.Connect(&error)) throw InputError("--link", "", "connect", error);
  s.localizer = MakeLocalizer(link.camera(), o.localizer);
  if (o.navdata_map_velocity || o.navdata_map_altitude) {
    NavdataOdometryOptions no;
    no.use_velocity = o.navdata_map_velocity;
    no.use_altitude = o.navdata_map_altitude;
    no.velocity_sigma = o.navdata_map_sigma;
    no.altitude_sigma = o.navdata_altitude_sigma_m;
    no.start_height = o.start_position.z();
    s.navdata_odometry.emplace(no);
  }
  s.Event("connected", link.Describe());
  s.Event("dead_reckoning", s.use_odometry ? "on the link's odometry" : "on the IMU");
  s.phase = Phase::kTakeoff;
  s.phase_start = link.Now();
  s.last_data_time = link.Now();

  const bool progress = o.progress && ProgressBar::Enabled();
  std::unique_ptr<ProgressBar> bar;
  if (progress)
    bar = std::make_unique<ProgressBar>("fly", static_cast<size_t>(o.max_duration_s / o.tick_s));
  double last_tick_time = link.Now();
  std::string last_mode_for_time = s.mode;
  bool land_sent = false;
  double land_started = 0.0;

  while (s.phase != Phase::kDone) {
    const double now0 = link.Now();
    if (estop_) {
      link.EmergencyStop();
      s.report.end_reason = "emergency stop";
      s.Event("stop", "emergency stop");
      break;
    }
    if (stop_ && s.phase != Phase::kLand) {
      if (s.report.end_reason.empty()) s.report.end_reason = "stopped by the client";
      s.SetPhase(Phase::kLand, "stop requested");
    }
    if (now0 >= o.max_duration_s && s.phase != Phase::kLand) {
      if (s.report.end_reason.empty()) s.report.end_reason = "max duration reached";
      s.SetPhase(Phase::kLand, "max duration");
    }

    {
      std::lock_guard<std::mutex> lock(takeover_mutex_);
      for (const Goal& g : pending_goals_) {
        if (s.phase == Phase::kLand || s.phase == Phase::kDone) {
          s.Event("goal", "goal " + std::to_string(g.id) + " ignored: landing");
          continue;
        }
        s.goals.push_back(g);
        ++s.report.goals_total;
        s.Event("goal", "goal " + std::to_string(g.id) + " received");
      }
      pending_goals_.clear();
    }
    const auto wall_tick = std::chrono::steady_clock::now();
    link.Advance(o.tick_s);
    const double now = link.Now();

    // IMU, and navdata: always polled (a link keeps what is not), used if
    // asked; the monitors take it in time order with the IMU at once, the
    // fused state after navdata_delay_s (ApplyNavdataUntil).
    const auto imu = link.PollImu();
    std::vector<LinkNavdata> navdata = link.PollNavdata();
    if (!o.navdata_velocity && !o.navdata_altitude && !o.navdata_map_velocity &&
        !o.navdata_map_altitude)
      navdata.clear();
    std::stable_sort(navdata.begin(), navdata.end(),
                     [](const LinkNavdata& a, const LinkNavdata& b) { return a.time < b.time; });
    size_t next_navdata = 0;
    for (const auto& m : imu) {
      for (; next_navdata < navdata.size() && navdata[next_navdata].time <= m.time - m.dt + 1e-9;
           ++next_navdata)
        s.MonitorsNavdata(navdata[next_navdata]);
      s.imu_buffer.push_back(m);
      if (!s.dr && !s.use_odometry && o.start_rest_sigmas > 0) s.IntegrateStart(m);
      if (o.scale_estimation && s.dr && !s.use_odometry)
        s.scale_estimator.AddImu(s.ToSample(m), s.dr->yaw());
      s.Integrate(m);
      s.MonitorsIntegrate(m);
    }
    for (; next_navdata < navdata.size(); ++next_navdata) s.MonitorsNavdata(navdata[next_navdata]);
    while (!s.imu_buffer.empty() && s.imu_buffer.front().time < now - 5.0) s.imu_buffer.pop_front();
    for (const auto& n : navdata) {
      s.navdata_pending.push_back(n);
      s.navdata_recent.push_back(n);
    }
    while (!s.navdata_recent.empty() && s.navdata_recent.front().time < now - 5.0)
      s.navdata_recent.pop_front();
    const auto odometry = link.PollOdometry();
    for (const auto& m : odometry) s.odometry.Add(m);
    // Frames, in capture order; late ones (older than the last processed) dropped.
    auto frames = link.PollFrames();
    std::sort(frames.begin(), frames.end(),
              [](const LinkFrame& a, const LinkFrame& b) { return a.index < b.index; });
    if (!imu.empty() || !odometry.empty() || !frames.empty()) s.last_data_time = now;
    bool new_frame = false;
    for (const auto& f : frames) {
      ++s.report.frames_received;
      if (static_cast<int64_t>(f.index) <= s.last_frame_index) {
        ++s.report.frames_late;
        continue;
      }
      s.last_frame_index = static_cast<int64_t>(f.index);
      if (s.phase == Phase::kTakeoff || s.phase == Phase::kSettle || s.phase == Phase::kLand ||
          s.phase == Phase::kDone)
        continue;
      s.ProcessFrame(f);
      new_frame = true;
    }
    s.ApplyNavdataUntil(now - o.navdata_delay_s);
    s.RefreshSnapshot();
    if (new_frame) s.ScoreCurrent();

    const LinkState st = link.State();
    s.paused = paused_ || takeover_;
    s.UpdateIntegral(now - now0);
    // Link silence.
    const bool silent_now = !st.connected || now - s.last_data_time > o.silence_hold_s;
    if (silent_now && !s.silent) {
      s.silent = true;
      s.silent_since = now;
      ++s.report.link_silences;
      s.Event("link", "silent: holding position (zero velocity)");
    } else if (!silent_now && s.silent) {
      s.silent = false;
      s.report.link_silence_s += now - s.silent_since;
      s.Event("link", "back after " + Fixed(now - s.silent_since, 1) + " s");
      if (s.phase == Phase::kFly) s.Plan("link back");
    }
    if (s.silent && now - s.silent_since > o.silence_land_s && s.phase != Phase::kLand) {
      if (s.report.end_reason.empty()) s.report.end_reason = "link silent too long";
      s.SetPhase(Phase::kLand, "link silent for " + Fixed(now - s.silent_since, 1) + " s");
    }

    // Behaviour.
    VelocityCommand cmd;
    switch (s.phase) {
      case Phase::kTakeoff: {
        s.EnterMode("takeoff");
        std::string err;
        if (link.Takeoff(&err)) {
          s.Event("takeoff", "airborne");
          s.SetPhase(Phase::kSettle, "");
        } else if (++s.takeoff_attempts >= 20) {
          s.report.end_reason = "take-off failed: " + err;
          s.Event("error", s.report.end_reason);
          s.phase = Phase::kDone;
        }
        break;
      }
      case Phase::kSettle:
        s.EnterMode("settle");
        if (now - s.phase_start >= o.settle_s) s.SetPhase(Phase::kInit, "initialisation manoeuvre");
        break;
      case Phase::kInit: {
        s.EnterMode("init");
        if (s.init_first_done) {
          cmd.velocity = Eigen::Vector3d(0, o.init_direction * o.init_speed, 0);
          if (s.has_estimate &&
              (s.DrPose().position - s.init_start).norm() > o.init_max_baseline_m) {
            s.report.end_reason = "initialisation failed";
            s.Event("error", "no initialisation within " + Fixed(o.init_max_baseline_m, 2) +
                                 " m of sideways flight (last attempt: " + s.last_init_note +
                                 ")");
            s.SetPhase(Phase::kLand, "initialisation failed");
          }
        }
        break;
      }
      case Phase::kFly: {
        if (s.tracking == TrackingState::kLost) {
          ++s.report.recoveries;
          s.lost_since = now;
          // The start of the trajectory being flown, for the retreat.
          s.has_retreat = s.has_ref;
          s.retreat_to = s.ref.from;
          s.retreat_radius =
              s.segment_radius > 0 ? s.segment_radius : s.occupancy.options().vehicle_radius;
          // The keyframe closest to the last good position.
          BodyPose target = s.last_good;
          double best = 1e30;
          if (s.snapshot)
            for (const auto& [id, kf] : s.snapshot->keyframes()) {
              const BodyPose b = s.BodyOf(kf.cam_from_world.Inverse());
              const double d = (b.position - s.last_good.position).norm();
              if (d < best) {
                best = d;
                target = b;
              }
            }
          s.SetTarget(target);
          s.EnterMode("recover");
          s.SetPhase(Phase::kRecover, "toward the closest keyframe on dead reckoning");
          s.recovery_holding = false;
          s.recovery_retreating = false;
          s.ResetRecoveryTurn();
          s.CheckRecoveryPath(true);
          cmd = s.Control();
          break;
        }
        if (paused_) {
          s.EnterMode("paused");
          break;
        }
        if (s.silent) {
          s.EnterMode("hold");
          break;
        }
        if (s.mode == "hold" || s.mode == "paused") s.Plan("resume");
        const std::string tc = s.TriggerClass();
        if (s.final_approach) {
          // A final approach on tracking: only bad tracking, a collision
          // emergency or its end interrupt it.
          if (!s.final_approach_returning &&
              (s.tracking != TrackingState::kGood ||
               !s.FinalApproachPointsOk(s.final_approach_relaxed))) {
            // The loop plans as usual from here (the goal may be reached
            // already); if that finds no safe pose, the vehicle flies back
            // to where the approach started, where Q was what the planner
            // asks for, and plans there.
            const std::string why = "tracking " + slam::TrackingStateName(s.tracking) + ", " +
                                    std::to_string(s.found) + " found";
            s.Event("final_approach", "ended: " + why);
            const BodyPose from = s.final_approach_from;
            s.Plan("final approach: " + why);
            if (s.phase == Phase::kFly && s.mode == "hover") {
              s.Event("final_approach", "no safe pose from where it ended: back to where it started");
              s.final_approach = true;
              s.final_approach_returning = true;
              s.SetTarget(from);
            }
          } else if (tc == "avoid" && s.trigger_class != "avoid") {
            s.Plan("mode change (" + s.trigger_class + " -> avoid)");
          } else if (s.TargetReached()) {
            s.Plan(s.final_approach_returning ? "final approach: back where it started"
                                              : "target reached");
          } else if (now - s.ref.t0 > s.ref.duration + o.final_approach_slack_s) {
            // Not there in time (the brake, a gust): the period's replan
            // waits for the approach, so this is what ends it.
            s.Event("final_approach", "ended: not at its target " +
                                          Fixed(o.final_approach_slack_s, 1) +
                                          " s after the reference's end");
            s.Plan("final approach: not at its target in time");
          }
          if (s.phase == Phase::kFly) cmd = s.Control();
          break;
        }
        if (s.MaybeCorrectScale()) {
          s.Plan("scale corrected");
          if (s.phase == Phase::kFly) cmd = s.Control();
          break;
        }
        const bool mode_changed = o.planner == "paper" && !s.trigger_class.empty() &&
                                  tc != s.trigger_class;
        if (now - s.last_plan_time >= o.replan_period_s) {
          s.Plan("period");
        } else if (now - s.last_plan_time >= o.min_replan_interval_s) {
          if (mode_changed)
            s.Plan("mode change (" + s.trigger_class + " -> " + tc + ")");
          else if (s.last_plan_ok && s.TargetReached())
            s.Plan("target reached");
        }
        if (s.phase == Phase::kFly) cmd = s.Control();
        break;
      }
      case Phase::kRecover: {
        if (s.tracking != TrackingState::kLost) {
          ++s.report.recoveries_successful;
          s.SetPhase(Phase::kFly, "relocalised");
          s.Plan("relocalised");
          cmd = s.Control();
          break;
        }
        if (now - s.phase_start <= o.recovery_timeout_s) {
          s.CheckRecoveryPath(false);
          if (!s.recovery_holding && o.recovery_retreat && s.TargetReached()) {
            // At the recovery target and still lost: hold with zero velocity
            // rather than the drifting dead-reckoned position.
            s.Event("recovery", "at the recovery target, still lost: holding with zero velocity");
            s.recovery_holding = true;
            s.recovery_retreating = false;
            s.EnterMode("recover_hold");
          }
          cmd = !s.recovery_holding ? s.Control()
                : s.RecoveryTurnOn()  ? s.RecoveryTurnCommand(now)
                                     : s.HoldCommand();
        } else {
          s.EnterMode("hover");
          s.SetPhase(Phase::kHover, "recovery timed out, hovering");
        }
        break;
      }
      case Phase::kHover: {
        if (s.tracking != TrackingState::kLost) {
          ++s.report.recoveries_successful;
          s.SetPhase(Phase::kFly, "relocalised while hovering");
          s.Plan("relocalised");
          cmd = s.Control();
        } else if (now - s.lost_since > o.lost_land_timeout_s) {
          s.report.end_reason = "localization lost";
          s.SetPhase(Phase::kLand, "no relocalisation within " + Fixed(o.lost_land_timeout_s, 0) + " s");
        } else if (s.RecoveryTurnOn()) {
          cmd = s.RecoveryTurnCommand(now);
        }
        break;
      }
      case Phase::kLand: {
        s.EnterMode("land");
        if (!land_sent) {
          std::string err;
          if (link.Land(&err)) {
            land_sent = true;
            land_started = now;
          } else if (now - s.phase_start > o.silence_land_s) {
            s.Event("error", "landing not acknowledged: " + err + "; emergency stop");
            link.EmergencyStop();
            s.phase = Phase::kDone;
          }
        } else if (!link.State().flying) {
          s.report.landed = true;
          s.Event("landed", "after " + Fixed(now - land_started, 1) + " s");
          s.phase = Phase::kDone;
        } else if (now - land_started > 60.0) {
          s.Event("error", "landing did not complete in 60 s");
          s.phase = Phase::kDone;
        }
        break;
      }
      case Phase::kDone: break;
    }
    if (takeover_) {
      std::lock_guard<std::mutex> lock(takeover_mutex_);
      cmd = takeover_command_;
      s.EnterMode("takeover");
    }
    const bool lost_hold = (s.phase == Phase::kRecover && s.recovery_holding) || s.phase == Phase::kHover;
    if (lost_hold && o.hold_damping > 0 && s.dr && !s.use_odometry && !s.silent && !takeover_ &&
        !paused_)
      cmd = s.DampGusts(cmd, now, now - now0);
    else
      s.damping = false;
    if (!lost_hold && (s.phase == Phase::kFly || s.phase == Phase::kRecover) &&
        o.flight_damping > 0 && s.dr && !s.use_odometry && !s.silent && !takeover_ && !paused_)
      cmd = s.DampFlightGusts(cmd, now);
    if (s.phase != Phase::kLand && s.phase != Phase::kDone && s.phase != Phase::kTakeoff) {
      if (s.silent) cmd = VelocityCommand();
      link.SendVelocity(cmd);
      if (s.dr)
        s.last_command_world = Eigen::AngleAxisd(s.dr->yaw(), Eigen::Vector3d::UnitZ()) * cmd.velocity;
    } else {
      s.last_command_world.setZero();
    }
    if (o.scale_estimation) {
      // The scale estimate's instrument: the reference's feed-forward
      // velocity while the loop flies one (FlightOptions::scale_estimation).
      Eigen::Vector3d v_ff = Eigen::Vector3d::Zero();
      double w_ff = 0.0;
      if (s.has_ref && s.phase == Phase::kFly && !s.silent && !paused_ && !takeover_)
        s.ref.At(now, &v_ff, &w_ff);
      s.scale_estimator.AddInstrument(now, v_ff);
    }

    // Mode time.
    s.report.mode_time_s[last_mode_for_time] += now - last_tick_time;
    last_tick_time = now;
    last_mode_for_time = s.mode;

    TickRecord t;
    t.time = now;
    t.phase = PhaseName(s.phase);
    t.mode = s.mode;
    t.has_truth = st.has_truth;
    t.true_position = st.true_position;
    t.true_yaw = st.true_yaw;
    t.has_estimate = s.has_estimate;
    if (s.has_estimate) {
      const BodyPose e = s.DrPose();
      t.est_position = e.position;
      t.est_yaw = e.yaw;
    }
    if (s.has_ref) {
      t.target_position = s.ref.to.position;
      t.target_yaw = s.ref.to.yaw;
    }
    t.command = cmd;
    t.quality = s.quality;
    t.likelihood = s.likelihood;
    t.collision = s.collision;
    t.tracking = slam::TrackingStateName(s.tracking);
    t.found = s.found;
    t.attempted = s.attempted;
    t.link = !st.connected ? "down" : (s.silent ? "silent" : "up");
    t.goal_index = static_cast<int>(s.goal_index);
    if (s.snapshot) {
      t.keyframes = s.snapshot->keyframes().size();
      t.points = s.snapshot->points().size();
    }
    t.collisions = st.collisions;
    t.fix_sigma = s.tick_fix_sigma;
    s.tick_fix_sigma = std::numeric_limits<double>::quiet_NaN();
    ticks_.push_back(t);
    if (on_tick) on_tick(t);
    if (bar) bar->Advance();
    if (o.realtime && link.Simulated()) {
      const auto target = wall_tick + std::chrono::duration<double>(o.tick_s);
      std::this_thread::sleep_until(target);
    }
    if (now > o.max_duration_s + 120.0) {
      s.Event("error", "could not land within 120 s after the end");
      break;
    }
  }
  if (bar) bar->Finish();

  // Report.
  FlightReport& r = s.report;
  r.duration_s = link.Now();
  if (!s.use_odometry) r.accel_bias_estimate = s.fix_filter.accel_bias();
  if (o.scale_estimation) {
    if (const auto e = s.scale_estimator.Estimate()) {
      r.scale_lambda = e->lambda;
      r.scale_sigma = e->sigma;
    }
    r.scale_windows = s.scale_estimator.windows();
  }
  r.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  if (r.end_reason.empty()) r.end_reason = "ended";
  r.collisions = s.collisions_before_landing.value_or(link.State().collisions);
  r.localizer_stats = s.localizer->Stats();
  Map final_map = s.localizer->initialised() ? s.localizer->MapSnapshot() : Map();
  r.map_keyframes = final_map.keyframes().size();
  r.map_points = final_map.points().size();
  r.view_carved_cells = int64_t(s.occupancy.Stats().num_view_carved_cells);
  std::map<keyframe_t, Eigen::Vector3d> true_centres;
  for (const auto& [id, kf] : final_map.keyframes()) {
    if (kf.name.rfind("frame_", 0) != 0) continue;
    const auto it = s.true_centre_of_frame.find(std::stoll(kf.name.substr(6)));
    if (it != s.true_centre_of_frame.end()) true_centres[id] = it->second;
  }
  if (s.world) {
    if (const auto w = MapWallDistances(final_map, true_centres, *s.world)) {
      r.map_wall_rms_m = w->rms;
      r.map_wall_median_m = w->median;
      r.map_wall_far_share = w->far_share;
    }
    r.map_wall_rms_unaligned_m = MapWallRms(final_map, true_centres, *s.world, false);
    r.goal_view_landmarks = GoalViewLandmarks(*s.world, link.camera(), o.camera_offset, s.goals);
  }
  double se = 0.0, emax = 0.0;
  int n = 0;
  for (const auto& t : ticks_) {
    if (!t.has_truth || !t.has_estimate) continue;
    const double e = (t.true_position - t.est_position).norm();
    se += e * e;
    emax = std::max(emax, e);
    ++n;
  }
  if (n > 0) {
    r.position_rmse_m = std::sqrt(se / n);
    r.position_max_error_m = emax;
  }

  if (!o.output_dir.empty()) {
    const fs::path dir(o.output_dir);
    WriteTicksCsv((dir / "ticks.csv").string(), ticks_);
    {
      std::ostringstream p;
      p << "time,trigger,mode,status,target_x,target_y,target_z,target_yaw,quality,likelihood,"
           "collision,goal_distance,current_quality,current_collision,ms,reason\n";
      // Free text (the trigger, the reason) without the separator.
      auto field = [](std::string text) {
        std::replace(text.begin(), text.end(), ',', ';');
        std::replace(text.begin(), text.end(), '\n', ' ');
        return text;
      };
      for (const auto& q : plans_) {
        const std::string reason = field(q.reason);
        p << Fixed(q.time, 3) << "," << field(q.trigger) << "," << q.mode << "," << q.status << ","
          << Fixed(q.target_position.x()) << "," << Fixed(q.target_position.y()) << ","
          << Fixed(q.target_position.z()) << "," << Fixed(q.target_yaw) << "," << Fixed(q.quality)
          << "," << Fixed(q.likelihood) << "," << Fixed(q.collision) << ","
          << Fixed(q.goal_distance) << "," << Fixed(q.current_quality) << ","
          << Fixed(q.current_collision) << "," << Fixed(q.ms, 2) << "," << reason << "\n";
      }
      WriteFileAtomically((dir / "plans.csv").string(), p.str());
    }
    if (!final_map.keyframes().empty()) {
      WriteNativeMap(final_map, (dir / "map.amap").string());
      s.occupancy.WriteBinary((dir / "octomap.bt").string());
      std::ostringstream pts;
      pts << "id,x,y,z,track_length\n";
      for (const auto& [id, p] : final_map.points())
        pts << id << "," << Fixed(p.xyz.x()) << "," << Fixed(p.xyz.y()) << "," << Fixed(p.xyz.z())
            << "," << p.track.size() << "\n";
      WriteFileAtomically((dir / "map_points.csv").string(), pts.str());
      std::ostringstream kfs;
      kfs << "id,x,y,z,true_x,true_y,true_z\n";
      for (const auto& [id, kf] : final_map.keyframes()) {
        const Eigen::Vector3d c = kf.Centre();
        kfs << id << "," << Fixed(c.x()) << "," << Fixed(c.y()) << "," << Fixed(c.z()) << ",";
        const auto it = true_centres.find(id);
        if (it != true_centres.end())
          kfs << Fixed(it->second.x()) << "," << Fixed(it->second.y()) << "," << Fixed(it->second.z());
        else
          kfs << ",,";
        kfs << "\n";
      }
      WriteFileAtomically((dir / "keyframes.csv").string(), kfs.str());
    }
    {
      nlohmann::json g = nlohmann::json::array();
      for (const auto& goal : goals)
        g.push_back({{"id", goal.id},
                     {"position", {goal.position.x(), goal.position.y(), goal.position.z()}},
                     {"yaw", goal.yaw}});
      nlohmann::json w;
      w["goals"] = g;
      nlohmann::json surf = nlohmann::json::array();
      if (s.world) {
        w["name"] = s.world->name;
        for (const auto& sf : s.world->surfaces) {
          const Eigen::Vector3d a = sf.origin, b = sf.origin + sf.u_axis * sf.size_u,
                                c = sf.origin + sf.u_axis * sf.size_u + sf.v_axis * sf.size_v,
                                d = sf.origin + sf.v_axis * sf.size_v;
          nlohmann::json corners = nlohmann::json::array();
          for (const auto& x : {a, b, c, d}) corners.push_back({x.x(), x.y(), x.z()});
          surf.push_back({{"name", sf.name}, {"corners", corners}});
        }
      }
      w["surfaces"] = surf;
      WriteFileAtomically((dir / "scene.json").string(), w.dump(1) + "\n");
    }
    WriteFileAtomically((dir / "report.json").string(), FlightReportJson(r));
  }
  return r;
}

}  // namespace amloc::online
