// The planner of the paper (Mostegel, Wendel & Bischof, ICRA 2014, Sec. V and
// Fig. 6) on a map snapshot: given the current pose and a goal, choose where
// the vehicle should go next, in one of four modes.
//
// Notation: s = (x, y, z, psi) a vehicle state in the gravity frame
// (candidates.h), Q(s) the localization quality, L(s) the point generation
// likelihood, C(s) the collision probability of the position (occupancy_map.h),
// d(s) = || p(s) - p_goal || the Euclidean distance of the camera centre to
// the goal's centre (m; the goal's orientation does not count). Thresholds
// (PlannerOptions, the paper's values): q_min = 0.35, c_max = 0.4,
// c_avoid = 0.3, q_improve = 0.4. Safety comparisons "C <= c_max" allow
// 1e-6 for OctoMap's float log-odds (a cell seen free once has P = p_miss =
// 0.4 exactly in real numbers).
//
// Mode hierarchy (Fig. 6), in kAuto:
//   1. collision avoidance  if C(s_0) > c_max: the keyframe pose closest to
//      the current centre with C < c_avoid whose straight centre line crosses
//      no occupied cell (cell occupancy > occupancy threshold);
//   2. localization improvement  if Q(s_0) < q_min: the keyframe pose closest
//      to the current centre with Q > q_improve and C < c_max whose straight
//      trajectory keeps C <= c_max at every sample; if there is none
//      (improvement_fallback), the keyframe pose with the highest Q > Q(s_0)
//      that is safe the same way;
//   3. goal striving: among the grid candidates with Q >= q_min and
//      C <= c_max, the one minimising d, provided d < d(s_0) - min_progress
//      (goal_yaw_tiebreak: among equal d, the yaw closest to the goal's);
//   4. strategic exploration, when goal striving has no such candidate (or its
//      trajectories all fail): among the same safe candidates that move
//      (exploration_must_move: at least half a grid step from s_0), the one
//      maximising the masked likelihood L_M(s), where M is the set of
//      potential points visible from the poses sampled on the straight path
//      s_0 -> goal (spacing exploration_path_spacing, yaw interpolated) at
//      which Q < q_min (if no sample falls below q_min: from all samples).
//   If |p_0 - p_goal| <= goal_tolerance the goal is reached: mode goal
//   striving, the pose is the current pose, nothing is evaluated.
// Ties are broken by the secondary key (goal striving: higher Q, after the
// goal's yaw with goal_yaw_tiebreak; exploration: smaller d, with the
// candidates that give a new keyframe ranked before all others when
// exploration_keyframe_distance > 0) and then by grid order, so results are
// deterministic.
//
// Evaluation order (speed): C for every grid candidate (once per position,
// the yaws share it, on a dense copy of the cells around the grid); goal
// striving then evaluates Q lazily, in groups of equal d in rank order, until
// the chosen candidate and the top_k list are known; exploration evaluates
// L_M for every collision-safe candidate and Q lazily in rank order. The
// chosen pose and the top list equal those of exhaustive scoring
// (record_rejections scores everything, for the explanations).
//
// Trajectory check (goal striving and exploration): the straight trajectory
// s_0 -> s (candidates.h) sampled at spacing <= resolution / 2 keeps
// C <= c_max, and sampled at quality_sample_spacing / quality_sample_yaw keeps
// Q >= q_min (the start sample excluded: it is where the vehicle is). If the
// best candidate fails, the next in rank order is tried, and so on.
//
// Refinement (goal striving and exploration, optional): starting from the
// chosen grid candidate s*, NLopt minimises the mode's objective
// (d(s), or -L_M(s)) over s in the box s* +- (step_xyz, step_xyz, step_xyz,
// step_yaw) clipped to the grid's range, subject to g_1 = q_min - Q(s) <= 0,
// g_2 = C(s) - c_max <= 0. COBYLA takes g_1, g_2 as NLopt inequality
// constraints; BOBYQA, Nelder-Mead and Sbplx minimise
// f(s) + penalty * (max(0, g_1) + max(0, g_2)). The result is the best
// feasible state evaluated (never worse than s*, feasible by construction);
// it must also pass the trajectory check, else s* is kept.
// refined_gain = d(s*) - d(s_ref) (m) or L_M(s_ref) - L_M(s*) (>= 0).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "amloc/map/map.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/planning/candidates.h"
#include "amloc/planning/evaluator.h"
#include "amloc/planning/quality_source.h"

