# Seeded random rooms with box obstacles (the robustness experiments). The
# seed here is the default; `--seed N` (LoadWorld's seed_override) replaces it.
# The drone starts at x = y = 0, z = 1.2 (never inside an obstacle: boxes keep
# start_clearance metres away horizontally).
format: amloc-world
version: 1
name: random
description: "seeded random room with obstacles"
texel_size: 0.01
generator:
  type: random
  seed: 1
  size: [6.0, 12.0]
  height: [2.5, 3.5]
  obstacles: [2, 8]
  max_obstacle_size: 1.5
  start_clearance: 1.5
  density: [1.0, 20.0]
