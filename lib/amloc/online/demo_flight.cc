#include "amloc/online/demo_flight.h"

#include "amloc/online/sim_link.h"
#include "amloc/sim/world.h"

namespace amloc::online {

FlightReport RunDemoFlight(const std::string& output_dir, uint64_t seed) {
  const sim::World world = sim::LoadWorld("stairs");
  const SimLinkOptions link_options = DefaultSimLinkOptions(seed, true, false);
  SimDroneLink link(world, link_options);
  FlightOptions o;
  o.start_position = world.start_position;
  o.start_yaw = world.start_yaw;
  o.camera_offset = link_options.drone.vehicle.camera_offset;
  o.max_duration_s = 150.0;
  o.output_dir = output_dir;
  o.localizer.features.seed = seed;
  FlightLoop loop(&link, o, &world);
  return loop.Run(BuiltinGoals(world));
}

}  // namespace amloc::online