namespace amloc {

enum class PlanMode { kAuto, kGoalStriving, kExploration, kImprovement, kAvoidance };
// "auto", "goal", "explore", "improve", "avoid".
std::string PlanModeName(PlanMode mode);
std::optional<PlanMode> PlanModeFromName(const std::string& name);

enum class RefineAlgorithm { kNone, kCobyla, kBobyqa, kNelderMead, kSbplx };
// "none", "cobyla", "bobyqa", "neldermead", "sbplx".
std::string RefineAlgorithmName(RefineAlgorithm algorithm);
std::optional<RefineAlgorithm> RefineAlgorithmFromName(const std::string& name);

struct PlannerOptions {
  // The candidate grid (paper: 0.3 m steps up to 1.2 m, 0.2 rad up to 0.6 rad).
  CandidateGridOptions grid;
  // q_min: least localization quality of goal striving / exploration
  // candidates and of their trajectory samples (paper: 0.35).
  double min_quality = 0.35;
  // c_max: largest collision probability of a candidate and its trajectory;
  // above it at the current pose, collision avoidance starts (paper: 0.4).
  double max_collision = 0.4;
  // Radius of the ball of the current pose's C, the avoidance trigger (m);
  // <= 0 (default): the ball of every other check (collision_radius, or the
  // occupancy's vehicle radius). The flight loop passes its vehicle's own radius without the
  // planning margin (FlightOptions::avoidance_trigger_margin_m), so that a
  // target planned with the margin is not "unsafe" on arrival by a few
  // centimetres of tracking error (our extension).
  double current_collision_radius = 0.0;
  // Radius of the ball of every other collision check (candidates,
  // trajectories, keyframe targets, refinement; m); <= 0 (default): the
  // occupancy's vehicle radius. The flight loop sets it to plan once more
  // with a smaller margin when the margin it flies with leaves no safe pose
  // (FlightOptions::narrow_collision_margin_m).
  double collision_radius = 0.0;
  // With an occupancy that keeps sub-cell masks (OccupancyOptions::
  // free_subcells): check the trajectories' samples with the cell test, and
  // only the candidate poses (and the current pose) with the sub-cells.
  bool trajectory_cell_test = false;
  // false: every check of this planner with the cell test even when the
  // occupancy keeps sub-cell masks (the flight loop's narrow-only scope,
  // FlightOptions::subcells_narrow_only).
  bool subcells = true;
  // c_avoid: a collision avoidance target keyframe must have C below this
  // (paper: 0.3).
  double avoidance_collision = 0.3;
  // q_improve: a localization improvement target keyframe must have Q above
  // this (paper: 0.4).
  double improvement_quality = 0.4;
  // When no keyframe has Q > q_improve safely: the reachable keyframe pose
  // (C < c_max, trajectory safe) with the highest Q above the current Q, if
  // any (our extension; false: the paper's rule only, the vehicle hovers).
  bool improvement_fallback = true;
  // Goal striving's tie-break among candidates of equal goal distance (the
  // same position, other yaws): false, the paper's rule, higher Q; true, the
  // yaw closest to the goal's yaw first, then higher Q (our extension: a goal
  // that is a heading, like the 360 degree turn's, keeps the yaw gained by
  // earlier cycles instead of turning back toward the best-mapped view).
  bool goal_yaw_tiebreak = false;
  // Goal reached when the centre is within this distance of the goal (m).
  double goal_tolerance = 0.1;
  // Goal striving needs d(s) < d(s_0) - min_progress (m).
  double min_progress = 1e-3;
  // Quality samples along trajectories: position (m) and yaw (rad) spacing.
  double quality_sample_spacing = 0.15;
  double quality_sample_yaw = 0.1;
  // Whether to check trajectories at all (false: only the end state).
  bool check_trajectory = true;
  // At most this many trajectories are checked per mode before giving up
  // (exploration with exploration_keyframe_distance > 0: per tier, the
  // candidates that give a new keyframe and the others).
  int max_trajectory_checks = 500;
  // Strategic exploration moves: candidates (and refined states) closer to
  // s_0 than half a grid step in position and in yaw are not destinations.
  // New map points need a new keyframe, which the SLAM takes only after a
  // motion; the current state as the likelihood optimum would hold the
  // vehicle where it is (a deadlock seen in the stairs flights). false: the
  // grid centre competes like any other candidate.
  bool exploration_must_move = true;
  // Strategic exploration goes where the SLAM takes a new keyframe (our
  // extension): a keyframe SLAM triangulates new points only at a new
  // keyframe, and takes one only away from its keyframes (PTAM's rule: the
  // centre farther than a distance from every keyframe, or the view axis
  // more than an angle from every keyframe's). A candidate inside that
  // neighbourhood of the map's keyframes creates no point whatever its
  // likelihood, and the paper's L (computed from the current map) keeps
  // pointing there: the stairs flights went back to the same keyframe pose
  // for minutes. With exploration_keyframe_distance > 0, a candidate must
  // have its camera centre more than that (map units) from every keyframe
  // centre, or its view axis more than exploration_keyframe_angle (rad) from
  // every keyframe's; if no safe candidate qualifies, the rule is dropped for
  // that cycle. 0: off (the paper's rule).
  double exploration_keyframe_distance = 0.0;
  double exploration_keyframe_angle = 0.0;
  // Exploration reach (our extension, session 25; needs
  // exploration_keyframe_distance > 0). When no feasible candidate of the
  // grid gives a new keyframe (or none is feasible at all), a wider grid is
  // searched before the keyframe rule is dropped: the position step and
  // range times this factor, the same yaws, only its candidates outside the
  // grid's range, only those that give a new keyframe. The first of them in
  // the order (masked likelihood, then goal distance, then grid order) with
  // quality >= min_quality, collision <= max_collision and a trajectory that
  // passes is the destination (not refined). Around the start the flights
  // that timed out alternated between an exploration pose and a goal-striving
  // pose for minutes, both beside keyframes, the map unchanged (70 % of the
  // exploration cycles of the random flights that timed out had no new
  // keyframe to offer). 0: off; otherwise > 1.
  double exploration_reach = 0.0;
  // Exploration memory (our extension; the flight loop fills it): camera
  // poses (world_from_cam) of the exploration destinations already reached
  // on the way to the current goal. A candidate (or refined state) that does
  // not move from one of them (less than half a grid step away in position
  // and half a yaw step in yaw) is not an exploration destination. The
  // paper's L is computed from the current map, so where a visit created no
  // point it keeps pointing to the same pose: the lab, stairs and demo
  // flights went A -> B -> A -> ... for minutes (exploration and goal
  // striving, or two explorations, sending each other back). Empty: off.
  std::vector<Rigid3d> exploration_visited;
  // Loss memory (our extension, session 8; the flight loop fills it): camera
  // poses (world_from_cam) where tracking was lost on the way to the current
  // goal. A goal-striving or exploration candidate (or refined state) within
  // loss_memory_radius (m, position) and loss_memory_yaw (rad) of one is not
  // a destination: what made tracking fail there (in the simulator's random
  // worlds mostly an obstacle hiding the map) is not in Q, so the planner
  // would send the vehicle back. Empty: off.
  std::vector<Rigid3d> loss_poses;
  double loss_memory_radius = 0.3;
  double loss_memory_yaw = 0.4;
  // Goal-space exploration (our extension, session 11). Collision checks
  // count unknown cells as C = 0.5 > c_max, and the sparse map's rays leave
  // cells unknown where no map point lies behind them: in the random worlds
  // most flights that timed out ended with the goal's own ball touching
  // unknown cells (38 of 44; none occupied), so no pose near the goal was
  // safe, and the paper's exploration mask (the potential points seen from
  // the path to the goal) aims at the path, not at those cells. With this on,
  // when goal striving has no candidate and d(s_0) <= goal_space_distance,
  // U = the unknown cells touching the goal's collision ball (the ball of
  // every other check, around the goal pose's collision centre). If U is not
  // empty, exploration ranks the safe candidates (after the new-keyframe
  // rule) by
  //   1. the masked likelihood L_U over the potential points whose viewing
  //      ray, from their keyframe's centre to the point, crosses a cell of U
  //      (triangulating one inserts that ray: the cells it crosses become
  //      free);
  //   2. the number of U's cell centres in the candidate's view (in front,
  //      inside the image, at most goal_space_view_depth away; occlusion is
  //      not tested): a keyframe there sees what lies behind U, and its
  //      features there become such potential points;
  //   3. the paper's masked likelihood, then the distance;
  // and the refinement, when L_U > 0 at the chosen candidate, maximises L_U.
  // U empty, or farther from the goal: the paper's exploration. Off: the
  // paper's rule.
  bool goal_space_exploration = false;
  double goal_space_distance = 1.0;    // m
  // U from every ball on the straight line from the current pose's to the
  // goal's, not only the goal's.
  bool goal_space_corridor = false;
  double goal_space_view_depth = 4.0;  // m
  // Spacing (m) of the poses on the straight path to the goal that select the
  // exploration mask.
  double exploration_path_spacing = 0.3;
  // Refinement beyond the grid.
  RefineAlgorithm refine = RefineAlgorithm::kNone;
  // Objective evaluations of the refinement (each costs one Q and one C, plus
  // one L in exploration).
  int refine_max_evaluations = 100;
  // Absolute tolerance on the state (m and rad) for NLopt's stopping rule.
  double refine_xtol = 1e-3;
  // Penalty weight of the penalty formulation (objective units per unit of
  // constraint violation).
  double refine_penalty = 100.0;
  // What plays the role of Q(s) (baseline planners, quality_source.h):
  // kPaper, the evaluator's localization quality (the paper's planner); or
  // the calibrated D/E/T-optimal score of the pose's Fisher information from
  // the map's points (the planner then wraps the evaluator: its likelihood and
  // potential points are still used). Every Q in this file, PlanResult and
  // the thresholds min_quality / improvement_quality then refer to that
  // score, calibrated so that the criterion's ROC-optimal threshold maps to
  // min_quality.
  QualitySource quality_source = QualitySource::kPaper;
  // h_0 of the criterion's score (quality_source != kPaper): the value of h
  // that scores min_quality. Unset: DefaultCriterionCalibration's, the
  // criterion's ROC-optimal threshold on the ablation rooms. Its simulator
  // calibration: docs/flight-experiments.md, "Session 25".
  std::optional<double> criterion_threshold;
  // Q(s) = the larger of the criterion's score and the paper's Q
  // (quality_source != kPaper; CriterionQualityOptions::max_with_base).
  bool quality_max_with_paper = false;
  // Centre of the collision ball in the camera frame (m): every C of a pose
  // (current, candidates, keyframes, trajectory samples, refinement) is
  // P_coll(world_from_cam * collision_centre_in_cam). Zero (default): the
  // camera centre, the paper's model. A vehicle whose centre is not at its
  // camera (the flight loop: the body origin, 0.2 m behind the simulated
  // AR.Drone's camera) sets its body origin here, so the ball that is
  // checked is the one that can touch a wall (our addition).
  Eigen::Vector3d collision_centre_in_cam = Eigen::Vector3d::Zero();
  // Threads for the batch evaluations (<= 0: all cores).
  int num_threads = 0;
  // Candidates listed in PlanResult::top.
  int top_k = 5;
  // Whether to record every rejected candidate with its reason.
  bool record_rejections = false;

