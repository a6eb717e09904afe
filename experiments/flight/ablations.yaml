# Ablations of the flight experiments, kept apart from experiments.yaml so
# that the main batch stays what the docs describe. Same format (run.py's
# --definition); results in their own folder:
#
#   /usr/bin/python3 experiments/flight/run.py --definition experiments/flight/ablations.yaml \
#       -o notebooks-data/flight-ablations
#   /usr/bin/python3 experiments/flight/collect.py -o notebooks-data/flight-ablations
#
# stairs_low_24: stairs_low (experiments.yaml) with 24 seeds instead of 6, to
# tell whether its drop from 4 of 6 (session 5) to 1-2 of 6 (sessions 6-7)
# is a change of the flight loop or the spread of six flights, and which of
# session 6's changes matter: the IMU pose prior of the feature SLAM
# (paper-q-nomp turns it off) and the avoidance trigger on the vehicle's own
# ball (paper-q-trig10: the trigger ball with the 0.10 m margin, as before
# session 6); paper-q-m05 is session 6's collision margin (0.05 m, no
# narrow-margin cycle).
#
# robustness: the 100 random worlds of experiments.yaml (every fault on) with
# the loss memory (paper-q-lm, `amloc fly --loss-memory`), to compare with
# experiments.yaml's paper-q on the same seeds; without the snapshot check.
# paper-q-em (session 9, `amloc fly --exploration-memory`): the same with
# the exploration memory, which the demo flight uses since session 9. The
# two variants ran with different binaries (paper-q-lm: session 8's 1fded06;
# paper-q-em: session 9's, with the accelerometer bias estimate and the
# lost-hold gust damping), each to compare with its own session's paper-q.
# paper-q-fa-lm and paper-q-fa-em (session 10): experiments.yaml's
# paper-q-fa (the final approach on tracking) with the loss memory or the
# exploration memory as well, to compare with paper-q-fa.
# paper-q-fa-gs25, paper-q-fa-gsc10, paper-q-fa-gsc (session 11): goal-space
# exploration (`amloc fly --goal-space-exploration`, experiments.yaml's
# paper-q-fa-gs: the goal's ball, within 1 m) within 2.5 m of the goal, with
# the unknown cells of the whole straight line to the goal
# (--goal-space-corridor) within 1 m, and both.
# paper-q-fa-res05 (session 12): experiments.yaml's paper-q-fa with OctoMap
# cells of 0.05 m instead of 0.1 m (`amloc fly --resolution 0.05`): the
# contacts of sessions 11's paper-q variants graze box edges whose straddling
# cells rays or keyframe free balls carved free.
# paper-q-fa-m15 (session 12): paper-q-fa with a collision margin of 0.15 m
# (`--collision-margin 0.15`; the narrow-margin cycle keeps 0.05 m): a cell
# straddling an obstacle's face that a grazing ray carved free lets the 0.4
# m ball reach to 0.3 m of the face with a 0.1 m margin, i.e. to contact with
# no estimate error left; 0.15 m leaves 5 cm.
# paper-q-fa-sub, paper-q-fa-subt, paper-q-fa-subn (session 13): paper-q-fa
# with sub-cell free evidence (docs/planning.md, "Occupancy") in every
# collision check (`--free-subcells`), at the candidate and current poses
# only (`--free-subcells-targets`), or in the narrow-margin cycle only
# (`--free-subcells-narrow`; experiments.yaml's paper-q-fa-subn).
# robustness_more (session 13): random worlds 101-500, paper-q-fa against
# paper-q-fa-subn, to count contacts over more than 100 flights.
# paper-q-fa-subn-hdz (session 14, random worlds 1-500): paper-q-fa-subn with
# the gust damping of lost holds (`--hold-damping 1`), its wash-out of 2 s
# instead of 4 s (`--hold-damping-washout 2`) started at zero
# (`--hold-damping-from-zero`): two of paper-q-fa-subn's three contacts in
# worlds 1-500 happened in lost holds, pushed by gusts.
# paper-q-fa-subn-sc (session 15): paper-q-fa-subn with the metric scale
# estimated from the IMU and the map corrected (`--scale-estimation`);
# paper-q-fa-subn-scf: the same correcting sooner (after 10 windows instead of
# 30, at a relative standard deviation of 1.5 % instead of 1 %).
# paper-q-fa-subn-scr (session 16): -sc, and a large correction need not be
# known to 1 %: a standard deviation up to a quarter of |lambda - 1| is
# enough too (`--scale-max-sigma-per-correction 0.25`).
# paper-q-fa-subn-hdzc (session 16): -hdz with the damping's dead band at
# least 2 standard deviations of the dead reckoning's velocity
# (`--hold-damping-sigmas 2`).
# paper-q-fa-subn-aw (session 16): paper-q-fa-subn with the wind integral's
# anti-windup (`--wind-antiwindup`).
# paper-q-fa-subn-all (session 16): the three remedies of the contacts'
# mechanisms together: -sc (the map's scale), -hdzc (gusts in lost holds)
# and -aw (the wind integral after a gust).
# paper-q-fa-subn-rk (session 20): paper-q-fa-subn with one more final
# approach each time the map has grown by 2 keyframes since the last
# (`--final-approach-retry-keyframes 2`): the three a goal has are spent
# in the first seconds of the plain lab's turn. Session 20 also fixed the
# final approach at the goal's position (every --final-approach variant).
# paper-q-fa-subn-rkr (session 20): -rk, and an approach starts and goes on
# with fewer than 30 points found if they are 40 % of those the tracker
# attempted and at least 10, while exploration offers less than one new
# point (`--final-approach-min-ratio 0.4`); -rkrb: and the body at the
# goal's position is the position reached (`--final-approach-body-position`).
# Flown in session 14 and then removed with their options (no effect on the
# random worlds 1-100; docs/flight-experiments.md, "Session 14"):
# paper-q-fa-subn-te (`--turn-exploration`), paper-q-fa-subn-ek
# (`--exploration-keyframes`) and paper-q-fa-subn-tk (both), in the
# robustness experiment; the binary of commit 9c89e1d has the options.
#
# docs/flight-experiments.md has the results.

