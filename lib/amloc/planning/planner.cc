#include "amloc/planning/planner.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <limits>
#include <memory>
#include <numeric>
#include <set>
#include <sstream>

#include <nlopt.h>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/timer.h"

namespace amloc {

namespace {

// Slack for the float log-odds of OctoMap in "C <= c_max" (see header).
constexpr double kSafetySlack = 1e-6;

std::string Fmt(double v) {
  std::ostringstream s;
  s << std::setprecision(4) << v;
  return s.str();
}

}  // namespace

std::string PlanModeName(PlanMode mode) {
  switch (mode) {
    case PlanMode::kAuto: return "auto";
    case PlanMode::kGoalStriving: return "goal";
    case PlanMode::kExploration: return "explore";
    case PlanMode::kImprovement: return "improve";
    case PlanMode::kAvoidance: return "avoid";
  }
  return "?";
}

std::optional<PlanMode> PlanModeFromName(const std::string& name) {
  for (PlanMode m : {PlanMode::kAuto, PlanMode::kGoalStriving, PlanMode::kExploration,
                     PlanMode::kImprovement, PlanMode::kAvoidance}) {
    if (PlanModeName(m) == name) return m;
  }
  return std::nullopt;
}

std::string RefineAlgorithmName(RefineAlgorithm a) {
  switch (a) {
    case RefineAlgorithm::kNone: return "none";
    case RefineAlgorithm::kCobyla: return "cobyla";
    case RefineAlgorithm::kBobyqa: return "bobyqa";
    case RefineAlgorithm::kNelderMead: return "neldermead";
    case RefineAlgorithm::kSbplx: return "sbplx";
  }
  return "?";
}

std::optional<RefineAlgorithm> RefineAlgorithmFromName(const std::string& name) {
  for (RefineAlgorithm a : {RefineAlgorithm::kNone, RefineAlgorithm::kCobyla,
                            RefineAlgorithm::kBobyqa, RefineAlgorithm::kNelderMead,
                            RefineAlgorithm::kSbplx}) {
    if (RefineAlgorithmName(a) == name) return a;
  }
  return std::nullopt;
}

std::string PlanStatusName(PlanStatus status) {
  switch (status) {
    case PlanStatus::kOk: return "ok";
    case PlanStatus::kGoalReached: return "goal_reached";
    case PlanStatus::kNoSafePose: return "no_safe_pose";
  }
  return "?";
}

std::string PlannerOptions::Check() const {
  std::ostringstream s;
  s << grid.Check();
  auto prob = [&s](double v, const char* name) {
    if (!(v >= 0.0 && v <= 1.0)) s << name << " must be in [0, 1]; ";
  };
  prob(min_quality, "min_quality");
  prob(max_collision, "max_collision");
  prob(avoidance_collision, "avoidance_collision");
  prob(improvement_quality, "improvement_quality");
  if (!(goal_tolerance >= 0.0)) s << "goal_tolerance must be >= 0; ";
  if (!(min_progress >= 0.0)) s << "min_progress must be >= 0; ";
  if (!(quality_sample_spacing > 0.0)) s << "quality_sample_spacing must be > 0; ";
  if (!(quality_sample_yaw > 0.0)) s << "quality_sample_yaw must be > 0; ";
  if (max_trajectory_checks < 1) s << "max_trajectory_checks must be >= 1; ";
  if (!(exploration_path_spacing > 0.0)) s << "exploration_path_spacing must be > 0; ";
  if (!(exploration_keyframe_distance >= 0.0)) s << "exploration_keyframe_distance must be >= 0; ";
  if (!(exploration_keyframe_angle >= 0.0)) s << "exploration_keyframe_angle must be >= 0; ";
  if (criterion_threshold && !std::isfinite(*criterion_threshold)) {
    s << "criterion_threshold must be finite; ";
  }
  if (quality_max_with_paper && quality_source == QualitySource::kPaper) {
    s << "quality_max_with_paper needs a criterion quality source (not paper); ";
  }
  if (criterion_threshold && quality_source == QualitySource::kPaper) {
    s << "criterion_threshold needs a criterion quality source (not paper); ";
  }
  if (!(exploration_reach == 0.0 || exploration_reach > 1.0)) {
    s << "exploration_reach must be 0 (off) or > 1; ";
  }
  if (refine_max_evaluations < 1) s << "refine_max_evaluations must be >= 1; ";
  if (!(refine_xtol > 0.0)) s << "refine_xtol must be > 0; ";
  if (!(refine_penalty > 0.0)) s << "refine_penalty must be > 0; ";
  if (!std::isfinite(collision_radius)) s << "collision_radius must be finite; ";
  if (top_k < 0) s << "top_k must be >= 0; ";
  if (!collision_centre_in_cam.allFinite()) s << "collision_centre_in_cam must be finite; ";
  for (const Rigid3d& v : exploration_visited) {
    if (!v.translation.allFinite() || !v.rotation.coeffs().allFinite()) {
      s << "exploration_visited poses must be finite; ";
      break;
    }
  }
  for (const Rigid3d& v : loss_poses) {
    if (!v.translation.allFinite() || !v.rotation.coeffs().allFinite()) {
      s << "loss_poses must be finite; ";
      break;
    }
  }
  if (!(loss_memory_radius >= 0.0)) s << "loss_memory_radius must be >= 0; ";
  if (!(loss_memory_yaw >= 0.0)) s << "loss_memory_yaw must be >= 0; ";
  if (!(goal_space_distance >= 0.0)) s << "goal_space_distance must be >= 0; ";
  if (!(goal_space_view_depth > 0.0)) s << "goal_space_view_depth must be > 0; ";
  return s.str();
}

// Everything one planning cycle computes.
struct Planner::Cycle {
  VehicleState s0;
  Rigid3d current;
  Eigen::Vector3d goal_world;
  Rigid3d goal;
  VehicleState goal_state;
  std::unique_ptr<CollisionField> field;
  // Grid.
  bool grid_scored = false;
  std::vector<VehicleState> grid;
  std::vector<double> collision, quality, distance;
  // Exploration mask.
  std::vector<uint8_t> mask;
  PlanResult result;

