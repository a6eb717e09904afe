// The online flight loop (issue 9; paper Sec. V-VI, Fig. 6): frames from a
// DroneLink -> localization (localizer.h) -> map snapshots, OctoMap updates
// -> the planner on the current snapshot (planning/planner.h) -> a pose
// controller -> body velocity commands back to the link.
//
// Phases: connect, take off, settle, the initialisation manoeuvre (a known
// sideways translation: first keyframe at the known start pose, second
// after the dead-reckoned baseline, metric scale from it), then flight;
// landing at the end (every goal reached, stop, timeouts, failures).
//
// Per tick (tick_s of link time): advance the link, take the IMU samples
// (dead reckoning, sim::DeadReckoning, corrected at every visual fix by a
// Kalman update, fix_filter.h, and re-integrated from the fix's capture
// time, so frame latency is
// compensated; or, with dead_reckoning on odometry, the link's own odometry
// samples: the fix moved by the odometry's motion since the fix's capture
// time, link_odometry.h) and the frames (in capture order; late ones dropped); each
// frame goes to the localizer with the IMU-propagated prior. The estimate
// of the body pose now = the last fix propagated by the IMU. On a new map
// version the snapshot is copied, the OctoMap grows by the new keyframes
// (OccupancyMap::InsertKeyframes; the initial free cuboid around the start
// is carved once) and the measures evaluator is rebuilt. Quality Q and
// likelihood L of the current camera pose and collision probability C of
// the vehicle's ball (on the body origin, collision_at_body) are computed
// at every frame.
//
// Hierarchy of Fig. 6, emergencies first:
//   1. localization recovery: tracking lost -> fly toward the keyframe pose
//      closest to the last good position, on IMU dead reckoning, for up to
//      recovery_timeout_s, as long as the path is free for the vehicle's
//      ball grown with the dead reckoning's uncertainty (else toward
//      another keyframe, else back along the trajectory flown at the loss
//      as far as its own ball is free (recovery_retreat), else stop and
//      hold); then hover; land after
//      lost_land_timeout_s without relocalisation (the flight fails).
//   2.-5. collision avoidance, localization improvement, strategic
//      exploration, goal striving: Planner::Plan in auto mode, every
//      replan_period_s (10 s, the paper's) and at once when the mode the
//      current pose triggers changes (C > c_max -> avoidance, Q < q_min ->
//      improvement, else goal striving / exploration), when the current
//      target is reached, and on a new goal. A newly received goal's first
//      cycle is a strategic exploration (the destination looks toward the
//      goal) unless an emergency mode is triggered (explore_on_new_goal).
//   A goal is reached when the planner reports it (camera centre within
//   goal_tolerance) and the yaw is within goal_yaw_tolerance_rad; until
//   then the loop turns toward the goal's yaw in steps of at most the
//   grid's yaw range, each step taken only if the quality at the step pose
//   is >= q_min, else a strategic exploration toward the goal (our
//   extension: the planner's d ignores the orientation).
//   With planner "naive": the target is the goal itself (straight line,
//   no perception awareness); recovery when lost stays.
// Link silence: no frame, no IMU sample and no state for silence_hold_s ->
// hold (zero velocity commands, no planning); after silence_land_s the loop
// lands (or, if the link stays down, stops and reports). Every such event
// goes to the log and the report.
//
// Pose controller: the reference moves along the straight trajectory from
// the pose at planning time to the target (position linear, yaw on the
// shorter arc, the planner's trajectory model) at the controller's speed
// limits; command = feed-forward + P on the estimated pose (position gain
// kp, yaw gain kp_yaw), in the body frame, clamped to the controller's
// limits; plus an integral term on the horizontal error (ki) against wind
// the link does not reject; then the brake: no velocity component toward
// space that is not free within the checked ball (brake).
//
// Hooks (thread-safe, callable from another thread): RequestStop (land),
// EmergencyStop, SetPaused (hover, no planning), TakeOver / ReleaseTakeOver
// (the given velocity is sent instead of the controller's), AddGoal.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "amloc/map/pose_io.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/online/drone_link.h"
#include "amloc/online/fix_filter.h"
#include "amloc/online/scale_estimator.h"
#include "amloc/online/localizer.h"
#include "amloc/planning/evaluator.h"
#include "amloc/planning/planner.h"
#include "amloc/sim/world.h"

namespace amloc::online {

// A goal: the body pose (x forward, z up) in the world; position and yaw.
struct Goal {
  int64_t id = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double yaw = 0.0;
};
// From pose records (id, body world_from_body pose: position and the yaw of
// the body x axis).
std::vector<Goal> GoalsFromPoses(const std::vector<PoseRecord>& poses);
// A short built-in goal list for a world name (lab, stairs, random, else a
// point 1 m ahead of the start).
std::vector<Goal> BuiltinGoals(const sim::World& world);

// Per goal, the world's landmarks in the forward camera's view (the camera
// camera_offset ahead of the body, at the goal's body pose): in the image,
// in front, not occluded, without recognition draws
// (FlightReport::goal_view_landmarks).
std::vector<int64_t> GoalViewLandmarks(const sim::World& world, const Camera& camera,
                                       const Eigen::Vector3d& camera_offset,
                                       const std::vector<Goal>& goals);

// PlannerOptions with the flight's defaults (see FlightOptions).
PlannerOptions FlightPlannerOptions();

struct FlightOptions {
  LocalizerOptions localizer;
  // "paper" (the planner of planning/planner.h) or "naive".
  std::string planner = "paper";
  // The paper's thresholds and grid; refinement by COBYLA (60 evaluations)
  // so that the goal itself, off the 0.3 m lattice, can be reached; goal
  // tolerance 0.2 m (the planner's default is 0.1 m); one thread (a seed
  // reproduces a flight).
  PlannerOptions planner_options = FlightPlannerOptions();
  MeasuresEvaluatorOptions measures;
  OccupancyOptions occupancy;

