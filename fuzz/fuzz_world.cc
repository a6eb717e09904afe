// libFuzzer harness: the YAML world reader (sim/world.h, `amloc fly --world
// FILE`).
//
// Any exception other than amloc::InputError, any sanitizer report, and a
// world that parses but fails World::Check, has a non-finite or degenerate
// surface, or whose ray cast and collision query from the start give a
// non-finite answer are failures.
#include <cmath>
#include <cstdint>
#include <string>

#include "amloc/core/error.h"
#include "amloc/sim/world.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  amloc::sim::World world;
  try {
    world = amloc::sim::WorldFromYamlString(text, "fuzz.yaml");
  } catch (const amloc::InputError&) {
    return 0;
  }
  world.Check();  // must not throw: the reader validated
  FUZZ_ASSERT(world.start_position.allFinite() && std::isfinite(world.start_yaw),
              "start pose not finite");
  for (const auto& s : world.surfaces) {
    FUZZ_ASSERT(s.origin.allFinite() && s.normal.allFinite(), "surface frame not finite");
    FUZZ_ASSERT(std::isfinite(s.size_u) && std::isfinite(s.size_v) && s.size_u > 0 &&
                    s.size_v > 0,
                "surface size not finite and positive");
    FUZZ_ASSERT(std::abs(s.normal.norm() - 1.0) < 1e-6, "surface normal not unit");
  }
  const auto hit = amloc::sim::CastRay(world, world.start_position, Eigen::Vector3d::UnitX());
  if (hit) FUZZ_ASSERT(std::isfinite(hit->t) && hit->t > 0, "ray hit not finite");
  const auto c = amloc::sim::CheckCollision(world, world.start_position, 0.3);
  FUZZ_ASSERT(!(c.surface >= 0) || std::isfinite(c.distance), "collision distance not finite");
  return 0;
}