  double GoalDistance(const Eigen::Vector3d& centre_world) const {
    return (centre_world - goal_world).norm();
  }
};

CriterionCalibration PlannerCriterionCalibration(const PlannerOptions& options) {
  CriterionCalibration calibration = DefaultCriterionCalibration(options.quality_source);
  calibration.reference_quality = options.min_quality;
  if (options.criterion_threshold) calibration.threshold = *options.criterion_threshold;
  return calibration;
}

Planner::Planner(const Map& map, const PlanningEvaluator& evaluator,
                 const OccupancyMap& occupancy, const PlannerOptions& options)
    : options_(options),
      gravity_(map.metadata().up),
      evaluator_(&evaluator),
      occupancy_(&occupancy) {
  const std::string problems = options.Check();
  if (!problems.empty()) throw InputError("planner options", "", "", problems);
  if (map.keyframes().empty()) {
    throw InputError("map", "", "keyframes", "the map has no keyframes: nothing to plan on");
  }
  for (const auto& [id, kf] : map.keyframes()) {
    keyframes_.emplace_back(id, kf.cam_from_world.Inverse());
  }
  if (!map.cameras().empty()) camera_ = map.cameras().begin()->second;
  for (const Rigid3d& v : options.exploration_visited) visited_.push_back(StateOf(gravity_, v));
  for (const Rigid3d& v : options.loss_poses) losses_.push_back(StateOf(gravity_, v));
  if (options.quality_source != QualitySource::kPaper) {
    CriterionQualityOptions q;
    q.source = options.quality_source;
    q.calibration = PlannerCriterionCalibration(options);
    q.max_with_base = options.quality_max_with_paper;
    owned_evaluator_ = std::make_shared<CriterionQualityEvaluator>(map, evaluator, q);
    evaluator_ = owned_evaluator_.get();
  }
}

PlanResult Planner::Plan(const Rigid3d& current_world_from_cam,
                         const Rigid3d& goal_world_from_cam, PlanMode mode) const {
  Timer total;
  Cycle c;
  c.current = current_world_from_cam;
  c.s0 = StateOf(gravity_, current_world_from_cam);
  c.goal_world = goal_world_from_cam.translation;
  c.goal = goal_world_from_cam;
  c.goal_state = StateOf(gravity_, goal_world_from_cam);
  PlanResult& r = c.result;

  if (occupancy_->IsOccupied(current_world_from_cam.translation)) {
    throw InputError("--pose", "", "position",
                     "the current pose lies in occupied space (cell occupancy " +
                         Fmt(occupancy_->Occupancy(current_world_from_cam.translation)) + ")");
  }
  if (occupancy_->IsOccupied(c.goal_world)) {
    throw InputError("--goal", "", "position",
                     "the goal lies inside an obstacle (cell occupancy " +
                         Fmt(occupancy_->Occupancy(c.goal_world)) + ")");
  }

  // Collision field over the grid's box (world AABB of the gravity box).
  {
    Timer t;
    const double range = options_.grid.range_xyz;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
    Eigen::Vector3d hi = -lo;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d offset((corner & 1) ? range : -range, (corner & 2) ? range : -range,
                                   (corner & 4) ? range : -range);
      const Eigen::Vector3d w = gravity_.ToWorld(c.s0.head<3>() + offset);
      lo = lo.cwiseMin(w);
      hi = hi.cwiseMax(w);
    }
    c.field = std::make_unique<CollisionField>(
        *occupancy_, lo, hi,
        options_.collision_radius > 0 ? std::optional<double>(options_.collision_radius)
                                      : std::nullopt,
        options_.subcells);
    r.current_collision = c.field->CollisionProbability(
        CollisionCentre(current_world_from_cam),
        options_.current_collision_radius > 0
            ? std::optional<double>(options_.current_collision_radius)
            : std::nullopt);
    r.timings.collision_ms += t.ElapsedMs();
  }
  {
    Timer t;
    r.current_quality = evaluator_->Quality(current_world_from_cam.Inverse());
    r.timings.quality_ms += t.ElapsedMs();
  }
  r.current_goal_distance = c.GoalDistance(current_world_from_cam.translation);

  auto finish = [&]() -> PlanResult {
    if (r.status == PlanStatus::kOk && r.likelihood == 0.0 && r.mode != PlanMode::kExploration) {
      Timer t;
      r.likelihood = evaluator_->Likelihood(r.world_from_cam.Inverse(), nullptr);
      r.timings.likelihood_ms += t.ElapsedMs();
    }
    r.timings.total_ms = total.ElapsedMs();
    return std::move(c.result);
  };

  const bool reached = r.current_goal_distance <= options_.goal_tolerance;
  if (reached && (mode == PlanMode::kAuto || mode == PlanMode::kGoalStriving)) {
    r.status = PlanStatus::kGoalReached;
    r.mode = PlanMode::kGoalStriving;
    r.reason = "the goal is reached (distance " + Fmt(r.current_goal_distance) + " m <= " +
               Fmt(options_.goal_tolerance) + " m)";
    r.world_from_cam = current_world_from_cam;
    r.state = c.s0;
    r.quality = r.current_quality;
    r.collision = r.current_collision;
    r.goal_distance = r.current_goal_distance;
    return finish();
  }

  switch (mode) {
    case PlanMode::kAvoidance: Avoidance(c); return finish();
    case PlanMode::kImprovement: Improvement(c); return finish();
    case PlanMode::kGoalStriving: GoalStriving(c); return finish();
    case PlanMode::kExploration: Exploration(c); return finish();
    case PlanMode::kAuto: break;
  }
  // Fig. 6 hierarchy.
  if (r.current_collision > options_.max_collision + kSafetySlack) {
    Avoidance(c);
    r.reason = "current collision probability " + Fmt(r.current_collision) + " > " +
               Fmt(options_.max_collision) + "; " + r.reason;
    return finish();
  }
  if (r.current_quality < options_.min_quality) {
    Improvement(c);
    r.reason = "current localization quality " + Fmt(r.current_quality) + " < " +
               Fmt(options_.min_quality) + "; " + r.reason;
    return finish();
  }
  if (GoalStriving(c)) return finish();
  const std::string why = r.reason;
  std::vector<PlanCandidate> rejected = std::move(r.rejected);
  r.rejected.clear();
  r.top.clear();
  Exploration(c);
  r.reason = why + "; " + r.reason;
  if (options_.record_rejections) {
    rejected.insert(rejected.end(), r.rejected.begin(), r.rejected.end());
    r.rejected = std::move(rejected);
  }
  return finish();
}

Eigen::Vector3d Planner::CollisionCentre(const Rigid3d& world_from_cam) const {
  return world_from_cam * options_.collision_centre_in_cam;
}

Eigen::Vector3d Planner::CollisionCentre(const VehicleState& s) const {
  if (options_.collision_centre_in_cam.isZero()) return gravity_.ToWorld(s.head<3>());
  return PoseOf(gravity_, s) * options_.collision_centre_in_cam;
}

void Planner::ScoreGrid(Cycle& c) const {
  if (c.grid_scored) return;
  c.grid_scored = true;
  PlanResult& r = c.result;
  c.grid = CandidateGrid(c.s0, options_.grid);
  const size_t n = c.grid.size();
  const size_t num_yaws = size_t(options_.grid.NumYaws());
  c.collision.assign(n, 1.0);
  c.quality.assign(n, -1.0);  // -1: not evaluated (EnsureQuality)
  c.distance.assign(n, 0.0);
  {
    Timer t;
    // Collision depends on the position only (a ball at the camera centre):
    // once per position; with collision_centre_in_cam off the centre, per yaw.
    const bool per_yaw = !options_.collision_centre_in_cam.isZero();
    for (size_t i = 0; i < n; i += num_yaws) {
      const Eigen::Vector3d w = gravity_.ToWorld(c.grid[i].head<3>());
      const double p = per_yaw ? 0.0 : c.field->CollisionProbability(w);
      const double d = c.GoalDistance(w);
      for (size_t k = i; k < i + num_yaws; ++k) {
        c.collision[k] = per_yaw ? c.field->CollisionProbability(CollisionCentre(c.grid[k])) : p;
        c.distance[k] = d;
      }
    }
    r.timings.collision_ms += t.ElapsedMs();
  }
  r.candidates_evaluated += n;
}