  // Body pose at the start (the flight's world frame is the take-off frame;
  // for the simulator, the world's start).
  Eigen::Vector3d start_position = Eigen::Vector3d(0, 0, 1.2);
  double start_yaw = 0.0;
  // Forward camera in the body frame (sim/vehicle.h convention).
  Eigen::Vector3d camera_offset = Eigen::Vector3d(0.2, 0.0, 0.0);
  // Collision checks on the body: the ball of occupancy.vehicle_radius is
  // centred on the body origin, not on the camera (the simulator's contact
  // sphere; planner collision_centre_in_cam and the occupancy's keyframe free
  // ball are set from camera_offset). false: the paper's ball at the camera
  // centre, which lets the back of the vehicle touch a wall the camera keeps
  // its distance from (most contacts of the session-3 random-world batch).
  bool collision_at_body = true;
  // Added to occupancy.vehicle_radius (the vehicle's own ball, 0.3 m) for
  // every collision check of the planner and the loop (m, >= 0; the
  // keyframe free balls grow with it, FlightOccupancyOptions). It covers a surface inside
  // a cell that a grazing ray carved free (up to one 0.1 m cell) and
  // centimetres of estimate error; without it the body ball still grazed
  // obstacles in 3 of the 4 random worlds re-flown with it alone (22
  // contacts). 0.10 m since session 7: in the 100 random worlds with every
  // fault on it left 0 contacts against 11 in 4 flights with 0.05 m (the
  // grazes had the estimate 0.06-0.58 m off), at about the same success
  // (docs/flight-experiments.md, "Session 7 batch"; in session 4, before
  // the trigger and hold changes, 0.1 m slowed the stairs demo flight from
  // 48 to 170 s).
  double collision_margin_m = 0.10;
  // When collision_margin_m leaves no safe pose in a planning cycle (the
  // planner would hover), the cycle is planned once more with this margin
  // instead (m; in [0, collision_margin_m) to take effect, < 0 or >=
  // collision_margin_m: off). A passage the wide ball does not fit through
  // is flown with the narrow one, open space keeps the wide one (our
  // choice, session 7: with 0.10 m alone the stairs demo flight of seed 1
  // hovered in a dead end from 60 s on).
  double narrow_collision_margin_m = 0.05;
  // With occupancy.free_subcells: use the sub-cell test only in the
  // narrow-margin cycle's checks (candidates, trajectories and that cycle's
  // current-pose C); the wide cycle, the loop's avoidance trigger and its
  // own path checks keep the cell test (docs/online.md, "Collisions").
  bool subcells_narrow_only = false;
  // The avoidance trigger (the current pose's C, in the loop and the
  // planner) checks the vehicle's radius plus this (m, in [0,
  // collision_margin_m]), not the planning ball: targets are planned with
  // the margin, and arriving a few centimetres off one (tracking error, the
  // target tolerance) put the 0.35 m ball into unknown cells (C = 0.5): in
  // the session-5 batch 1,752 of the ~1,780 avoidance triggers of the
  // paper-q robustness flights were such unknown cells, each a flight back
  // to a keyframe (session 6). collision_margin_m restores the old trigger.
  double avoidance_trigger_margin_m = 0.0;