  std::string Check() const;
};

enum class PlanStatus {
  kOk,           // a pose was chosen
  kGoalReached,  // the current pose is within goal_tolerance of the goal
  kNoSafePose,   // no candidate satisfies the mode's conditions
};
std::string PlanStatusName(PlanStatus status);

struct PlanCandidate {
  VehicleState state = VehicleState::Zero();
  Rigid3d world_from_cam;
  // Source keyframe for keyframe candidates (avoidance, improvement).
  keyframe_t keyframe_id = kInvalidKeyframeId;
  double quality = -1.0;     // -1 when not evaluated
  double likelihood = -1.0;  // -1 when not evaluated
  double collision = -1.0;
  double goal_distance = -1.0;
  // Why it was rejected ("" if not rejected).
  std::string rejection;
};

struct PlanTimings {
  double collision_ms = 0.0;
  double quality_ms = 0.0;
  double likelihood_ms = 0.0;
  double trajectory_ms = 0.0;
  double refine_ms = 0.0;
  double total_ms = 0.0;
};

struct PlanResult {
  PlanStatus status = PlanStatus::kNoSafePose;
  PlanMode mode = PlanMode::kAuto;  // the mode that produced the result
  std::string reason;               // why this mode / why no pose
  // The chosen pose (world_from_cam) and its scores (likelihood: masked in
  // exploration, all potential points otherwise).
  Rigid3d world_from_cam;
  VehicleState state = VehicleState::Zero();
  double quality = 0.0, likelihood = 0.0, collision = 0.0, goal_distance = 0.0;
  // Gain of the refinement over the chosen grid candidate (>= 0).
  double refined_gain = 0.0;
  int refine_evaluations = 0;
  // Scores of the current pose.
  double current_quality = 0.0, current_collision = 0.0, current_goal_distance = 0.0;
  // Grid and keyframe candidates scored for collision (all of the grid; with
  // exploration_reach also the wider grid's beyond the grid's range).
  size_t candidates_evaluated = 0;
  // Grid candidates whose quality was evaluated (lazily, in rank order; all
  // of them with record_rejections).
  size_t quality_evaluations = 0;
  size_t trajectories_checked = 0;
  size_t mask_size = 0;  // potential points in the exploration mask
  // Goal-space exploration (goal_space_exploration): the unknown cells of the
  // goal's ball (0: not active in this cycle) and the potential points
  // behind them.
  size_t goal_space_cells = 0;
  size_t goal_space_points = 0;
  // Exploration reach (exploration_reach): the destination is a candidate of
  // the wider grid.
  bool wide_exploration = false;
  PlanTimings timings;
  // The best candidates in rank order (at most top_k), passing or not.
  std::vector<PlanCandidate> top;
  // Every rejected candidate (only with record_rejections).
  std::vector<PlanCandidate> rejected;
};

// The score of a criterion quality source as the planner uses it
// (quality_source != kPaper): DefaultCriterionCalibration(source) with its
// reference quality at min_quality and h_0 = criterion_threshold when set.
// The flight loop's own checks use the same, so that a pose's Q is one
// number whatever asks.
CriterionCalibration PlannerCriterionCalibration(const PlannerOptions& options);

class Planner {
 public:
  // Copies the keyframe poses and the up direction of `map`; keeps references
  // to `evaluator` and `occupancy`, which must outlive the planner. Throws
  // InputError on a map without keyframes.
  Planner(const Map& map, const PlanningEvaluator& evaluator, const OccupancyMap& occupancy,
          const PlannerOptions& options = PlannerOptions());