common_args: [--slam, features]

variants:
  paper-q: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25]
  paper-q-m05: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --collision-margin, 0.05]
  paper-q-nomp: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --no-motion-prior]
  paper-q-trig10: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --avoidance-trigger-margin, 0.10]
  paper-q-lm: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --loss-memory]
  paper-q-em: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --exploration-memory]
  paper-q-fa-lm: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --loss-memory]
  paper-q-fa-em: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --exploration-memory]
  paper-q-fa-gs25: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --goal-space-exploration, --goal-space-distance, 2.5]
  paper-q-fa-gsc10: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --goal-space-exploration, --goal-space-corridor]
  paper-q-fa-gsc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --goal-space-exploration, --goal-space-corridor, --goal-space-distance, 2.5]
  paper-q-fa: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach]
  paper-q-fa-m15: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --collision-margin, 0.15]
  paper-q-fa-res05: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --resolution, 0.05]
  paper-q-fa-sub: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells]
  paper-q-fa-subt: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-targets]
  paper-q-fa-subn: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow]
  paper-q-fa-subn-hdz: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --hold-damping, 1, --hold-damping-washout, 2, --hold-damping-from-zero]
  paper-q-fa-subn-sc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --scale-estimation]
  paper-q-fa-subn-scf: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --scale-estimation, --scale-min-windows, 10, --scale-max-sigma, 0.015]
  paper-q-fa-subn-hdzc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --hold-damping, 1, --hold-damping-washout, 2, --hold-damping-from-zero, --hold-damping-sigmas, 2]
  paper-q-fa-subn-aw: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --wind-antiwindup]
  paper-q-fa-subn-all: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --scale-estimation, --hold-damping, 1, --hold-damping-washout, 2, --hold-damping-from-zero, --hold-damping-sigmas, 2, --wind-antiwindup]
  paper-q-fa-subn-scr: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --scale-estimation, --scale-max-sigma-per-correction, 0.25]
  # Session 18: the simulator's navdata (velocity, altitude) in the dead reckoning.
  paper-q-fa-subn-nav: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude"]
  # Session 19: the navdata also holds the map (--navdata-map), alone and with the above.
  paper-q-fa-subn-map: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata-map, "velocity,altitude"]
  paper-q-fa-subn-nav-map: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude", --navdata-map, "velocity,altitude"]
  # Session 20: one more final approach each time the map has grown by 2 keyframes.
  paper-q-fa-subn-rk: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2]
  # ... and a barely textured view's few points will do if the tracker finds 40 % of what it
  # attempts (-rkr), and the body at the goal's position is the position reached (-rkrb).
  paper-q-fa-subn-rkr: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4]
  paper-q-fa-subn-rkrb: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position]
  # Session 21: the recovery turn (`amloc fly --recovery-turn`; docs/online.md,
  # "Localization recovery"): while lost and holding, turn in place through 8
  # yaws, best first by Q, instead of holding the yaw that lost tracking.
  paper-q-fa-subn-rt: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --recovery-turn]
  paper-q-fa-subn-rkr-rt: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --recovery-turn]
  paper-q-fa-subn-rkrb-rt: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn]
  # Session 21: PTAM's keyframe rule in the feature SLAM (`amloc fly
  # --keyframes-when-good`): no keyframe while tracking is poor.
  paper-q-fa-subn-kg: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --keyframes-when-good]
  paper-q-fa-subn-rkrb-rt-kg: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good]
  # Session 22: view carving (`amloc fly --view-carving`): each keyframe
  # carves the viewing cones of the Delaunay triangles between its mapped
  # observations, up to their planes minus 0.3 m.
  paper-q-fa-subn-vc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --view-carving]
  paper-q-fa-subn-rkrb-rt-vc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --view-carving]
  # Session 23: every option that has helped somewhere, together: -rkrb-rt-kg
  # with view carving, and that with the scale estimation.
  paper-q-fa-subn-rkrb-rt-kg-vc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving]
  paper-q-fa-subn-rkrb-rt-kg-vc-sc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --scale-estimation]
  # Session 23: gust damping in flight (`--flight-damping 1`) on -rkrb-rt-kg-vc,
  # and with the approach limit (`--approach-gain 1`) as well.
  paper-q-fa-subn-rkrb-rt-kg-vc-fd: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1]
  paper-q-fa-subn-rkrb-rt-kg-vc-fd-ag: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1, --approach-gain, 1]
  paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1, --scale-estimation]
  # -fd-sc with the lost-hold damping of -hdzc (session 16) as well.
  paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1, --scale-estimation, --hold-damping, 1, --hold-damping-washout, 2, --hold-damping-from-zero, --hold-damping-sigmas, 2]
  # Session 24: the same with the dead band at 0.05 m/s only (no 2 sigma of
  # the dead reckoning's velocity, which had grown past the gusts while lost).
  paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd0: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1, --scale-estimation, --hold-damping, 1, --hold-damping-washout, 2, --hold-damping-from-zero, --hold-damping-sigmas, 0]
  # Session 24: the preset with the exploration memory (`--exploration-memory`):
  # the plain lab's seeds 6, 11 and 19 had turned toward the next goal's yaw
  # and explored back to the view of the map for 450 s.
  paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-em: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1, --scale-estimation, --exploration-memory]
  # Session 24: the preset with the attitude gate of a relocalisation
  # (`--reloc-max-rotation 5`): random world 217 had relocalised 1 m off on
  # one wall's points, 9.8 degrees from the gyro's yaw.
  paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-rr: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1, --scale-estimation, --reloc-max-rotation, 5]
  # Session 25: the preset with the exploration reach (`--exploration-reach
  # 2`): 70 % of the exploration cycles of the random flights that timed out
  # offered no candidate with a new keyframe, and the vehicle alternated
  # between two poses beside keyframes for minutes.
  paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-xr: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1, --scale-estimation, --exploration-reach, 2]
  # Session 25: the preset with the feature SLAM's keyframe rule at half the
  # distance and angle (`--keyframe-distance 0.2 --keyframe-angle 8`; the
  # planner's new-keyframe rule follows): more keyframes, so more candidates
  # that give one.
  paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-kd: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1, --scale-estimation, --keyframe-distance, 0.2, --keyframe-angle, 8]
  # Session 24: the lost-hold damping with the drone's navdata velocity in
  # the fix filter, so that the velocity it damps is measured while lost (on
  # the IMU alone -hd0 flew the dead reckoning's velocity error: world 217).
  paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-nav-hd: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --final-approach-retry-keyframes, 2, --final-approach-min-ratio, 0.4, --final-approach-body-position, --recovery-turn, --keyframes-when-good, --view-carving, --flight-damping, 1, --scale-estimation, --navdata, "velocity,altitude", --hold-damping, 1, --hold-damping-washout, 2, --hold-damping-from-zero, --hold-damping-sigmas, 2]

