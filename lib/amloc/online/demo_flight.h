// A short simulated flight for the main command (`amloc demo`): the
// built-in `stairs` world, its built-in goals (1.2 m ahead, then 2 m ahead
// and 0.2 m up), the feature-level SLAM, the paper's planner with the
// exploration memory, no faults, at most 240 s of simulated time; a few
// seconds of wall time on one core.
// Writes the flight's outputs (docs/online.md) into `output_dir` (created).
#pragma once

#include <cstdint>
#include <string>

#include "amloc/online/flight_loop.h"
#include "amloc/sim/world.h"

namespace amloc::online {

// The demo flight's options for `world` (its start pose, the sim link's
// camera offset, 240 s, the exploration memory, the SLAM seeded with
// `seed`), without an output
// directory: RunDemoFlight's, for tests that fly it with one option changed.
FlightOptions DemoFlightOptions(const sim::World& world, uint64_t seed = 1);

FlightReport RunDemoFlight(const std::string& output_dir, uint64_t seed = 1);

}  // namespace amloc::online
