#include "amloc/online/demo_flight.h"

#include "amloc/online/sim_link.h"
#include "amloc/sim/world.h"

namespace amloc::online {

FlightOptions DemoFlightOptions(const sim::World& world, uint64_t seed) {
  FlightOptions o;
  o.start_position = world.start_position;
  o.start_yaw = world.start_yaw;
  o.camera_offset = DefaultSimLinkOptions(seed, true, false).drone.vehicle.camera_offset;
  o.max_duration_s = 150.0;
  o.localizer.features.seed = seed;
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
