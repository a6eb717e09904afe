# The flight experiments of issue 9 (paper Sec. VI-D, VI-E and the baselines,
# robustness and determinism checks). Read by run.py, summarised by collect.py.
#
#   /usr/bin/python3 experiments/flight/run.py            # everything, resumable
#   /usr/bin/python3 experiments/flight/run.py --quick    # smoke run
#   /usr/bin/python3 experiments/flight/collect.py        # tables, summary, plots
#
# Each run is one `amloc fly` call:
#   amloc fly --world W --goals G --seed S <common_args> <experiment args>
#             <variant args> -o RUN_DIR
# `goals` is a CSV path relative to this file, or `auto` (random worlds: a goal
# chosen by goals.py from the world's geometry, written next to the run).
# Seeds: a list, or {from: A, to: B} (inclusive).

common_args: [--slam, features]

# The planner variants of the baseline table (the first is the paper's).
# `paper` is the paper's planner with the paper's thresholds (q_min 0.35,
# q_improve 0.4) and amloc fly's flight extensions (docs/planning.md, "Flight
# extensions"); `paper-rules` drops the two tie-break extensions (goal-yaw
# tie-break, new-keyframe exploration); `paper-q` has q_min / q_improve
# calibrated to the simulator's feature SLAM by calibrate_qmin.py from the
# naive flights' tracking (notebooks-data/flight/qmin_calibration.json): the
# ROC-optimal Q threshold was 0.191 in session 4's first batch, 0.106-0.164
# in sessions 5-8 and 0.139 in the committed one (session 9; it falls in a
# gap of the data between Q = 0.10 and 0.15); 0.20 is the conservative end; q_improve = q_min + 0.05 as in the
# paper (docs/flight-experiments.md).
# The session-4 batch ran with a binary (c5718a0) in which new-keyframe
# exploration was amloc fly's default; it is opt-in now, so the variants that
# had it say so.
variants:
  paper: [--planner, paper, --new-keyframe-exploration]
  paper-rules: [--planner, paper, --paper-rules]
  paper-q: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25]
  # paper-q with session 6's collision margin, 0.05 m (targets and
  # trajectories planned with a 0.35 m ball, no narrow-margin fallback)
  # instead of the default 0.10 m with the 0.05 m fallback (session 7:
  # docs/flight-experiments.md).
  paper-q-m05: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --collision-margin, 0.05]
  # paper-q with the final approach on tracking (session 10, `amloc fly
  # --final-approach`): near the goal, when the predicted Q stops the planner
  # short of the goal's pose (its yaw, or the last 0.5 m on a path the map
  # has free), fly it while tracking stays good instead of exploring.
  paper-q-fa: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach]
  # paper-q-fa with goal-space exploration (session 11, `amloc fly
  # --goal-space-exploration`): within 1 m of the goal, when goal striving has
  # no candidate and the goal's own collision ball touches unknown cells,
  # exploration aims at the map points behind those cells.
  paper-q-fa-gs: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --goal-space-exploration]
  # paper-q-fa with sub-cell free evidence in the narrow-margin cycle
  # (session 13, `amloc fly --free-subcells-narrow`): the narrow ball (0.35 m)
  # must also keep out of the sub-cells of free cells that no ray verified
  # next to unknown or occupied cells (docs/planning.md, "Occupancy").
  paper-q-fa-subn: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow]
  # paper-q-fa-subn with the map's metric scale estimated from the IMU and
  # the map corrected when it is off (session 15, `amloc fly
  # --scale-estimation`; docs/online.md, "Metric scale").
  paper-q-fa-subn-sc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --scale-estimation]
  naive: [--planner, naive]
  d-opt: [--planner, paper, --new-keyframe-exploration, --quality-source, d-opt]
  e-opt: [--planner, paper, --new-keyframe-exploration, --quality-source, e-opt]
  t-opt: [--planner, paper, --new-keyframe-exploration, --quality-source, t-opt]