  double tick_s = 0.1;
  double max_duration_s = 600.0;
  double replan_period_s = 10.0;
  double min_replan_interval_s = 0.5;
  // The mode triggers use the mean Q over this window (s).
  double trigger_smoothing_s = 1.0;
  bool explore_on_new_goal = true;
  // Exploration memory (our extension, PlannerOptions::exploration_visited):
  // every exploration target the vehicle reaches is remembered until the goal
  // is reached, and exploration does not choose its neighbourhood again
  // (at most exploration_memory_size, the oldest forgotten first). false:
  // the paper's planner, which may send the vehicle back and forth between
  // the same poses (default: off, opt-in with `amloc fly
  // --exploration-memory`; on the demo flight's seeds 1-6 it was better
  // before the session-5 recovery changes, 5 vs 3 of 6, and worse after,
  // 3 vs 5 of 6: docs/planning.md).
  bool exploration_memory = false;
  int exploration_memory_size = 50;
  // Loss memory (our extension, session 8, PlannerOptions::loss_poses): the
  // camera pose (dead-reckoned) at every loss of tracking is remembered until
  // the goal is reached (at most loss_memory_size, the oldest forgotten
  // first), and goal striving and exploration do not choose its
  // neighbourhood. Opt-in (`amloc fly --loss-memory`; docs/planning.md).
  bool loss_memory = false;
  int loss_memory_size = 20;
  double goal_yaw_tolerance_rad = 10.0 * M_PI / 180.0;
  // Final approach on tracking (our extension, session 10). Near the goal
  // the predicted Q can stop the planner short of it: the goal's
  // surroundings or its yaw face a part of the room no keyframe has seen,
  // so there are neither map points nor potential points there, and
  // strategic exploration has nothing to aim at. Then, instead of exploring,
  // the loop flies to the goal's pose on the SLAM's tracking:
  //   turn   at the goal's position (goal_tolerance), when no yaw step
  //          toward the goal's yaw keeps Q >= q_min: turn in place to it;
  //   reach  within final_approach_distance_m of the goal's position, when
  //          goal striving has no candidate: fly straight to the goal's
  //          position at the current yaw (the turn follows if needed), if
  //          that straight path keeps C <= c_max for the cycle's ball (the
  //          occupancy alone; Q is not asked for).
  // Either is started only while tracking is good with at least
  // final_approach_min_found map points found, and is one target; the
  // improvement trigger and the periodic replan wait for it (collision
  // avoidance does not). It ends when the target is reached (then the goal
  // is, or the turn follows), final_approach_slack_s after its reference
  // ends, or at the first frame whose tracking is not good or that finds
  // fewer than final_approach_min_found points (good tracking alone let the
  // count fall to 16 and the next frames lose it, random seed 10): then the
  // loop plans from where the vehicle is, and if that cycle finds no safe
  // pose, the vehicle flies back to where the approach started and plans
  // there. At most final_approach_attempts per goal. Off: the paper's
  // hierarchy (explore). `amloc fly --final-approach`; docs/planning.md,
  // "Flight extensions".
  bool final_approach_on_tracking = false;
  int final_approach_attempts = 3;
  // Beyond final_approach_attempts, one more each time the map has grown by
  // this many keyframes since the last approach started (0: never; session
  // 20): the attempts of the first seconds are spent on a small map, and
  // exploration goes on building it.
  int final_approach_retry_keyframes = 0;
  int final_approach_min_found = 30;
  // Fewer found than that will do if they are at least this share of the
  // points the tracker attempted, and at least final_approach_ratio_min_found
  // (0: off; session 20). A barely textured wall holds few points, and the
  // tracker finds most of them (the plain lab at yaw 90 degrees: 12-14 of
  // 17); an occlusion or a fast turn finds few of many (random seed 10: 16
  // of 97, lost the next frame).
  // Only while exploration offers fewer new points than
  // final_approach_ratio_max_likelihood (its target's masked likelihood L,
  // the paper's expected count of potential points it would triangulate; no
  // safe target does not count) when the approach starts: a view the map
  // has not reached yet (the rich lab's next turn) has few points attempted
  // too, and there exploration, not the tracking, is the way on.
  double final_approach_min_ratio = 0.0;
  int final_approach_ratio_min_found = 10;
  double final_approach_ratio_max_likelihood = 1.0;
  // The goal's position is reached when the body is within goal_tolerance
  // of it, as the goal file means it (a body pose), and goal striving has
  // no candidate there: then the turn toward the goal's yaw (yaw steps that
  // keep Q >= q_min, else a turn on tracking). Off: the planner's test, on
  // the camera, camera_offset ahead of the body, which a yaw error beyond 60
  // degrees (0.2 m and 0.2 m) keeps farther than goal_tolerance from the
  // goal's camera, so a goal 90 degrees from the last one is never reached
  // by turning in place (session 20).
  bool final_approach_body_position = false;
  double final_approach_distance_m = 0.5;
  // An approach (or the flight back) not at its target this long after its
  // reference ends is over too, and the loop plans (s).
  double final_approach_slack_s = 5.0;

  // Start-up.
  double settle_s = 1.0;
  double init_speed = 0.5;              // m/s, sideways
  double init_direction = 1.0;          // +1 left (body +y), -1 right
  double init_max_baseline_m = 1.2;
  // The test of the rest the initialisation assumes (session 16): the IMU
  // is integrated from the loop's first sample, when the vehicle is at rest
  // (on the ground; in the simulator, hovering at the start), to the first
  // keyframe. If a component of that velocity exceeds start_rest_sigmas
  // times its standard deviation under rest, start_rest_accel_density *
  // sqrt(elapsed) (the accelerometer's white noise; the simulator's is
  // 0.02 m/s^2/sqrt(Hz)), the vehicle is moving (a gust in the settle) and
  // the dead reckoning starts with that velocity instead of zero. Not
  // applied when IMU samples are missing since the start (a link lag) or on
  // odometry. start_rest_sigmas 0: always assume rest (before session 16).
  double start_rest_sigmas = 4.0;
  double start_rest_accel_density = 0.02;
  // What carries the pose between visual fixes and measures the
  // initialisation's baseline (its metric scale): "imu" (sim::DeadReckoning
  // on DroneLink::PollImu), "odometry" (the link's own odometry,
  // DroneLink::PollOdometry, link_odometry.h; an error on a link without),
  // "auto" (odometry when the link HasOdometry(), else the IMU). docs/online.md.
  std::string dead_reckoning = "auto";