void Planner::EnsureQuality(Cycle& c, const std::vector<size_t>& indices) const {
  std::vector<size_t> todo;
  std::vector<Rigid3d> cams;
  for (size_t i : indices) {
    if (c.quality[i] >= 0.0) continue;
    todo.push_back(i);
    cams.push_back(PoseOf(gravity_, c.grid[i]).Inverse());
  }
  if (todo.empty()) return;
  Timer t;
  const std::vector<double> q = evaluator_->QualityMany(cams, options_.num_threads);
  for (size_t k = 0; k < todo.size(); ++k) c.quality[todo[k]] = q[k];
  c.result.quality_evaluations += todo.size();
  c.result.timings.quality_ms += t.ElapsedMs();
}

std::string Planner::CheckTrajectory(Cycle& c, const VehicleState& to) const {
  if (!options_.check_trajectory) return "";
  Timer t;
  PlanResult& r = c.result;
  ++r.trajectories_checked;
  std::string failure;
  // Collision, spacing <= resolution / 2 (positions only).
  const double res = occupancy_->options().resolution;
  const auto coll = SampleTrajectory(c.s0, to, 0.5 * res, 2 * M_PI);
  for (size_t i = 1; i < coll.size() && failure.empty(); ++i) {
    const double p = c.field->CollisionProbability(CollisionCentre(coll[i]), std::nullopt,
                                                    !options_.trajectory_cell_test);
    if (p > options_.max_collision + kSafetySlack) {
      failure = "trajectory collision " + Fmt(p) + " > " + Fmt(options_.max_collision) +
                " at t = " + Fmt(double(i) / (coll.size() - 1));
    }
  }
  if (failure.empty()) {
    const auto qs = SampleTrajectory(c.s0, to, options_.quality_sample_spacing,
                                     options_.quality_sample_yaw);
    std::vector<Rigid3d> cams;
    for (size_t i = 1; i + 1 < qs.size(); ++i) cams.push_back(PoseOf(gravity_, qs[i]).Inverse());
    const std::vector<double> q = evaluator_->QualityMany(cams, options_.num_threads);
    for (size_t i = 0; i < q.size(); ++i) {
      if (q[i] < options_.min_quality) {
        failure = "trajectory quality " + Fmt(q[i]) + " < " + Fmt(options_.min_quality) +
                  " at t = " + Fmt(double(i + 1) / (qs.size() - 1));
        break;
      }
    }
  }
  r.timings.trajectory_ms += t.ElapsedMs();
  return failure;
}

namespace {

PlanCandidate GridCandidate(const GravityFrame& g, const std::vector<VehicleState>& grid,
                            const std::vector<double>& collision,
                            const std::vector<double>& quality,
                            const std::vector<double>& distance, size_t i) {
  PlanCandidate p;
  p.state = grid[i];
  p.world_from_cam = PoseOf(g, grid[i]);
  p.collision = collision[i];
  p.quality = quality[i];
  p.goal_distance = distance[i];
  return p;
}

void Adopt(PlanResult& r, const PlanCandidate& p, PlanMode mode) {
  r.status = PlanStatus::kOk;
  r.mode = mode;
  r.world_from_cam = p.world_from_cam;
  r.state = p.state;
  r.quality = p.quality;
  r.collision = p.collision;
  r.goal_distance = p.goal_distance;
  r.likelihood = std::max(0.0, p.likelihood);
}

}  // namespace

bool Planner::GoalStriving(Cycle& c) const {
  ScoreGrid(c);
  PlanResult& r = c.result;
  r.mode = PlanMode::kGoalStriving;
  const double c_max = options_.max_collision + kSafetySlack;
  const double d_needed = r.current_goal_distance - options_.min_progress;
  auto reject = [&](size_t i, std::string why) {
    if (!options_.record_rejections) return;
    auto p = GridCandidate(gravity_, c.grid, c.collision, c.quality, c.distance, i);
    p.rejection = std::move(why);
    r.rejected.push_back(std::move(p));
  };
  // Safe and closer: ranked by distance; quality is evaluated lazily, group
  // by group of equal distance (the tie-break), so only the candidates the
  // walk reaches are scored. The order equals sorting all feasible
  // candidates by (distance asc, quality desc, grid index asc).
  std::vector<size_t> closer;
  for (size_t i = 0; i < c.grid.size(); ++i) {
    if (c.collision[i] > c_max) {
      reject(i, "collision " + Fmt(c.collision[i]) + " > " + Fmt(options_.max_collision));
    } else if (!(c.distance[i] < d_needed)) {
      reject(i, "no progress: goal distance " + Fmt(c.distance[i]) + " m >= " +
                    Fmt(r.current_goal_distance) + " m - " + Fmt(options_.min_progress));
    } else if (NearLoss(c.grid[i])) {
      reject(i, "near a pose where tracking was lost (loss memory)");
    } else {
      closer.push_back(i);
    }
  }
  std::stable_sort(closer.begin(), closer.end(),
                   [&](size_t a, size_t b) { return c.distance[a] < c.distance[b]; });
  if (options_.record_rejections) EnsureQuality(c, closer);  // complete explanations
  std::optional<size_t> chosen;
  size_t checks = 0, feasible = 0;
  for (size_t g0 = 0; g0 < closer.size();) {
    if (chosen && r.top.size() >= size_t(options_.top_k) && !options_.record_rejections) break;
    size_t g1 = g0 + 1;
    while (g1 < closer.size() && c.distance[closer[g1]] == c.distance[closer[g0]]) ++g1;
    std::vector<size_t> group(closer.begin() + g0, closer.begin() + g1);
    g0 = g1;
    EnsureQuality(c, group);
    // Within a group of equal distance (the same position, other yaws): the
    // yaw closest to the goal's first if goal_yaw_tiebreak, then higher Q.
    auto yaw_error = [&](size_t i) { return std::abs(WrapAngle(c.grid[i][3] - c.goal_state[3])); };
    std::stable_sort(group.begin(), group.end(), [&](size_t a, size_t b) {
      if (options_.goal_yaw_tiebreak) {
        const double ea = yaw_error(a), eb = yaw_error(b);
        if (std::abs(ea - eb) > 1e-9) return ea < eb;
      }
      return c.quality[a] > c.quality[b];
    });
    for (size_t i : group) {
      if (c.quality[i] < options_.min_quality) {
        reject(i, "quality " + Fmt(c.quality[i]) + " < " + Fmt(options_.min_quality));
        continue;
      }
      ++feasible;
      std::string why;
      if (!chosen) {
        if (checks >= size_t(options_.max_trajectory_checks)) {
          why = "not checked: max_trajectory_checks reached";
        } else {
          ++checks;
          why = CheckTrajectory(c, c.grid[i]);
          if (why.empty()) chosen = i;
        }
      } else {
        why = "ranked below the chosen candidate";
      }
      auto p = GridCandidate(gravity_, c.grid, c.collision, c.quality, c.distance, i);
      if (!(chosen && *chosen == i)) p.rejection = why;
      if (r.top.size() < size_t(options_.top_k)) r.top.push_back(p);
      if (!p.rejection.empty() && options_.record_rejections) r.rejected.push_back(p);
    }
  }
  if (!chosen) {
    r.status = PlanStatus::kNoSafePose;
    r.reason = feasible == 0 ? "goal striving: no safe candidate reduces the goal distance"
                             : "goal striving: every safe candidate's trajectory failed";
    return false;
  }
  auto p = GridCandidate(gravity_, c.grid, c.collision, c.quality, c.distance, *chosen);
  Adopt(r, p, PlanMode::kGoalStriving);
  r.reason = "goal striving: goal distance " + Fmt(r.current_goal_distance) + " -> " +
             Fmt(p.goal_distance) + " m";
  Refine(c, /*exploration=*/false);
  for (auto& t : r.top) {
    Timer tl;
    t.likelihood = evaluator_->Likelihood(t.world_from_cam.Inverse(), nullptr);
    r.timings.likelihood_ms += tl.ElapsedMs();
  }
  return true;
}