experiments:
  # Sec. VI-D: turn 360 degrees in place in the barely textured lab, in four
  # 90 degree steps. Paper: completed, 5 strategic-exploration entries.
  lab360:
    world: lab
    goals: ../../datasets/goals/lab_360.csv
    seeds: [1, 2, 3]
    variants: [paper, paper-rules, paper-q, paper-q-fa, paper-q-fa-gs, paper-q-fa-subn, paper-q-fa-subn-sc, naive, d-opt, e-opt, t-opt]
    args: [--max-duration, 600]

  # Sensitivity to texture: the same turn in the lab with four times the
  # marks per m^2 on its walls and floor (datasets/worlds/lab_rich.yaml). In
  # `lab` the first goal's view (yaw 90 deg at the start) holds 20 landmarks
  # and no planner that keeps Q >= q_min turns there (session 4: 0 of 3 with
  # every planner); here it holds 99 (added in session 5).
  lab360_rich:
    world: lab_rich
    world_file: ../../datasets/worlds/lab_rich.yaml
    goals: ../../datasets/goals/lab_360.csv
    seeds: [1, 2, 3]
    variants: [paper, paper-q, paper-q-fa, paper-q-fa-gs, paper-q-fa-subn, paper-q-fa-subn-sc, naive, d-opt, e-opt, t-opt]
    args: [--max-duration, 600]

  # Sec. VI-E: from the lower level up the stairs to the upper level, initial
  # free cuboid 1.2 x 1.6 x 2 m. Paper (6 flights): 187.3 +- 68.7 s to the
  # goal, 1.33 +- 1.03 exploration entries, no collision, no loss.
  stairs:
    world: stairs
    goals: ../../datasets/goals/stairs_upper.csv
    seeds: {from: 1, to: 6}
    variants: [paper, paper-rules, paper-q, paper-q-fa, paper-q-fa-gs, paper-q-fa-subn, paper-q-fa-subn-sc, naive, d-opt, e-opt, t-opt]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600]

  # Sensitivity to texture: the same stairs with four times the marks per m^2
  # on every textured surface (datasets/worlds/stairs_rich.yaml). The free
  # space the planner may fly through is carved by keyframe-to-point rays, so
  # it grows with the texture (docs/flight-experiments.md).
  stairs_rich:
    world: stairs_rich
    world_file: ../../datasets/worlds/stairs_rich.yaml
    goals: ../../datasets/goals/stairs_upper.csv
    seeds: {from: 1, to: 6}
    variants: [paper, paper-q, paper-q-fa, paper-q-fa-gs, paper-q-fa-subn, paper-q-fa-subn-sc, paper-q-m05, naive, d-opt, e-opt, t-opt]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600]

  # The stairs with the goal 0.7 m instead of 1.2 m above the upper level
  # (7.5, 0, 2.2). Added after the stairs batch of 2026-12-19: there the
  # vehicle came within 0.40-0.47 m of the 2.7 m goal, but the space above
  # z = 2.4 m around it was never observed free (the forward camera's rays
  # rise at most 17.8 deg), so the goal's 0.3 m ball could never be safe.
  stairs_low:
    world: stairs
    goals: ../../datasets/goals/stairs_upper_low.csv
    seeds: {from: 1, to: 6}
    variants: [paper, paper-q, paper-q-fa, paper-q-fa-gs, paper-q-fa-subn, paper-q-fa-subn-sc, paper-q-m05, naive, d-opt, e-opt, t-opt]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600]

  # paper-q first: with the paper's q_min 0.35 most flights time out (session
  # 4: 4 of 100; docs/flight-experiments.md, "Timeouts in the random worlds").
  # 100 seeded random rooms with every fault on (dropped frames, link lags up
  # to 20 s, latency, occlusions, gusts); every snapshot re-read afterwards.
  robustness:
    world: random
    goals: auto
    seeds: {from: 1, to: 100}
    variants: [paper-q, paper-q-fa, paper-q-fa-gs, paper-q-fa-subn, paper-q-fa-subn-sc, paper-q-m05, paper]
    args: [--faults, all-on, --max-duration, 300, --no-plots]
    check_snapshots: true

  # One seed twice: report and logs must be identical.
  determinism:
    world: lab
    goals: ../../datasets/goals/lab_360.csv
    seeds: [7]
    variants: [paper]
    repeat: 2
    args: [--max-duration, 300]

# --quick: one seed per experiment, shorter flights, the paper planner only
# (plus naive in stairs), 3 random worlds.
quick:
  lab360: {seeds: [1], variants: [paper], args: [--max-duration, 200]}
  stairs: {seeds: [1], variants: [paper, naive], args: [--free-size, "1.2,1.6,2", --max-duration, 300]}
  robustness: {seeds: [1, 2, 3], args: [--faults, all-on, --max-duration, 200, --no-plots]}
  determinism: {args: [--max-duration, 60]}