  // Controller.
  double kp = 1.0;
  double kp_yaw = 1.0;
  double max_speed = 0.4;
  double max_vertical_speed = 0.3;
  double max_yaw_rate = 0.35;
  double target_tolerance_m = 0.08;
  double target_tolerance_rad = 0.08;
  // Wind compensation (our addition): while flying and recovering, an
  // integral term on the horizontal error e to the reference beyond a dead
  // band b,
  //   u <- u + ki (1 - b / |e|) e dt  if |e| > b,  else u decays,
  //   |u| <= max_command_speed - max_speed,
  // is added to the command (the feed-forward and P part stay within
  // max_speed; the total within max_command_speed, m/s); in the other phases
  // u decays with time constant 1 / ki. The simulated link's velocity hold
  // does not reject wind: a gust of up to 1 m/s (the all-on faults) against
  // the P term alone (1/s, clamped at 0.4 m/s) pushed the vehicle 0.3-0.8 m
  // off its reference and into walls. The dead band keeps the tracking lag of
  // calm flight (a few cm) from winding u up. ki (1/s^2) = 0: off.
  double ki = 0.5;
  double wind_dead_band_m = 0.1;
  double max_command_speed = 1.0;
  // Anti-windup (session 16, opt-in: `amloc fly --wind-antiwindup`): when
  // the error beyond the dead band points against u (e . u < 0: the vehicle
  // is past its reference, a gust that held it back has dropped), u loses
  // its component along e at once, so the P term brakes instead of the
  // wound-up u flying on. Random seed 95 (`paper-q-fa-subn-scr`): a gust
  // held the vehicle still against 0.4 m/s for 1.5 s, u wound up to
  // 0.55 m/s, and when the gust dropped the vehicle flew past its target at
  // 1 m/s and 0.75 m on, into an obstacle. With it u also decays instead of
  // integrating while a lost hold sends zero velocity (recover_hold): seed
  // 100 held for 2 s with the dead reckoning 0.9 m from its target, u wound
  // up to 0.6 m/s, and the relocalisation flew the vehicle at 0.94 m/s.
  bool wind_antiwindup = false;
  // Approach limit (session 23, opt-in: `amloc fly --approach-gain K`; 0:
  // off). The planner checks the straight trajectory up to its target, not
  // beyond, so the vehicle must not overshoot it: the command's component
  // toward the target (along n, the unit vector from the estimate to the
  // reference trajectory's end, distance d) is at most K d (m/s),
  //   v <- v - max(0, v.n - K d) n,
  // then clamped to max_command_speed. Why: a gust that holds the vehicle
  // back winds up the integral term; when the gust drops the vehicle comes
  // at its target at up to 0.9 m/s and goes on past it (random seed 100 of
  // session 22: 0.21 m past, into an obstacle). A command limit does not
  // remove the lead of a drone's onboard hold point (sim_link.h), which
  // moves the vehicle whatever is commanded: that is flight_damping's; with
  // both the test flight stops short of its target
  // (FlightLoop.FlightDampingAndTheApproachLimitStopAtTheTargetAfterAGust).
  double approach_gain = 0.0;
  // IMU consistency monitor (session 17, opt-in; 0 = off). From a visual fix
  // on, a second dead reckoning integrates the IMU alone (from the fused
  // state there, with its covariance: FixFilter's model without fixes). At
  // the first fix at least this many seconds later the fused position is
  // compared with it: within imu_consistency_sigmas times
  // sqrt(sigma_imu^2 + fix sigma^2) (norm of the 3-D difference against the
  // per-axis sigma) the monitor restarts from there; beyond, the visual
  // tracking is taken as wrong: the dead reckoning takes the IMU-only state
  // (and its covariance), the localizer drops its tracking
  // (Localizer::Invalidate: the next frame relocalises), and the loop is
  // lost (recovery), event "inconsistent", report imu_inconsistencies. A
  // pose from the localizer is then taken only within the same bound of the
  // dead reckoning (its sigma growing; report imu_rejected_fixes): a map
  // bent by the wrong tracking relocalises the vehicle where it was. An
  // in-frame relocalisation (the ORB front end's) does not restart the
  // monitors.
  // Why: the ORB front end can report good tracking while its pose stands
  // still as the vehicle climbs or flies backwards (lab_rich seeds 2 and 3
  // of session 17's ORB flights: into the ceiling and a wall), and the fix
  // filter follows the fixes, so a per-frame test of the fix against the
  // dead reckoning sees a few centimetres each time; over a window the IMU
  // alone keeps the climb.
  double imu_consistency_window_s = 0.0;
  double imu_consistency_sigmas = 3.0;
  // Safety filter on the command (flying and recovering): no velocity
  // component toward a cell that is not free (P > c_max) within the checked
  // ball's radius (vehicle + collision_margin_m) + brake_margin_m of its
  // centre (m, > -(vehicle + margin)). Default: the vehicle's own radius
  // (0.3 m); the planner's 0.35 m stalled flights whose targets lie at the
  // edge of the known free space (docs/online.md). It holds the
  // vehicle out of space the planner's ball must not touch when the
  // tracking lags, a gust pushes or the estimate jumps (docs/online.md,
  // "Collisions"). Off by default: even at the vehicle's own radius it
  // stalled the near-goal test flight after a link silence
  // (FlightLoop.ShortLinkSilenceHoldsThenResumes: 120 s without reaching the
  // goal, 80 s without the brake). With planner "naive" (the baseline
  // without perception awareness, which flies into unknown space by design)
  // only if brake_naive too.
  bool brake = false;
  bool brake_naive = false;
  // Gust damping while lost and holding (session 9, opt-in: `amloc fly
  // --hold-damping 1`; recover_hold and the hover after a timed-out
  // recovery, on the IMU dead reckoning): the
  // command cancels the fraction hold_damping (>= 0; 0: off) of what moved
  // the vehicle beyond the last command (dead-reckoned velocity minus that
  // command) beyond hold_damping_dead_band (m/s, >= 0), less its wash-out of
  // time constant hold_damping_washout_s (s, > 0), within max_speed and
  // max_vertical_speed (docs/online.md, "Localization recovery"). Without it the
  // simulated vehicle's own hold (sim_link.h) lets a 1 m/s gust push it up
  // to 0.5 m off: session 8's contact in random world 48. Off by default:
  // over a long hold the wash-out lags the dead reckoning's velocity drift
  // (an acceleration error a leaves a T) and the vehicle follows it: in the
  // 100 random worlds the lost holds of 10 s or more moved the vehicle 0.17 m
  // (median; 0.05 m without, max 0.67 m against 0.34 m), and with the
  // exploration memory up to 1.75 m, into an obstacle.
  double hold_damping = 0.0;
  double hold_damping_dead_band = 0.05;
  double hold_damping_washout_s = 4.0;
  // The wash-out starts at zero instead of at the disturbance of the hold's
  // first tick (session 14, opt-in: `amloc fly --hold-damping-from-zero`):
  // a gust that is already blowing when tracking is lost (the visual fixes
  // kept the velocity right up to then) is cancelled instead of washed out
  // with the dead reckoning's error at the loss.
  bool hold_damping_from_zero = false;
  // The dead band grows with what the dead reckoning's velocity is known to
  // (session 16, opt-in: `amloc fly --hold-damping-sigmas F`): at least F
  // times the fix filter's velocity standard deviation at the tick (per
  // axis; it grows with the time since the last fix and the bias's
  // uncertainty), so that a velocity the dead reckoning cannot tell from
  // its own error is not flown against. 0: the fixed dead band alone.
  double hold_damping_sigmas = 0.0;
  // Gust damping in flight (session 23, opt-in: `amloc fly --flight-damping
  // F`; 0: off): while flying and recovering toward a target (not in the
  // lost holds above), on the IMU dead reckoning, the command cancels the
  // fraction F of the disturbance d = v_DR - c_prev (world: the velocity
  // the vehicle made beyond the last command) beyond a dead band of
  // max(flight_damping_dead_band, flight_damping_sigmas x the fix filter's
  // velocity standard deviation), within max_speed (max_vertical_speed
  // vertically), the total within max_command_speed. No wash-out: with
  // tracking the fixes keep the dead reckoning's velocity, and a drone's
  // own hold makes d of a steady wind fade by itself (sim_link.h: d = w +
  // (p_h - p) / tau, and p_h - p -> -w tau). Why: the position loop (P and
  // the wind integral) answers a gust only once it has moved the vehicle;
  // a 1 m/s gust moved it 0.4-0.5 m off its straight path near obstacles
  // (random seeds 100, 172 of session 22), more than any margin.
  double flight_damping = 0.0;
  double flight_damping_dead_band = 0.05;  // m/s, >= 0
  double flight_damping_sigmas = 2.0;      // >= 0
  double brake_margin_m = -0.05;

