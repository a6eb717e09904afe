#include "amloc/online/demo_flight.h"

#include "amloc/online/sim_link.h"
#include "amloc/sim/world.h"

namespace amloc::online {

FlightOptions DemoFlightOptions(const sim::World& world, uint64_t seed) {
  FlightOptions o;
  o.start_position = world.start_position;
  o.start_yaw = world.start_yaw;
  o.camera_offset = DefaultSimLinkOptions(seed, true, false).drone.vehicle.camera_offset;
  // The seed-1 flight takes 148.5 s (seeds 2-6: 57-90 s), so the cap is
  // generous; the wall time stays a few seconds.
  o.max_duration_s = 240.0;
  o.localizer.features.seed = seed;
  // The exploration memory (FlightOptions::exploration_memory, opt-in for
  // `amloc fly`): with the accelerometer bias estimated (session 9) the
  // seed-1 flight otherwise went back and forth between a goal-striving
  // target and an exploration target that sees nothing new (masked
  // likelihood 0.02 over 5 potential points) and reached 1 of its 2 goals
  // in 150 s (seeds 1-6 with the memory: 6 of 6); docs/online.md.
  o.exploration_memory = true;
  return o;
}

FlightReport RunDemoFlight(const std::string& output_dir, uint64_t seed) {
  const sim::World world = sim::LoadWorld("stairs");
  SimDroneLink link(world, DefaultSimLinkOptions(seed, true, false));
  FlightOptions o = DemoFlightOptions(world, seed);
  o.output_dir = output_dir;
  FlightLoop loop(&link, o, &world);
  return loop.Run(BuiltinGoals(world));
}

}  // namespace amloc::online