  // One planning cycle. Throws InputError("--pose", ...) if the current centre
  // lies in an occupied cell and InputError("--goal", ...) if the goal does.
  PlanResult Plan(const Rigid3d& current_world_from_cam, const Rigid3d& goal_world_from_cam,
                  PlanMode mode = PlanMode::kAuto) const;

  const GravityFrame& gravity() const { return gravity_; }
  const PlannerOptions& options() const { return options_; }

 private:
  struct Cycle;
  bool GoalStriving(Cycle& c) const;
  bool Exploration(Cycle& c) const;
  // Exploration reach: the destination among the wider grid's candidates
  // that give a new keyframe (exploration_reach), or nullopt.
  // `why`: the counts of the rejected candidates when there is none.
  std::optional<PlanCandidate> WideExploration(Cycle& c, std::string* why) const;
  // Whether s differs from s0 by at least half a grid step (position or yaw).
  // Whether the SLAM would take a new keyframe at this camera pose
  // (exploration_keyframe_distance / _angle; true when the rule is off).
  bool GivesNewKeyframe(const Rigid3d& world_from_cam) const;
  bool MovesFrom(const VehicleState& s0, const VehicleState& s) const;
  // Whether s is within the neighbourhood of an exploration_visited pose.
  bool AlreadyExplored(const VehicleState& s) const;
  // Whether s is within the loss memory's neighbourhood of a loss pose.
  bool NearLoss(const VehicleState& s) const;
  bool Improvement(Cycle& c) const;
  bool Avoidance(Cycle& c) const;
  void ScoreGrid(Cycle& c) const;
  // The collision ball's centre of a pose / state (collision_centre_in_cam).
  Eigen::Vector3d CollisionCentre(const Rigid3d& world_from_cam) const;
  Eigen::Vector3d CollisionCentre(const VehicleState& s) const;
  void EnsureQuality(Cycle& c, const std::vector<size_t>& indices) const;
  // Goal-space exploration: the centres of the unknown cells touching the
  // goal's collision ball; the mask of the potential points whose ray from
  // their keyframe's centre crosses one of them; how many of them a view
  // sees (in front, in the image, within goal_space_view_depth).
  std::vector<Eigen::Vector3d> GoalSpaceUnknownCells(const Cycle& c) const;
  std::vector<uint8_t> GoalSpaceMask(const std::vector<Eigen::Vector3d>& unknown) const;
  int CellsInView(const Rigid3d& cam_from_world, const std::vector<Eigen::Vector3d>& cells) const;
  std::string CheckTrajectory(Cycle& c, const VehicleState& to) const;
  void Refine(Cycle& c, bool exploration) const;

  PlannerOptions options_;
  GravityFrame gravity_;
  const PlanningEvaluator* evaluator_;
  // The criterion evaluator wrapping the caller's (quality_source != kPaper).
  std::shared_ptr<const PlanningEvaluator> owned_evaluator_;
  const OccupancyMap* occupancy_;
  std::vector<std::pair<keyframe_t, Rigid3d>> keyframes_;  // world_from_cam
  Camera camera_;  // the map's camera with the smallest id (goal-space views)
  std::vector<VehicleState> visited_;  // exploration_visited as states
  std::vector<VehicleState> losses_;   // loss_poses as states
};

}  // namespace amloc