experiments:
  stairs_low_24:
    world: stairs
    goals: ../../datasets/goals/stairs_upper_low.csv
    seeds: {from: 1, to: 24}
    variants: [paper-q, paper-q-m05, paper-q-nomp, paper-q-trig10]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]

  robustness:
    world: random
    goals: auto
    seeds: {from: 1, to: 100}
    variants: [paper-q-lm, paper-q-em, paper-q-fa-lm, paper-q-fa-em, paper-q-fa-gsc, paper-q-fa-gs25, paper-q-fa-gsc10, paper-q-fa-res05, paper-q-fa-m15, paper-q-fa-sub, paper-q-fa-subt, paper-q-fa-subn, paper-q-fa-subn-hdz, paper-q-fa-subn-sc, paper-q-fa-subn-scf, paper-q-fa-subn-scr, paper-q-fa-subn-hdzc, paper-q-fa-subn-aw, paper-q-fa-subn-all, paper-q-fa-subn-nav, paper-q-fa-subn-map, paper-q-fa-subn-nav-map, paper-q-fa-subn-rk, paper-q-fa-subn-rkr, paper-q-fa-subn-rkrb, paper-q-fa-subn-rt, paper-q-fa-subn-rkr-rt, paper-q-fa-subn-rkrb-rt, paper-q-fa-subn-kg, paper-q-fa-subn-rkrb-rt-kg, paper-q-fa-subn-vc, paper-q-fa-subn-rkrb-rt-vc, paper-q-fa-subn-rkrb-rt-kg-vc, paper-q-fa-subn-rkrb-rt-kg-vc-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-ag, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd0, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-em, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-rr, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-nav-hd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-xr, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-kd]
    args: [--faults, all-on, --max-duration, 300, --no-plots]

  robustness_more:
    world: random
    goals: auto
    seeds: {from: 101, to: 500}
    variants: [paper-q-fa, paper-q-fa-subn, paper-q-fa-subn-hdz, paper-q-fa-subn-sc, paper-q-fa-subn-scf, paper-q-fa-subn-scr, paper-q-fa-subn-hdzc, paper-q-fa-subn-aw, paper-q-fa-subn-all, paper-q-fa-subn-rkr, paper-q-fa-subn-rkrb, paper-q-fa-subn-rt, paper-q-fa-subn-rkr-rt, paper-q-fa-subn-rkrb-rt, paper-q-fa-subn-kg, paper-q-fa-subn-rkrb-rt-kg, paper-q-fa-subn-vc, paper-q-fa-subn-rkrb-rt-vc, paper-q-fa-subn-rkrb-rt-kg-vc, paper-q-fa-subn-rkrb-rt-kg-vc-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-ag, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd0, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-em, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-rr, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-nav-hd]
    args: [--faults, all-on, --max-duration, 300, --no-plots]

  # The paper's two flights with paper-q-fa-subn-all (session 16), as
  # experiments.yaml flies them (no faults, 600 s); with paper-q-fa-subn
  # and -rk too (session 20).
  lab360_all:
    world: lab
    goals: ../../datasets/goals/lab_360.csv
    seeds: [1, 2, 3]
    variants: [paper-q-fa-subn-all, paper-q-fa-subn, paper-q-fa-subn-rk, paper-q-fa-subn-rkr, paper-q-fa-subn-rkrb, paper-q-fa-subn-rt, paper-q-fa-subn-rkr-rt, paper-q-fa-subn-rkrb-rt, paper-q-fa-subn-kg, paper-q-fa-subn-rkrb-rt-kg]
    args: [--max-duration, 600, --no-plots]

  # The turn in the plain and the rich lab on more seeds (session 20).
  lab360_s20:
    world: lab
    goals: ../../datasets/goals/lab_360.csv
    seeds: {from: 1, to: 20}
    variants: [paper-q-fa-subn, paper-q-fa-subn-rk, paper-q-fa-subn-rkr, paper-q-fa-subn-rkrb, paper-q-fa-subn-rt, paper-q-fa-subn-rkr-rt, paper-q-fa-subn-rkrb-rt, paper-q-fa-subn-kg, paper-q-fa-subn-rkrb-rt-kg, paper-q-fa-subn-vc, paper-q-fa-subn-rkrb-rt-vc, paper-q-fa-subn-rkrb-rt-kg-vc, paper-q-fa-subn-rkrb-rt-kg-vc-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-ag, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd0, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-em, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-rr, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-nav-hd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-xr, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-kd]
    args: [--max-duration, 600, --no-plots]

  lab360_rich_s20:
    world: lab_rich
    world_file: ../../datasets/worlds/lab_rich.yaml
    goals: ../../datasets/goals/lab_360.csv
    seeds: {from: 1, to: 10}
    variants: [paper-q-fa-subn, paper-q-fa-subn-rk, paper-q-fa-subn-rkr, paper-q-fa-subn-rkrb, paper-q-fa-subn-rt, paper-q-fa-subn-rkr-rt, paper-q-fa-subn-rkrb-rt, paper-q-fa-subn-kg, paper-q-fa-subn-rkrb-rt-kg, paper-q-fa-subn-vc, paper-q-fa-subn-rkrb-rt-vc, paper-q-fa-subn-rkrb-rt-kg-vc, paper-q-fa-subn-rkrb-rt-kg-vc-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-ag, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd0, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-em, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-rr, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-nav-hd]
    args: [--max-duration, 600, --no-plots]

  lab360_rich_all:
    world: lab_rich
    world_file: ../../datasets/worlds/lab_rich.yaml
    goals: ../../datasets/goals/lab_360.csv
    seeds: [1, 2, 3]
    variants: [paper-q-fa-subn-all, paper-q-fa-subn, paper-q-fa-subn-rk, paper-q-fa-subn-rkr, paper-q-fa-subn-rkrb, paper-q-fa-subn-rt, paper-q-fa-subn-rkr-rt, paper-q-fa-subn-rkrb-rt, paper-q-fa-subn-kg, paper-q-fa-subn-rkrb-rt-kg]
    args: [--max-duration, 600, --no-plots]

  stairs_all:
    world: stairs
    goals: ../../datasets/goals/stairs_upper.csv
    seeds: {from: 1, to: 6}
    variants: [paper-q-fa-subn-all, paper-q-fa-subn, paper-q-fa-subn-rk, paper-q-fa-subn-rkr, paper-q-fa-subn-rkrb, paper-q-fa-subn-rt, paper-q-fa-subn-rkr-rt, paper-q-fa-subn-rkrb-rt, paper-q-fa-subn-kg, paper-q-fa-subn-rkrb-rt-kg, paper-q-fa-subn-vc, paper-q-fa-subn-rkrb-rt-vc, paper-q-fa-subn-rkrb-rt-kg-vc, paper-q-fa-subn-rkrb-rt-kg-vc-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-ag, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd0, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-em, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-rr, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-nav-hd]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]

  stairs_low_all:
    world: stairs
    goals: ../../datasets/goals/stairs_upper_low.csv
    seeds: {from: 1, to: 6}
    variants: [paper-q-fa-subn-all, paper-q-fa-subn, paper-q-fa-subn-rk, paper-q-fa-subn-rkr, paper-q-fa-subn-rkrb, paper-q-fa-subn-rt, paper-q-fa-subn-rkr-rt, paper-q-fa-subn-rkrb-rt, paper-q-fa-subn-kg, paper-q-fa-subn-rkrb-rt-kg, paper-q-fa-subn-vc, paper-q-fa-subn-rkrb-rt-vc, paper-q-fa-subn-rkrb-rt-kg-vc, paper-q-fa-subn-rkrb-rt-kg-vc-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-ag, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd0, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-em, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-rr, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-nav-hd]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]

  stairs_rich_all:
    world: stairs_rich
    world_file: ../../datasets/worlds/stairs_rich.yaml
    goals: ../../datasets/goals/stairs_upper.csv
    seeds: {from: 1, to: 6}
    variants: [paper-q-fa-subn-all, paper-q-fa-subn, paper-q-fa-subn-rk, paper-q-fa-subn-rkr, paper-q-fa-subn-rkrb, paper-q-fa-subn-rt, paper-q-fa-subn-rkr-rt, paper-q-fa-subn-rkrb-rt, paper-q-fa-subn-kg, paper-q-fa-subn-rkrb-rt-kg, paper-q-fa-subn-vc, paper-q-fa-subn-rkrb-rt-vc, paper-q-fa-subn-rkrb-rt-kg-vc, paper-q-fa-subn-rkrb-rt-kg-vc-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-ag, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-hd0, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-em, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-rr, paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc-nav-hd]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]

  # Session 22: the plain stairs' 1.2 m goal on 24 seeds, with and without
  # view carving (the paper's six flights are stairs_all's seeds 1-6).
  stairs_24:
    world: stairs
    goals: ../../datasets/goals/stairs_upper.csv
    seeds: {from: 1, to: 24}
    variants: [paper-q-fa-subn, paper-q-fa-subn-vc]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]
