# The paper's two flights with the SLAM front end on rendered images
# (`--slam orb`, the paper's setting) after session 17's fixes of that back
# end (docs/online.md, "orb"). As experiments.yaml flies them: no faults,
# 600 s. The variants are the paper's planner and the feature mode's best
# (`paper-q-fa-subn`); their thresholds were calibrated on feature-mode maps.
#
#   /usr/bin/python3 experiments/flight/run.py --definition experiments/flight/orb.yaml \
#       -o notebooks-data/flight-ablations/session17/orb -j 2
#
# docs/flight-experiments.md ("Session 17") has the results.

common_args: [--slam, orb]

variants:
  orb-paper: [--planner, paper]
  orb-paper-q-fa-subn: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow]
  # ... with the IMU consistency monitor (1 s windows, 3 sigma; session 17).
  orb-paper-q-fa-subn-ic: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --imu-consistency-window, 1]
  # ... with the simulator's navdata (velocity and altitude) in the dead
  # reckoning (session 18), and with larger visual fix sigmas beside it.
  orb-paper-q-fa-subn-nav: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude"]
  orb-paper-q-fa-subn-nav-fs: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude", --fix-sigma-good, 0.05, --fix-sigma-poor, 0.15]
  # ... navdata and the IMU consistency monitor, whose dead reckonings are
  # then vision-free (IMU and navdata).
  orb-paper-q-fa-subn-nav-ic: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude", --imu-consistency-window, 1]
  # ... both: navdata, the larger fix sigmas and the monitor.
  orb-paper-q-fa-subn-nav-fs-ic: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude", --fix-sigma-good, 0.05, --fix-sigma-poor, 0.15, --imu-consistency-window, 1]
  # Session 19: the navdata also holds the map (keyframe centre priors in the
  # local BA: displacements between keyframes, heights), alone ...
  orb-paper-q-fa-subn-map: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata-map, "velocity,altitude"]
  # ... with session 18's best, and (-mapa) the altitude alone in the map.
  orb-paper-q-fa-subn-nav-fs-ic-map: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude", --fix-sigma-good, 0.05, --fix-sigma-poor, 0.15, --imu-consistency-window, 1, --navdata-map, "velocity,altitude"]
  orb-paper-q-fa-subn-nav-fs-ic-mapa: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude", --fix-sigma-good, 0.05, --fix-sigma-poor, 0.15, --imu-consistency-window, 1, --navdata-map, altitude]
  # Session 22: session 18's best with view carving (`--view-carving`).
  orb-paper-q-fa-subn-nav-fs-ic-vc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude", --fix-sigma-good, 0.05, --fix-sigma-poor, 0.15, --imu-consistency-window, 1, --view-carving]
  # Session 24: the ORB preset with the feature preset's gust damping and
  # scale estimation (`--flight-damping 1 --scale-estimation`).
  orb-paper-q-fa-subn-nav-fs-ic-vc-fd-sc: [--planner, paper, --new-keyframe-exploration, --min-quality, 0.20, --improve-quality, 0.25, --final-approach, --free-subcells-narrow, --navdata, "velocity,altitude", --fix-sigma-good, 0.05, --fix-sigma-poor, 0.15, --imu-consistency-window, 1, --view-carving, --flight-damping, 1, --scale-estimation]

experiments:
  lab360_orb:
    world: lab
    goals: ../../datasets/goals/lab_360.csv
    seeds: [1, 2, 3]
    variants: [orb-paper-q-fa-subn, orb-paper-q-fa-subn-ic, orb-paper-q-fa-subn-nav, orb-paper-q-fa-subn-nav-fs, orb-paper-q-fa-subn-nav-ic, orb-paper-q-fa-subn-nav-fs-ic, orb-paper-q-fa-subn-map, orb-paper-q-fa-subn-nav-fs-ic-map, orb-paper-q-fa-subn-nav-fs-ic-mapa]
    args: [--max-duration, 600, --no-plots]

  stairs_orb:
    world: stairs
    goals: ../../datasets/goals/stairs_upper.csv
    seeds: {from: 1, to: 6}
    variants: [orb-paper-q-fa-subn, orb-paper-q-fa-subn-ic, orb-paper-q-fa-subn-nav, orb-paper-q-fa-subn-nav-fs, orb-paper-q-fa-subn-nav-ic, orb-paper-q-fa-subn-nav-fs-ic, orb-paper-q-fa-subn-map, orb-paper-q-fa-subn-nav-fs-ic-map, orb-paper-q-fa-subn-nav-fs-ic-mapa, orb-paper-q-fa-subn-nav-fs-ic-vc, orb-paper-q-fa-subn-nav-fs-ic-vc-fd-sc]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]

  lab360_rich_orb:
    world: lab_rich
    world_file: ../../datasets/worlds/lab_rich.yaml
    goals: ../../datasets/goals/lab_360.csv
    seeds: [1, 2, 3]
    variants: [orb-paper-q-fa-subn, orb-paper-q-fa-subn-ic, orb-paper-q-fa-subn-nav, orb-paper-q-fa-subn-nav-fs, orb-paper-q-fa-subn-nav-ic, orb-paper-q-fa-subn-nav-fs-ic, orb-paper-q-fa-subn-map, orb-paper-q-fa-subn-nav-fs-ic-map, orb-paper-q-fa-subn-nav-fs-ic-mapa, orb-paper-q-fa-subn-nav-fs-ic-vc, orb-paper-q-fa-subn-nav-fs-ic-vc-fd-sc]
    args: [--max-duration, 600, --no-plots]

  stairs_rich_orb:
    world: stairs_rich
    world_file: ../../datasets/worlds/stairs_rich.yaml
    goals: ../../datasets/goals/stairs_upper.csv
    seeds: {from: 1, to: 3}
    variants: [orb-paper-q-fa-subn, orb-paper-q-fa-subn-ic, orb-paper-q-fa-subn-nav, orb-paper-q-fa-subn-nav-fs, orb-paper-q-fa-subn-nav-ic, orb-paper-q-fa-subn-nav-fs-ic, orb-paper-q-fa-subn-map, orb-paper-q-fa-subn-nav-fs-ic-map, orb-paper-q-fa-subn-nav-fs-ic-mapa]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]

  stairs_low_orb:
    world: stairs
    goals: ../../datasets/goals/stairs_upper_low.csv
    seeds: {from: 1, to: 6}
    variants: [orb-paper-q-fa-subn, orb-paper-q-fa-subn-ic, orb-paper-q-fa-subn-nav, orb-paper-q-fa-subn-nav-fs, orb-paper-q-fa-subn-nav-ic, orb-paper-q-fa-subn-nav-fs-ic, orb-paper-q-fa-subn-map, orb-paper-q-fa-subn-nav-fs-ic-map, orb-paper-q-fa-subn-nav-fs-ic-mapa, orb-paper-q-fa-subn-nav-fs-ic-vc, orb-paper-q-fa-subn-nav-fs-ic-vc-fd-sc]
    args: [--free-size, "1.2,1.6,2", --max-duration, 600, --no-plots]