  // Fusion of the visual fixes with the IMU dead reckoning (fix_filter.h):
  // the acceleration error model, and the position standard deviation of a
  // fix (m, > 0) when tracking is good / poor (few inliers). The known start
  // pose and the initialisation's keyframe count as good.
  FixFilterOptions dead_reckoning_filter;
  // Metric scale correction (our extension, session 15; scale_estimator.h;
  // opt-in: `amloc fly --scale-estimation`): the map's scale, which the
  // initialisation's dead-reckoned baseline sets, is estimated from the IMU
  // over the flight (the velocity changes the good-tracking fixes show
  // against those the accelerometer measures), and when the estimate asks
  // for it (ScaleEstimatorOptions: enough windows, precise, off by more than
  // the threshold) the map is scaled by 1 / lambda about the start camera
  // centre, with everything the loop holds in its frame (the dead
  // reckoning, the reference, the remembered poses) and the OctoMap rebuilt
  // from the scaled map; then the loop plans. Only with IMU dead reckoning;
  // not during a final approach or a recovery.
  bool scale_estimation = false;
  ScaleEstimatorOptions scale;
  double fix_sigma_good_m = 0.02;
  double fix_sigma_poor_m = 0.1;
  // Fix sigmas from the tracker (session 18, opt-in; `amloc fly
  // --fix-sigma-from-tracker`): where the localizer reports the centre's
  // covariance from the image alone (FeatureTrackResult::has_covariance;
  // both back ends do), a fix's sigma is sqrt(s0^2 + lambda_max), s0 the state's
  // fix_sigma_good_m / fix_sigma_poor_m (what the tracker's covariance
  // leaves out: the map's own error) and lambda_max the covariance's largest
  // eigenvalue (its worst direction: the fix filter is isotropic). Why: on a
  // one-wall map the ORB tracker trades rotation for sideways translation,
  // and its 0.1-0.3 m jumps entered the filter at 0.02 m (session 17).
  // The IMU consistency monitor uses the same sigma.
  bool fix_sigma_from_tracker = false;
  // Navdata (session 18, opt-in; `amloc fly --navdata velocity,altitude`):
  // the link's own velocity (body x, y: a downward optical flow) and
  // altitude (above the start: a barometer) samples (DroneLink::PollNavdata;
  // the simulator's sim/navdata.h) are Kalman updates of the fix filter
  // (fix_filter.h: the velocity of the x and y axes, the position of z)
  // and of the dead reckoning, as a visual fix is, between and beside the
  // visual fixes and while lost. Samples wait navdata_delay_s (or until a
  // frame captured after them is processed), so that a frame's fix, whose
  // capture is older than its arrival, comes in time order; a sample older
  // than the filter's last update is dropped (report navdata_stale). Why:
  // the ORB front end's failures of session 17 are an estimate standing
  // still at a constant velocity, which the IMU cannot see and a velocity or
  // an altitude can; the paper's AR.Drone 2.0 sends both.
  bool navdata_velocity = false;
  bool navdata_altitude = false;
  double navdata_velocity_sigma_mps = 0.1;  // > 0; the simulator's noise is 0.05
  double navdata_altitude_sigma_m = 0.1;    // > 0; the simulator's noise is 0.05
  double navdata_delay_s = 0.3;             // >= 0
  // The navdata also holds the map (session 19, opt-in; `amloc fly
  // --navdata-map altitude|velocity,altitude`; independent of
  // navdata_velocity / _altitude): the altitude, and the velocity
  // integrated on the estimated yaw (navdata_odometry.h), give each frame a vision-free camera centre, which
  // a new keyframe keeps; the back ends' local BAs add each keyframe's height
  // (navdata_altitude_sigma_m) and, with the velocity, the displacement
  // between consecutive keyframes (random walk navdata_map_sigma m/sqrt(s)
  // per horizontal axis, 0.01 m at each end) as centre priors. Why: an ORB
  // fix's error is the map's (session 18), and the map's drift and scale are
  // what the navdata sees and the images do not.
  bool navdata_map_velocity = false;
  bool navdata_map_altitude = false;
  double navdata_map_sigma = 0.03;  // m/sqrt(s), > 0