bool Planner::MovesFrom(const VehicleState& s0, const VehicleState& s) const {
  const auto& g = options_.grid;
  return (s.head<3>() - s0.head<3>()).norm() >= 0.5 * g.step_xyz ||
         std::abs(WrapAngle(s[3] - s0[3])) >= 0.5 * g.step_yaw;
}

bool Planner::AlreadyExplored(const VehicleState& s) const {
  for (const VehicleState& v : visited_) {
    if (!MovesFrom(v, s)) return true;
  }
  return false;
}

bool Planner::NearLoss(const VehicleState& s) const {
  for (const VehicleState& v : losses_) {
    if ((s.head<3>() - v.head<3>()).norm() < options_.loss_memory_radius &&
        std::abs(WrapAngle(s[3] - v[3])) < options_.loss_memory_yaw)
      return true;
  }
  return false;
}

bool Planner::GivesNewKeyframe(const Rigid3d& world_from_cam) const {
  if (!(options_.exploration_keyframe_distance > 0.0)) return true;
  const Eigen::Vector3d axis = world_from_cam.rotation * Eigen::Vector3d::UnitZ();
  double nearest = std::numeric_limits<double>::infinity();
  double smallest_angle = std::numeric_limits<double>::infinity();
  for (const auto& [id, kf] : keyframes_) {
    nearest = std::min(nearest, (kf.translation - world_from_cam.translation).norm());
    const Eigen::Vector3d a = kf.rotation * Eigen::Vector3d::UnitZ();
    smallest_angle = std::min(smallest_angle, std::acos(std::clamp(a.dot(axis), -1.0, 1.0)));
  }
  return nearest > options_.exploration_keyframe_distance ||
         smallest_angle > options_.exploration_keyframe_angle;
}

std::optional<PlanCandidate> Planner::WideExploration(Cycle& c, std::string* why) const {
  PlanResult& r = c.result;
  size_t outside = 0, unsafe = 0, known = 0, low = 0, failed = 0;
  auto none = [&]() -> std::optional<PlanCandidate> {
    *why = "reach (grid x" + Fmt(options_.exploration_reach) + "): none of " +
           std::to_string(outside) + " candidates (" + std::to_string(unsafe) +
           " unsafe or visited, " + std::to_string(known) + " without a new keyframe, " +
           std::to_string(low) + " below q_min, " + std::to_string(failed) +
           " trajectories failed)";
    return std::nullopt;
  };
  CandidateGridOptions g = options_.grid;
  g.step_xyz *= options_.exploration_reach;
  g.range_xyz *= options_.exploration_reach;
  const std::vector<VehicleState> all = CandidateGrid(c.s0, g);
  const double c_max = options_.max_collision + kSafetySlack;
  const double inner = options_.grid.range_xyz + 1e-9;
  std::vector<VehicleState> grid;
  std::vector<double> collision, distance;
  std::vector<Rigid3d> cams;
  {
    Timer t;
    for (const VehicleState& s : all) {
      // The grid's own range was searched already.
      if ((s.head<3>() - c.s0.head<3>()).cwiseAbs().maxCoeff() <= inner) continue;
      ++outside;
      const double p = c.field->CollisionProbability(CollisionCentre(s));
      if (p > c_max || AlreadyExplored(s) || NearLoss(s)) {
        ++unsafe;
        continue;
      }
      const Rigid3d world_from_cam = PoseOf(gravity_, s);
      if (!GivesNewKeyframe(world_from_cam)) {
        ++known;
        continue;
      }
      grid.push_back(s);
      collision.push_back(p);
      distance.push_back(c.GoalDistance(gravity_.ToWorld(s.head<3>())));
      cams.push_back(world_from_cam.Inverse());
    }
    r.candidates_evaluated += outside;
    r.timings.collision_ms += t.ElapsedMs();
  }
  if (grid.empty()) return none();
  std::vector<double> likelihood;
  {
    Timer t;
    likelihood = evaluator_->LikelihoodMany(cams, &c.mask, options_.num_threads);
    r.timings.likelihood_ms += t.ElapsedMs();
  }
  std::vector<size_t> order(grid.size());
  std::iota(order.begin(), order.end(), size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (likelihood[a] != likelihood[b]) return likelihood[a] > likelihood[b];
    return distance[a] < distance[b];
  });
  std::vector<double> quality(grid.size(), -1.0);
  constexpr size_t kChunk = 32;
  size_t checks = 0;
  for (size_t k0 = 0; k0 < order.size(); k0 += kChunk) {
    const size_t k1 = std::min(order.size(), k0 + kChunk);
    {
      Timer t;
      std::vector<Rigid3d> chunk;
      for (size_t k = k0; k < k1; ++k) chunk.push_back(cams[order[k]]);
      const std::vector<double> q = evaluator_->QualityMany(chunk, options_.num_threads);
      for (size_t k = k0; k < k1; ++k) quality[order[k]] = q[k - k0];
      r.quality_evaluations += chunk.size();
      r.timings.quality_ms += t.ElapsedMs();
    }
    for (size_t k = k0; k < k1; ++k) {
      const size_t i = order[k];
      if (quality[i] < options_.min_quality) {
        ++low;
        continue;
      }
      if (checks >= size_t(options_.max_trajectory_checks)) return none();
      ++checks;
      if (!CheckTrajectory(c, grid[i]).empty()) {
        ++failed;
        continue;
      }
      PlanCandidate p = GridCandidate(gravity_, grid, collision, quality, distance, i);
      p.likelihood = likelihood[i];
      return p;
    }
  }
  return none();
}

