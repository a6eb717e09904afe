// A short simulated flight for the main command (`amloc demo`): the
// built-in `stairs` world, its built-in goals (1.2 m ahead, then 2 m ahead
// and 0.2 m up), the feature-level SLAM, the paper's planner, no faults, at
// most 150 s of simulated time; about 4 s of wall time on one loaded core.
// Writes the flight's outputs (docs/online.md) into `output_dir` (created).
#pragma once

#include <cstdint>
#include <string>

#include "amloc/online/flight_loop.h"

namespace amloc::online {

FlightReport RunDemoFlight(const std::string& output_dir, uint64_t seed = 1);

}  // namespace amloc::online