  // Recovery and link silence.
  // While lost, the path toward the recovery keyframe is checked against
  // the OctoMap with the vehicle's ball (radius + margin) grown by
  // recovery_sigma_factor times the dead-reckoned position's standard
  // deviation (fix_filter, at the time the path ends), at the start and
  // every recovery_check_period_s; a path that is not free (C > c_max) is
  // replaced by the one to the nearest keyframe whose path is, else the
  // vehicle stops and holds with zero velocity, turning toward the target's
  // yaw (docs/online.md).
  // recovery_sigma_factor 0: the ball of the other checks. (IMU dead
  // reckoning only; on odometry the ball is not grown.)
  // recovery_retreat (our addition, session 8): before holding, retreat
  // along the trajectory being flown when tracking was lost, back toward its
  // start (the pose at planning time, where tracking was not lost), as far
  // as the straight path there keeps C <= c_max on the current OctoMap for
  // the ball the trajectory was planned with (its own check at planning
  // time, not grown: the vehicle has just flown it), if that is at least
  // recovery_retreat_min_m. Any recovery target reached while still lost is
  // then held with zero velocity (not the dead-reckoned position).
  double recovery_sigma_factor = 2.0;
  bool recovery_retreat = true;
  double recovery_retreat_min_m = 0.15;
  double recovery_check_period_s = 0.5;
  // recovery_turn (our addition, session 21, off by default): while lost and
  // holding (recover_hold, a recovery target reached while still lost, the
  // hover after a timed-out recovery), once recovery_turn_delay_s have
  // passed, turn in place through recovery_turn_yaws yaws evenly spaced from
  // the yaw held (that one last), best first by the localization quality Q
  // of the camera there on the current map; dwell recovery_turn_dwell_s at
  // each (within recovery_turn_tolerance_rad); after the last, the sweep
  // starts again. Needs collision_at_body (a turn then does not move the
  // collision ball). Why: the vehicle used to hold where it lost tracking
  // until it landed, facing the view that had lost it (a barren wall, a near
  // obstacle hiding the map). The delay outlasts the simulator's occlusions
  // (0.2-2 s), after which holding relocalises by itself; a first version
  // turned after 1 s, and that turn's first tenths of a radian changed the
  // rest of flights that would have relocalised anyway.
  bool recovery_turn = false;
  int recovery_turn_yaws = 8;              // >= 2
  double recovery_turn_dwell_s = 1.5;      // > 0
  double recovery_turn_delay_s = 2.5;      // >= 0
  double recovery_turn_tolerance_rad = 0.1;
  double recovery_timeout_s = 10.0;
  double lost_land_timeout_s = 30.0;
  double silence_hold_s = 0.5;
  double silence_land_s = 30.0;