bool Planner::Exploration(Cycle& c) const {
  ScoreGrid(c);
  PlanResult& r = c.result;
  r.mode = PlanMode::kExploration;
  const double c_max = options_.max_collision + kSafetySlack;
  // The mask: potential points seen from the low-quality poses of the path.
  {
    Timer t;
    const auto path = SampleTrajectory(c.s0, c.goal_state, options_.exploration_path_spacing,
                                       options_.grid.step_yaw);
    std::vector<Rigid3d> cams;
    for (const auto& s : path) cams.push_back(PoseOf(gravity_, s).Inverse());
    const std::vector<double> q = evaluator_->QualityMany(cams, options_.num_threads);
    r.timings.quality_ms += t.ElapsedMs();
    Timer tl;
    std::vector<size_t> low;
    for (size_t i = 0; i < q.size(); ++i) {
      if (q[i] < options_.min_quality) low.push_back(i);
    }
    if (low.empty()) {
      low.resize(q.size());
      std::iota(low.begin(), low.end(), 0);
    }
    c.mask.assign(evaluator_->NumPotentialPoints(), 0);
    for (size_t i : low) {
      for (uint32_t j : evaluator_->VisiblePotentialPoints(cams[i])) c.mask[j] = 1;
    }
    r.mask_size = size_t(std::count(c.mask.begin(), c.mask.end(), uint8_t(1)));
    r.timings.likelihood_ms += tl.ElapsedMs();
  }
  // Goal-space exploration (PlannerOptions::goal_space_exploration): the
  // unknown cells U of the goal's ball and the potential points behind them.
  std::vector<Eigen::Vector3d> unknown;
  std::vector<uint8_t> goal_mask;
  if (options_.goal_space_exploration &&
      r.current_goal_distance <= options_.goal_space_distance) {
    Timer t;
    unknown = GoalSpaceUnknownCells(c);
    r.goal_space_cells = unknown.size();
    if (!unknown.empty()) {
      goal_mask = GoalSpaceMask(unknown);
      r.goal_space_points = size_t(std::count(goal_mask.begin(), goal_mask.end(), uint8_t(1)));
    }
    r.timings.likelihood_ms += t.ElapsedMs();
  }
  const bool goal_space = !unknown.empty();
  // Collision-safe candidates ranked by where the SLAM takes a new keyframe
  // (exploration_keyframe_distance: those first), then (goal space) the
  // likelihood over the potential points behind U and the cells of U in
  // view, then masked likelihood, then distance, then grid order; quality is
  // evaluated lazily in rank order, in chunks.
  std::vector<size_t> safe;
  std::vector<double> likelihood(c.grid.size(), -1.0);
  std::vector<double> goal_likelihood(c.grid.size(), 0.0);
  std::vector<int> in_view(c.grid.size(), 0);
  std::vector<uint8_t> novel(c.grid.size(), 1);
  {
    std::vector<Rigid3d> cams;
    // Records why candidate i is no destination (record_rejections).
    auto reject = [&](size_t i, std::string why) {
      if (!options_.record_rejections) return;
      auto p = GridCandidate(gravity_, c.grid, c.collision, c.quality, c.distance, i);
      p.rejection = std::move(why);
      r.rejected.push_back(std::move(p));
    };
    for (size_t i = 0; i < c.grid.size(); ++i) {
      if (options_.exploration_must_move && !MovesFrom(c.s0, c.grid[i])) {
        reject(i, "the current state (exploration must move)");
        continue;
      }
      if (AlreadyExplored(c.grid[i])) {
        reject(i, "an exploration destination already reached (exploration memory)");
        continue;
      }
      if (NearLoss(c.grid[i])) {
        reject(i, "near a pose where tracking was lost (loss memory)");
        continue;
      }
      if (c.collision[i] > c_max) {
        if (options_.record_rejections)  // (no formatting otherwise: thousands per cycle)
          reject(i, "collision " + Fmt(c.collision[i]) + " > " + Fmt(options_.max_collision));
        continue;
      }
      const Rigid3d world_from_cam = PoseOf(gravity_, c.grid[i]);
      novel[i] = GivesNewKeyframe(world_from_cam) ? 1 : 0;
      safe.push_back(i);
      cams.push_back(world_from_cam.Inverse());
    }
    Timer t;
    const auto l = evaluator_->LikelihoodMany(cams, &c.mask, options_.num_threads);
    for (size_t k = 0; k < safe.size(); ++k) likelihood[safe[k]] = l[k];
    if (r.goal_space_points > 0) {
      const auto lu = evaluator_->LikelihoodMany(cams, &goal_mask, options_.num_threads);
      for (size_t k = 0; k < safe.size(); ++k) goal_likelihood[safe[k]] = lu[k];
    }
    if (goal_space) {
      for (size_t k = 0; k < safe.size(); ++k) in_view[safe[k]] = CellsInView(cams[k], unknown);
    }
    r.timings.likelihood_ms += t.ElapsedMs();
  }
  std::stable_sort(safe.begin(), safe.end(), [&](size_t a, size_t b) {
    if (novel[a] != novel[b]) return novel[a] > novel[b];
    if (goal_likelihood[a] != goal_likelihood[b]) return goal_likelihood[a] > goal_likelihood[b];
    if (in_view[a] != in_view[b]) return in_view[a] > in_view[b];
    if (likelihood[a] != likelihood[b]) return likelihood[a] > likelihood[b];
    return c.distance[a] < c.distance[b];
  });
  if (options_.record_rejections) EnsureQuality(c, safe);
  constexpr size_t kChunk = 32;
  std::optional<size_t> chosen;
  size_t checks = 0, feasible = 0;
  for (size_t k0 = 0; k0 < safe.size(); k0 += kChunk) {
    if (chosen && r.top.size() >= size_t(options_.top_k) && !options_.record_rejections) break;
    const size_t k1 = std::min(safe.size(), k0 + kChunk);
    EnsureQuality(c, std::vector<size_t>(safe.begin() + k0, safe.begin() + k1));
    for (size_t k = k0; k < k1; ++k) {
      const size_t i = safe[k];
      // The candidates without a new keyframe get their own budget of
      // trajectory checks: failures among the novel ones must not use up the
      // checks the paper's order would spend on them.
      if (k > 0 && novel[safe[k - 1]] && !novel[i]) checks = 0;
      std::string why;
      if (c.quality[i] < options_.min_quality) {
        if (options_.record_rejections) {
          auto p = GridCandidate(gravity_, c.grid, c.collision, c.quality, c.distance, i);
          p.likelihood = likelihood[i];
          p.rejection = "quality " + Fmt(c.quality[i]) + " < " + Fmt(options_.min_quality);
          r.rejected.push_back(std::move(p));
        }
        continue;
      }
      ++feasible;
      if (!chosen) {
        if (checks >= size_t(options_.max_trajectory_checks)) {
          why = "not checked: max_trajectory_checks reached";
        } else {
          ++checks;
          why = CheckTrajectory(c, c.grid[i]);
          if (why.empty()) chosen = i;
        }
      } else {
        why = "ranked below the chosen candidate";
      }
      auto p = GridCandidate(gravity_, c.grid, c.collision, c.quality, c.distance, i);
      p.likelihood = likelihood[i];
      if (!(chosen && *chosen == i)) p.rejection = why;
      if (r.top.size() < size_t(options_.top_k)) r.top.push_back(p);
      if (!p.rejection.empty() && options_.record_rejections) r.rejected.push_back(p);
    }
  }
  // Exploration reach: nothing new in the grid; a wider grid's candidate
  // that gives a new keyframe, if one is feasible.
  std::string reach_why;
  if (options_.exploration_reach > 0.0 && options_.exploration_keyframe_distance > 0.0 &&
      !goal_space && (!chosen || !novel[*chosen])) {
    if (auto w = WideExploration(c, &reach_why)) {
      Adopt(r, *w, PlanMode::kExploration);
      r.wide_exploration = true;
      const double away = (w->state.head<3>() - c.s0.head<3>()).norm();
      r.reason = std::string("exploration: ") +
                 (chosen ? "no feasible grid candidate gives a new keyframe"
                         : (feasible == 0 ? "no grid candidate is safe"
                                          : "every safe grid candidate's trajectory failed")) +
                 "; reach (grid x" + Fmt(options_.exploration_reach) + "): masked likelihood " +
                 Fmt(w->likelihood) + " over " + std::to_string(r.mask_size) +
                 " potential points, " + Fmt(away) + " m away";
      return true;
    }
  }
  if (!chosen) {
    r.status = PlanStatus::kNoSafePose;
    r.reason = feasible == 0 ? "exploration: no candidate is safe (quality and collision)"
                             : "exploration: every safe candidate's trajectory failed";
    if (!reach_why.empty()) r.reason += "; " + reach_why;
    return false;
  }
  auto p = GridCandidate(gravity_, c.grid, c.collision, c.quality, c.distance, *chosen);
  p.likelihood = likelihood[*chosen];
  const bool behind = goal_likelihood[*chosen] > 0.0;
  if (behind) p.likelihood = goal_likelihood[*chosen];
  Adopt(r, p, PlanMode::kExploration);
  if (goal_space) {
    r.reason = "goal-space exploration: " + std::to_string(r.goal_space_cells) +
               " unknown cells in the goal's ball, " + std::to_string(in_view[*chosen]) +
               " of them in view; ";
    r.reason += behind ? "masked likelihood " + Fmt(p.likelihood) + " over the " +
                             std::to_string(r.goal_space_points) + " potential points behind them"
                       : "no potential point behind them (" +
                             std::to_string(r.goal_space_points) +
                             " in the map), masked likelihood " + Fmt(p.likelihood) + " over " +
                             std::to_string(r.mask_size) + " potential points";
  } else {
    r.reason = "exploration: masked likelihood " + Fmt(p.likelihood) + " over " +
               std::to_string(r.mask_size) + " potential points";
  }
  if (!novel[*chosen]) r.reason += " (no new keyframe there: no novel candidate was feasible)";
  if (!reach_why.empty()) r.reason += "; " + reach_why;
  // The refinement maximises the likelihood the candidate was chosen by; a
  // candidate chosen for its view of U is not refined (the count is not a
  // smooth objective).
  if (goal_space && !behind) return true;
  if (behind) c.mask = std::move(goal_mask);
  Refine(c, /*exploration=*/true);
  return true;
}

