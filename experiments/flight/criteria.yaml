# The issue's baselines flown with the recommended flight loop (session 25).
#
# experiments.yaml compares the D/E/T-optimal criteria with the paper's Q
# inside the paper's planner at q_min 0.35, where most flights of every
# quality source hover or time out (notebooks-data/flight/baselines.md), so
# the comparison says little about the criteria. Here every planner but the
# naive one is `amloc fly --preset recommended` (docs/online.md, "Presets")
# and only the quality source differs: the paper's Q (rec) or the calibrated
# score of the pose's Fisher information (rec-d-opt, rec-e-opt, rec-t-opt;
# docs/planning.md, "Baseline quality sources"). The score maps each
# criterion onto Q's scale with the same fitted log-odds per unit, so the
# preset's q_min 0.20 and q_improve 0.25 mean the same for every source.
# naive flies straight to the goal (no perception awareness).
#
#   /usr/bin/python3 experiments/flight/run.py --definition experiments/flight/criteria.yaml -o OUT -j 2
#   /usr/bin/python3 experiments/flight/collect.py -o OUT
#
# Results: notebooks-data/flight/recommended/ (docs/flight-experiments.md,
# "Session 25").
common_args: [--slam, features]
variants:
  rec: [--preset, recommended]
  rec-d-opt: [--preset, recommended, --quality-source, d-opt]
  rec-e-opt: [--preset, recommended, --quality-source, e-opt]
  rec-t-opt: [--preset, recommended, --quality-source, t-opt]
  # The same with each criterion calibrated to the simulator's SLAM
  # (calibrate_criteria.py on the naive flights below: the h_0 at which the
  # criterion's score lines up with Q at both ROC-optimal thresholds;
  # notebooks-data/flight/recommended/criteria_calibration.json).
  rec-d-opt-sim: [--preset, recommended, --quality-source, d-opt, --criterion-threshold, 78.1238]
  rec-e-opt-sim: [--preset, recommended, --quality-source, e-opt, --criterion-threshold, 10.0177]
  rec-t-opt-sim: [--preset, recommended, --quality-source, t-opt, --criterion-threshold, 9.4460]
  # The simulator-calibrated D-opt or the paper's Q, whichever scores a pose
  # higher (`--or-paper-quality`): Q's partial credit for the sparse views
  # of the plain lab, where D-opt scores 0, and D-opt's scores elsewhere.
  rec-d-opt-sim-or: [--preset, recommended, --quality-source, d-opt, --criterion-threshold, 78.1238, --or-paper-quality]
  naive: [--planner, naive]
  # The naive planner logging a criterion's score per tick instead of Q (the
  # same flight, tick for tick: the naive planner uses neither): the samples
  # of the criteria's calibration to the simulator (calibrate_qmin.py
  # --variant naive-d-opt ...).
  naive-d-opt: [--planner, naive, --quality-source, d-opt]
  naive-e-opt: [--planner, naive, --quality-source, e-opt]
  naive-t-opt: [--planner, naive, --quality-source, t-opt]
experiments:
  # Sec. VI-D, the 360 degree turn in the barely textured lab (20 seeds).
  lab360:
    world: lab
    goals: ../../datasets/goals/lab_360.csv
    seeds: {from: 1, to: 20}
    variants: [rec, rec-d-opt, rec-e-opt, rec-t-opt, rec-d-opt-sim, rec-e-opt-sim, rec-t-opt-sim, rec-d-opt-sim-or, naive, naive-d-opt, naive-e-opt, naive-t-opt]
    args: [--max-duration, 600, --no-plots]
  lab360_rich:
    world: lab_rich
    world_file: ../../datasets/worlds/lab_rich.yaml
    goals: ../../datasets/goals/lab_360.csv
    seeds: {from: 1, to: 10}
    variants: [rec, rec-d-opt, rec-e-opt, rec-t-opt, rec-d-opt-sim, rec-e-opt-sim, rec-t-opt-sim, rec-d-opt-sim-or, naive, naive-d-opt, naive-e-opt, naive-t-opt]
    args: [--max-duration, 600, --no-plots]
  # Sec. VI-E, the multi-level flight (initial free cuboid 1.2 x 1.6 x 2 m).
  stairs:
    world: stairs
    goals: ../../datasets/goals/stairs_upper.csv
    seeds: {from: 1, to: 6}
    variants: [rec, rec-d-opt, rec-e-opt, rec-t-opt, rec-d-opt-sim, rec-e-opt-sim, rec-t-opt-sim, rec-d-opt-sim-or, naive, naive-d-opt, naive-e-opt, naive-t-opt]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]
  stairs_low:
    world: stairs
    goals: ../../datasets/goals/stairs_upper_low.csv
    seeds: {from: 1, to: 6}
    variants: [rec, rec-d-opt, rec-e-opt, rec-t-opt, rec-d-opt-sim, rec-e-opt-sim, rec-t-opt-sim, rec-d-opt-sim-or, naive, naive-d-opt, naive-e-opt, naive-t-opt]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]
  stairs_rich:
    world: stairs_rich
    world_file: ../../datasets/worlds/stairs_rich.yaml
    goals: ../../datasets/goals/stairs_upper.csv
    seeds: {from: 1, to: 6}
    variants: [rec, rec-d-opt, rec-e-opt, rec-t-opt, rec-d-opt-sim, rec-e-opt-sim, rec-t-opt-sim, rec-d-opt-sim-or, naive, naive-d-opt, naive-e-opt, naive-t-opt]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]
  # 100 seeded random rooms with every fault on; every snapshot re-read.
  robustness:
    world: random
    goals: auto
    seeds: {from: 1, to: 100}
    variants: [rec, rec-d-opt, rec-e-opt, rec-t-opt, rec-d-opt-sim, rec-e-opt-sim, rec-t-opt-sim, rec-d-opt-sim-or, naive]
    args: [--faults, all-on, --max-duration, 300, --no-plots]
    check_snapshots: true
  # Random worlds 101-500 for the simulator-calibrated D-opt (session 25);
  # rec's flights there are session 23's `-fd-sc` (the same options; its
  # 1-100 flights here are those flights, tick for tick).
  robustness_more:
    world: random
    goals: auto
    seeds: {from: 101, to: 500}
    variants: [rec-d-opt-sim, rec-d-opt-sim-or]
    args: [--faults, all-on, --max-duration, 300, --no-plots]
quick:
  stairs: {seeds: [1], variants: [rec, naive], args: [--free-size, "1.2,1.6,2", --max-duration, 300, --no-plots]}
  robustness: {seeds: [1, 2], variants: [rec, rec-d-opt], args: [--faults, all-on, --max-duration, 120, --no-plots]}