  // Output (empty: nothing written). Snapshots every this many keyframes.
  std::string output_dir;
  // Provenance, copied to report.json's `command_line` (the CLI's options as
  // given, a preset's included; "" for a program that sets none).
  std::string command_line;
  int snapshot_every = 5;
  // Sleep so that link time follows the wall clock (simulated links).
  bool realtime = false;
  bool progress = false;
  // "" if fine.
  std::string Check() const;
};

// The occupancy options a flight uses: occupancy.vehicle_radius grown by
// collision_margin_m for every check; the keyframe free ball (the space the
// vehicle filled at a keyframe) at least that checked radius, so a keyframe
// pose is never unsafe by the shell the margin adds (without it, a pose at the
// edge of the initial free cuboid, where the ORB front end's longer
// initialisation manoeuvre ends in `lab`, had C = 0.5 at every keyframe and the
// flight hovered for good); with collision_at_body, centred on the body origin.
OccupancyOptions FlightOccupancyOptions(const FlightOptions& options);

// One row of ticks.csv.
struct TickRecord {
  double time = 0.0;
  std::string phase;  // takeoff, settle, init, fly, recover, hover, hold, land, done
  std::string mode;   // planner mode or the phase's behaviour
  bool has_truth = false;
  Eigen::Vector3d true_position = Eigen::Vector3d::Zero();
  double true_yaw = 0.0;
  bool has_estimate = false;
  Eigen::Vector3d est_position = Eigen::Vector3d::Zero();
  double est_yaw = 0.0;
  Eigen::Vector3d target_position = Eigen::Vector3d::Zero();
  double target_yaw = 0.0;
  VelocityCommand command;
  double quality = -1.0, likelihood = -1.0, collision = -1.0;
  std::string tracking;  // not_initialised, good, poor, lost
  int found = 0, attempted = 0;
  std::string link;      // up, silent, down
  int goal_index = 0;
  size_t keyframes = 0, points = 0;
  uint64_t collisions = 0;
  // The position sigma (m) of the visual fix the frame of this tick gave
  // (FlightOptions::fix_sigma_*), NaN if none.
  double fix_sigma = std::numeric_limits<double>::quiet_NaN();
};

struct PlanRecord {
  double time = 0.0;
  std::string trigger;
  std::string mode, status, reason;
  Eigen::Vector3d target_position = Eigen::Vector3d::Zero();
  double target_yaw = 0.0;
  double quality = 0.0, likelihood = 0.0, collision = 0.0, goal_distance = 0.0;
  double current_quality = 0.0, current_collision = 0.0;
  double ms = 0.0;
};

struct FlightEvent {
  double time = 0.0;
  std::string kind;
  std::string message;
};

struct FlightReport {
  bool success = false;
  std::string end_reason;
  std::string command_line;  // FlightOptions::command_line
  std::string link;
  std::string localizer;
  std::string planner;
  double goal_tolerance_m = 0.0;
  double goal_yaw_tolerance_rad = 0.0;
  size_t goals_total = 0;
  size_t goals_reached = 0;
  std::vector<double> goal_times_s;  // time to reach each reached goal (s, since the previous)
  // Simulator only: per reached goal, the distance (m) of the true body
  // position from the goal's position when the loop declared it reached
  // (it does so on the estimate), and the true yaw's error (rad, absolute).
  // Empty without ground truth.
  std::vector<double> goal_true_errors_m;
  std::vector<double> goal_true_yaw_errors_rad;
  // With the simulator's world: per goal received (in order), the world's
  // landmarks in the forward camera's view at the goal's body pose (in the
  // image, in front, not occluded; no recognition draws): what any map could
  // hold there. Goals with fewer than about 40 were rarely reached
  // (docs/flight-experiments.md, "Session 14"). Empty without a world.
  std::vector<int64_t> goal_view_landmarks;
  uint64_t collisions = 0;
  int64_t localization_losses = 0;
  // Losses declared by the IMU consistency monitor (among the losses).
  int64_t imu_inconsistencies = 0;
  // Poses the localizer gave while so lost that disagreed with the dead
  // reckoning and were not taken.
  int64_t imu_rejected_fixes = 0;
  // Navdata samples taken into the fix filter, and dropped as older than
  // its last update (FlightOptions::navdata_*).
  int64_t navdata_updates = 0;
  int64_t navdata_stale = 0;
  // Frames tracked with a navdata odometry (FlightOptions::navdata_map_*).
  int64_t navdata_map_frames = 0;
  int64_t recoveries = 0;             // recovery phases entered
  int64_t recoveries_successful = 0;  // relocalised within the recovery
  int64_t relocalisations = 0;
  int64_t exploration_entries = 0;
  std::map<std::string, int64_t> mode_entries;
  std::map<std::string, double> mode_time_s;
  int64_t planner_cycles = 0;
  // Planning cycles whose pose came from the narrow margin
  // (FlightOptions::narrow_collision_margin_m).
  int64_t narrow_margin_plans = 0;
  // Planning cycles whose exploration was goal-space exploration
  // (PlannerOptions::goal_space_exploration).
  int64_t goal_space_plans = 0;
  // Exploration plans whose destination is the wider grid's
  // (PlannerOptions::exploration_reach).
  int64_t wide_exploration_plans = 0;
  // Final approaches on tracking started (FlightOptions::
  // final_approach_on_tracking) and those that ended with the goal reached.
  int64_t final_approaches = 0;
  int64_t final_approaches_completed = 0;
  // Recoveries that retreated along the flown trajectory
  // (FlightOptions::recovery_retreat).
  int64_t recovery_retreats = 0;
  // Yaws turned to while lost and holding (FlightOptions::recovery_turn).
  int64_t recovery_turns = 0;
  // Ticks whose command the gust damping in flight changed (flight_damping),
  // and the mean size of its change then (m/s).
  int64_t flight_damping_ticks = 0;
  double flight_damping_mean_mps = 0.0;
  int64_t link_silences = 0;
  double link_silence_s = 0.0;
  bool initialised = false;
  double init_time_s = -1.0;
  // The dead-reckoned distance between the two initialisation keyframes
  // (the metric scale of the map), and the source of the dead reckoning
  // ("imu" or "odometry").
  std::optional<double> init_baseline_m;
  // The dead reckoning's velocity at the first keyframe (m/s): zero at rest,
  // or the IMU's since the start when the rest test rejected rest
  // (FlightOptions::start_rest_sigmas).
  Eigen::Vector3d init_start_velocity = Eigen::Vector3d::Zero();
  std::string dead_reckoning;
  // The accelerometer bias estimate at the end (body frame, m/s^2;
  // FixFilterOptions::estimate_accel_bias; zero without it or on odometry).
  Eigen::Vector3d accel_bias_estimate = Eigen::Vector3d::Zero();
  // The IMU's scale estimate at the end (FlightOptions::scale_estimation:
  // lambda, map units per metre in the map's current units, with its
  // standard deviation and windows; unset without it or before two
  // windows), the corrections applied, and their product (the factor the
  // map was scaled by in all).
  std::optional<double> scale_lambda, scale_sigma;
  int64_t scale_windows = 0;
  int64_t scale_corrections = 0;
  double scale_applied = 1.0;
  bool landed = false;
  double duration_s = 0.0;   // link time
  double wall_time_s = 0.0;
  size_t map_keyframes = 0, map_points = 0;
  std::optional<double> map_wall_rms_m;
  std::optional<double> map_wall_rms_unaligned_m;
  // The same aligned distances, robustly: their median, and the share of
  // points more than kMapWallFarM from every surface (an ORB map's few
  // points triangulated from almost no parallax, metres to kilometres out,
  // decide its RMS).
  std::optional<double> map_wall_median_m;
  std::optional<double> map_wall_far_share;
  std::optional<double> position_rmse_m;  // estimate vs truth over the ticks
  std::optional<double> position_max_error_m;
  LocalizerStats localizer_stats;
  int64_t frames_received = 0, frames_processed = 0, frames_late = 0;
  int64_t snapshots_written = 0;
  // OccupancyOptions::view_carving: cell updates the keyframes' views made
  // (0 when off).
  int64_t view_carved_cells = 0;
  std::vector<FlightEvent> events;
};

// RMS distance (m) of the map's points to the nearest world surface after
// aligning the keyframe centres to their true positions (similarity,
// Umeyama); nullopt without points, with fewer than 3 keyframes with a true
// centre, or when those centres lie on a line (the second principal
// standard deviation below 5 cm: the rotation about it is free). With
// aligned = false the points are taken as they are (the flight's world
// frame is the true one by construction).
std::optional<double> MapWallRms(const Map& map,
                                 const std::map<keyframe_t, Eigen::Vector3d>& true_centres,
                                 const sim::World& world, bool aligned = true);

// The distances of MapWallRms summarised: RMS, median, and the share of
// points farther than kMapWallFarM from every surface. Same nullopt cases.
inline constexpr double kMapWallFarM = 0.5;
struct MapWallStats {
  double rms = 0.0, median = 0.0, far_share = 0.0;
};
std::optional<MapWallStats> MapWallDistances(
    const Map& map, const std::map<keyframe_t, Eigen::Vector3d>& true_centres,
    const sim::World& world, bool aligned = true);

// The report as JSON text (the fields above; null for absent optionals).
std::string FlightReportJson(const FlightReport& report);

class FlightLoop {
 public:
  // `link` must outlive the loop. `world` (optional) is the simulator's,
  // for the evaluation (map against walls, the plot's walls).
  FlightLoop(DroneLink* link, const FlightOptions& options, const sim::World* world = nullptr);
  ~FlightLoop();

  FlightReport Run(const std::vector<Goal>& goals);

  // Hooks.
  void RequestStop();
  void EmergencyStop();
  void SetPaused(bool paused);
  void TakeOver(const VelocityCommand& command);
  void ReleaseTakeOver();
  // Appends a goal to the list being flown (taken at the next tick; a goal
  // that arrives after the last one was reached and the landing began is
  // not flown).
  void AddGoal(const Goal& goal);
  // Called after every tick (tests, progress).
  std::function<void(const TickRecord&)> on_tick;

  const std::vector<TickRecord>& ticks() const { return ticks_; }
  const std::vector<PlanRecord>& plans() const { return plans_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<TickRecord> ticks_;
  std::vector<PlanRecord> plans_;
  std::atomic<bool> stop_{false}, estop_{false}, paused_{false}, takeover_{false};
  std::mutex takeover_mutex_;
  VelocityCommand takeover_command_;
  std::vector<Goal> pending_goals_;  // guarded by takeover_mutex_
};

// Writes ticks.csv (TickRecord columns, docs/online.md).
void WriteTicksCsv(const std::string& path, const std::vector<TickRecord>& ticks);

}  // namespace amloc::online