std::vector<Eigen::Vector3d> Planner::GoalSpaceUnknownCells(const Cycle& c) const {
  const double radius = options_.collision_radius > 0 ? options_.collision_radius
                                                      : occupancy_->options().vehicle_radius;
  const double res = occupancy_->options().resolution;
  const Eigen::Vector3d goal = CollisionCentre(c.goal);
  // The balls to look at: the goal's, or (goal_space_corridor) every ball on
  // the straight line from the current one to it, at half-cell spacing.
  std::vector<Eigen::Vector3d> centres{goal};
  if (options_.goal_space_corridor) {
    const Eigen::Vector3d from = CollisionCentre(c.current);
    const int n = std::max(1, int(std::ceil((goal - from).norm() / (0.5 * res))));
    centres.clear();
    for (int i = 0; i <= n; ++i) centres.push_back(from + (goal - from) * (double(i) / n));
  }
  std::set<std::array<int, 3>> seen;
  std::vector<Eigen::Vector3d> cells;
  for (const Eigen::Vector3d& centre : centres) {
    const Eigen::Vector3i lo = occupancy_->CellIndex(centre.array() - radius).array() - 1;
    const Eigen::Vector3i hi = occupancy_->CellIndex(centre.array() + radius).array() + 1;
    for (int i = lo.x(); i <= hi.x(); ++i) {
      for (int j = lo.y(); j <= hi.y(); ++j) {
        for (int k = lo.z(); k <= hi.z(); ++k) {
          // The cells the collision check counts: the box touches the ball.
          const Eigen::Vector3d box_lo = Eigen::Vector3d(i, j, k) * res;
          const Eigen::Vector3d nearest =
              centre.cwiseMax(box_lo).cwiseMin(box_lo + Eigen::Vector3d::Constant(res));
          if ((nearest - centre).squaredNorm() > radius * radius) continue;
          if (!seen.insert({i, j, k}).second) continue;
          const Eigen::Vector3d cell = occupancy_->CellCentre(Eigen::Vector3i(i, j, k));
          if (!occupancy_->IsKnown(cell)) cells.push_back(cell);
        }
      }
    }
  }
  return cells;
}

std::vector<uint8_t> Planner::GoalSpaceMask(const std::vector<Eigen::Vector3d>& unknown) const {
  std::vector<uint8_t> mask(evaluator_->NumPotentialPoints(), 0);
  const std::vector<PotentialPoint>* points = evaluator_->PotentialPoints();
  if (!points || points->size() != mask.size() || unknown.empty()) return mask;
  const double res = occupancy_->options().resolution;
  std::set<std::array<int, 3>> cells;
  Eigen::Vector3d lo = unknown.front(), hi = unknown.front();
  for (const Eigen::Vector3d& u : unknown) {
    const Eigen::Vector3i k = occupancy_->CellIndex(u);
    cells.insert({k.x(), k.y(), k.z()});
    lo = lo.cwiseMin(u);
    hi = hi.cwiseMax(u);
  }
  lo.array() -= res;
  hi.array() += res;
  for (size_t j = 0; j < points->size(); ++j) {
    const Eigen::Vector3d a = (*points)[j].source_centre, b = (*points)[j].position;
    // The segment's parameter range inside the cells' box (slab test).
    double t0 = 0.0, t1 = 1.0;
    const Eigen::Vector3d d = b - a;
    for (int ax = 0; ax < 3 && t0 <= t1; ++ax) {
      if (std::abs(d[ax]) < 1e-12) {
        if (a[ax] < lo[ax] || a[ax] > hi[ax]) t1 = -1.0;
        continue;
      }
      double ta = (lo[ax] - a[ax]) / d[ax], tb = (hi[ax] - a[ax]) / d[ax];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (t0 > t1) continue;
    const double length = d.norm() * (t1 - t0);
    const int n = std::max(1, int(std::ceil(length / (0.5 * res))));
    for (int i = 0; i <= n; ++i) {
      const Eigen::Vector3i k = occupancy_->CellIndex(a + d * (t0 + (t1 - t0) * i / n));
      if (cells.count({k.x(), k.y(), k.z()})) {
        mask[j] = 1;
        break;
      }
    }
  }
  return mask;
}

int Planner::CellsInView(const Rigid3d& cam_from_world,
                         const std::vector<Eigen::Vector3d>& cells) const {
  if (camera_.width <= 0 || camera_.height <= 0) return 0;
  int n = 0;
  for (const Eigen::Vector3d& x : cells) {
    const Eigen::Vector3d p = cam_from_world * x;
    if (!(p.z() > 0.0) || p.norm() > options_.goal_space_view_depth) continue;
    const auto pixel = camera_.Project(p);
    if (pixel && camera_.InImage(*pixel)) ++n;
  }
  return n;
}

namespace {

// Keyframe indices sorted by centre distance to `p` (ties: id order).
std::vector<size_t> ByDistance(const std::vector<std::pair<keyframe_t, Rigid3d>>& kfs,
                               const Eigen::Vector3d& p) {
  std::vector<size_t> order(kfs.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return (kfs[a].second.translation - p).norm() < (kfs[b].second.translation - p).norm();
  });
  return order;
}

}  // namespace

bool Planner::Avoidance(Cycle& c) const {
  PlanResult& r = c.result;
  r.mode = PlanMode::kAvoidance;
  const double res = occupancy_->options().resolution;
  std::optional<PlanCandidate> chosen;
  for (size_t k : ByDistance(keyframes_, c.current.translation)) {
    PlanCandidate p;
    p.keyframe_id = keyframes_[k].first;
    p.world_from_cam = keyframes_[k].second;
    p.state = StateOf(gravity_, p.world_from_cam);
    Timer t;
    p.collision = c.field->CollisionProbability(CollisionCentre(p.world_from_cam));
    r.timings.collision_ms += t.ElapsedMs();
    p.goal_distance = c.GoalDistance(p.world_from_cam.translation);
    ++r.candidates_evaluated;
    if (chosen) {
      p.rejection = "farther than the chosen keyframe";
    } else if (!(p.collision < options_.avoidance_collision)) {
      p.rejection = "collision " + Fmt(p.collision) + " >= " + Fmt(options_.avoidance_collision);
    } else if (options_.check_trajectory) {
      Timer tt;
      ++r.trajectories_checked;
      const auto samples = SampleTrajectory(c.s0, p.state, 0.5 * res, 2 * M_PI);
      for (size_t i = 1; i < samples.size(); ++i) {
        if (occupancy_->IsOccupied(CollisionCentre(samples[i]))) {
          p.rejection = "trajectory crosses an occupied cell at t = " +
                        Fmt(double(i) / (samples.size() - 1));
          break;
        }
      }
      r.timings.trajectory_ms += tt.ElapsedMs();
    }
    if (!chosen && p.rejection.empty()) {
      Timer tq;
      p.quality = evaluator_->Quality(p.world_from_cam.Inverse());
      r.timings.quality_ms += tq.ElapsedMs();
      chosen = p;
    }
    if (r.top.size() < size_t(options_.top_k)) r.top.push_back(p);
    if (!p.rejection.empty() && options_.record_rejections) r.rejected.push_back(p);
  }
  if (!chosen) {
    r.status = PlanStatus::kNoSafePose;
    r.reason = "collision avoidance: no keyframe pose with collision < " +
               Fmt(options_.avoidance_collision) + " is reachable";
    return false;
  }
  Adopt(r, *chosen, PlanMode::kAvoidance);
  r.reason = "collision avoidance: back to keyframe " + std::to_string(chosen->keyframe_id);
  return true;
}

bool Planner::Improvement(Cycle& c) const {
  PlanResult& r = c.result;
  r.mode = PlanMode::kImprovement;
  const double res = occupancy_->options().resolution;
  // Empty when the straight trajectory s_0 -> p keeps C <= c_max.
  auto trajectory_failure = [&](const PlanCandidate& p) -> std::string {
    if (!options_.check_trajectory) return {};
    Timer tt;
    ++r.trajectories_checked;
    std::string why;
    const auto samples = SampleTrajectory(c.s0, p.state, 0.5 * res, 2 * M_PI);
    for (size_t i = 1; i < samples.size(); ++i) {
      const double pc = c.field->CollisionProbability(CollisionCentre(samples[i]), std::nullopt,
                                                       !options_.trajectory_cell_test);
      if (pc > options_.max_collision + kSafetySlack) {
        why = "trajectory collision " + Fmt(pc) + " > " + Fmt(options_.max_collision) +
              " at t = " + Fmt(double(i) / (samples.size() - 1));
        break;
      }
    }
    r.timings.trajectory_ms += tt.ElapsedMs();
    return why;
  };
  std::optional<PlanCandidate> chosen;
  // Keyframes rejected only for Q <= q_improve, with Q above the current
  // quality: the relaxed fallback (PlannerOptions::improvement_fallback).
  std::vector<PlanCandidate> better;
  for (size_t k : ByDistance(keyframes_, c.current.translation)) {
    PlanCandidate p;
    p.keyframe_id = keyframes_[k].first;
    p.world_from_cam = keyframes_[k].second;
    p.state = StateOf(gravity_, p.world_from_cam);
    p.goal_distance = c.GoalDistance(p.world_from_cam.translation);
    ++r.candidates_evaluated;
    if (chosen) {
      p.rejection = "farther than the chosen keyframe";
    } else {
      Timer t;
      p.collision = c.field->CollisionProbability(CollisionCentre(p.world_from_cam));
      r.timings.collision_ms += t.ElapsedMs();
      Timer tq;
      p.quality = evaluator_->Quality(p.world_from_cam.Inverse());
      r.timings.quality_ms += tq.ElapsedMs();
      if (!(p.quality > options_.improvement_quality)) {
        p.rejection = "quality " + Fmt(p.quality) + " <= " + Fmt(options_.improvement_quality);
        if (options_.improvement_fallback && p.quality > r.current_quality &&
            p.collision < options_.max_collision)
          better.push_back(p);
      } else if (!(p.collision < options_.max_collision)) {
        p.rejection = "collision " + Fmt(p.collision) + " >= " + Fmt(options_.max_collision);
      } else {
        p.rejection = trajectory_failure(p);
      }
      if (p.rejection.empty()) chosen = p;
    }
    if (r.top.size() < size_t(options_.top_k)) r.top.push_back(p);
    if (!p.rejection.empty() && options_.record_rejections) r.rejected.push_back(p);
  }
  if (!chosen && !better.empty()) {
    // Highest quality first, then nearer (ByDistance order is kept by the
    // stable sort).
    std::stable_sort(better.begin(), better.end(),
                     [](const PlanCandidate& a, const PlanCandidate& b) {
                       return a.quality > b.quality;
                     });
    for (PlanCandidate& p : better) {
      if (r.trajectories_checked >= size_t(options_.max_trajectory_checks)) break;
      if (!trajectory_failure(p).empty()) continue;
      p.rejection.clear();
      Adopt(r, p, PlanMode::kImprovement);
      r.reason = "localization improvement: no keyframe pose reaches quality > " +
                 Fmt(options_.improvement_quality) + " safely; back to keyframe " +
                 std::to_string(p.keyframe_id) + ", the best reachable (quality " +
                 Fmt(p.quality) + " > current " + Fmt(r.current_quality) + ")";
      return true;
    }
  }
  if (!chosen) {
    r.status = PlanStatus::kNoSafePose;
    r.reason = "localization improvement: no keyframe pose reaches quality > " +
               Fmt(options_.improvement_quality) + " safely";
    return false;
  }
  Adopt(r, *chosen, PlanMode::kImprovement);
  r.reason = "localization improvement: back to keyframe " + std::to_string(chosen->keyframe_id);
  return true;
}

// --- Refinement with NLopt.

namespace {

struct RefineProblem {
  const Planner* planner;
  const PlanningEvaluator* evaluator;
  const CollisionField* field;
  const GravityFrame* gravity;
  Eigen::Vector3d collision_centre_in_cam = Eigen::Vector3d::Zero();
  const std::vector<uint8_t>* mask;  // exploration: masked likelihood
  Eigen::Vector3d goal_world;
  bool exploration;
  double min_quality, max_collision, penalty;
  bool use_penalty;
  int evaluations = 0;
  // One-entry cache: COBYLA asks for f, g_1 and g_2 at the same x.
  VehicleState cached_x = VehicleState::Constant(std::numeric_limits<double>::quiet_NaN());
  double cached_f = 0, cached_q = 0, cached_c = 0, cached_l = 0;
  // Best feasible state evaluated.
  std::optional<VehicleState> best;
  double best_f = std::numeric_limits<double>::infinity();
  double best_q = 0, best_c = 0, best_l = 0;

  void Eval(const double* x) {
    const VehicleState s(x[0], x[1], x[2], x[3]);
    if (s == cached_x) return;
    ++evaluations;
    cached_x = s;
    const Rigid3d pose = PoseOf(*gravity, s);
    cached_c = field->CollisionProbability(pose * collision_centre_in_cam);
    cached_q = evaluator->Quality(pose.Inverse());
    if (exploration) {
      cached_l = evaluator->Likelihood(pose.Inverse(), mask);
      cached_f = -cached_l;
    } else {
      cached_f = (pose.translation - goal_world).norm();
    }
    if (cached_q >= min_quality && cached_c <= max_collision + kSafetySlack && cached_f < best_f) {
      best = s;
      best_f = cached_f;
      best_q = cached_q;
      best_c = cached_c;
      best_l = cached_l;
    }
  }
};

double RefineObjective(unsigned n, const double* x, double* grad, void* data) {
  (void)n;
  (void)grad;  // derivative-free algorithms only
  auto* p = static_cast<RefineProblem*>(data);
  p->Eval(x);
  if (!p->use_penalty) return p->cached_f;
  const double g1 = std::max(0.0, p->min_quality - p->cached_q);
  const double g2 = std::max(0.0, p->cached_c - p->max_collision);
  return p->cached_f + p->penalty * (g1 + g2);
}

double QualityConstraint(unsigned, const double* x, double*, void* data) {
  auto* p = static_cast<RefineProblem*>(data);
  p->Eval(x);
  return p->min_quality - p->cached_q;
}

double CollisionConstraint(unsigned, const double* x, double*, void* data) {
  auto* p = static_cast<RefineProblem*>(data);
  p->Eval(x);
  return p->cached_c - p->max_collision;
}

}  // namespace

void Planner::Refine(Cycle& c, bool exploration) const {
  if (options_.refine == RefineAlgorithm::kNone) return;
  PlanResult& r = c.result;
  Timer t;
  nlopt_algorithm algo = NLOPT_LN_COBYLA;
  switch (options_.refine) {
    case RefineAlgorithm::kCobyla: algo = NLOPT_LN_COBYLA; break;
    case RefineAlgorithm::kBobyqa: algo = NLOPT_LN_BOBYQA; break;
    case RefineAlgorithm::kNelderMead: algo = NLOPT_LN_NELDERMEAD; break;
    case RefineAlgorithm::kSbplx: algo = NLOPT_LN_SBPLX; break;
    case RefineAlgorithm::kNone: return;
  }
  // Unwrapped yaw relative to the current yaw, so the box is contiguous.
  VehicleState start = r.state;
  start[3] = c.s0[3] + WrapAngle(r.state[3] - c.s0[3]);
  const auto& g = options_.grid;
  double lb[4], ub[4], x[4], step[4];
  for (int a = 0; a < 4; ++a) {
    const double s = a < 3 ? g.step_xyz : g.step_yaw;
    const double range = a < 3 ? g.range_xyz : g.range_yaw;
    lb[a] = std::max(start[a] - s, c.s0[a] - range);
    ub[a] = std::min(start[a] + s, c.s0[a] + range);
    lb[a] = std::min(lb[a], ub[a]);
    x[a] = std::clamp(start[a], lb[a], ub[a]);  // rounding of s_0 + k step
    // BOBYQA needs ub - lb >= 2 * initial step.
    step[a] = 0.45 * std::min(s, ub[a] - lb[a]);
    if (!(step[a] > 1e-9)) {
      LOG(INFO) << "refine: empty box along axis " << a << ", not refining";
      return;
    }
  }
  RefineProblem prob;
  prob.planner = this;
  prob.evaluator = evaluator_;
  prob.field = c.field.get();
  prob.gravity = &gravity_;
  prob.collision_centre_in_cam = options_.collision_centre_in_cam;
  prob.mask = exploration ? &c.mask : nullptr;
  prob.goal_world = c.goal_world;
  prob.exploration = exploration;
  prob.min_quality = options_.min_quality;
  prob.max_collision = options_.max_collision;
  prob.penalty = options_.refine_penalty;
  prob.use_penalty = options_.refine != RefineAlgorithm::kCobyla;
  // The grid optimum is feasible: it seeds the best-so-far.
  prob.Eval(x);
  const double grid_f = prob.cached_f;

  nlopt_opt opt = nlopt_create(algo, 4);
  THROW_CHECK(opt != nullptr);
  nlopt_set_lower_bounds(opt, lb);
  nlopt_set_upper_bounds(opt, ub);
  nlopt_set_min_objective(opt, RefineObjective, &prob);
  if (!prob.use_penalty) {
    nlopt_add_inequality_constraint(opt, QualityConstraint, &prob, 0.0);
    nlopt_add_inequality_constraint(opt, CollisionConstraint, &prob, 0.0);
  }
  nlopt_set_maxeval(opt, options_.refine_max_evaluations);
  nlopt_set_xtol_abs1(opt, options_.refine_xtol);
  nlopt_set_initial_step(opt, step);
  double f_opt = 0.0;
  const nlopt_result code = nlopt_optimize(opt, x, &f_opt);
  nlopt_destroy(opt);
  VLOG(1) << "refine " << RefineAlgorithmName(options_.refine) << ": nlopt code " << int(code)
          << ", " << prob.evaluations << " evaluations";
  r.refine_evaluations = prob.evaluations;
  r.timings.refine_ms += t.ElapsedMs();
  if (!prob.best || !(prob.best_f < grid_f)) return;
  VehicleState best = *prob.best;
  best[3] = WrapAngle(best[3]);
  if (exploration && options_.exploration_must_move && !MovesFrom(c.s0, best)) {
    VLOG(1) << "refined state rejected: it does not move from the current state";
    return;
  }
  if (exploration && AlreadyExplored(best)) {
    VLOG(1) << "refined state rejected: an exploration destination already reached";
    return;
  }
  if (NearLoss(best)) {
    VLOG(1) << "refined state rejected: near a pose where tracking was lost";
    return;
  }
  const double best_f = prob.best_f;
  const double best_q = prob.best_q, best_c = prob.best_c, best_l = prob.best_l;
  const std::string failure = CheckTrajectory(c, best);
  if (!failure.empty()) {
    VLOG(1) << "refined state rejected: " << failure;
    return;
  }
  r.refined_gain = grid_f - best_f;
  r.state = best;
  r.world_from_cam = PoseOf(gravity_, best);
  r.quality = best_q;
  r.collision = best_c;
  r.goal_distance = c.GoalDistance(r.world_from_cam.translation);
  if (exploration) r.likelihood = best_l;
  r.reason += "; refined (" + RefineAlgorithmName(options_.refine) + ") gain " +
              Fmt(r.refined_gain);
}

}  // namespace amloc
