// libFuzzer harness: the OctoMap reader (occupancy/occupancy_map.h,
// OccupancyMap::ReadBinary: `amloc octomap`, `amloc plan --octomap`, a
// flight's octomap.bt). OctoMap's own parser (liboctomap, Debian's, not
// instrumented) does the tree; our wrapper checks the header.
//
// Any exception other than amloc::InputError, any crash or sanitizer report,
// a tree whose statistics are not finite, and a tree that does not survive
// write -> read -> write bit-identically are failures.
#include <cmath>
#include <cstdint>
#include <sstream>
#include <string>

#include "amloc/core/error.h"
#include "amloc/occupancy/occupancy_map.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  std::istringstream in(bytes);
  amloc::OccupancyMap occ;
  try {
    occ = amloc::OccupancyMap::ReadBinary(in, "fuzz.bt");
  } catch (const amloc::InputError&) {
    return 0;
  }
  const amloc::OccupancyStats s = occ.Stats();
  FUZZ_ASSERT(std::isfinite(s.resolution) && s.resolution > 0, "resolution not finite and > 0");
  FUZZ_ASSERT(std::isfinite(s.occupied_volume) && std::isfinite(s.free_volume),
              "volumes not finite");
  (void)occ.Occupancy(Eigen::Vector3d(0.05, 0.05, 0.05));
  std::ostringstream out1;
  occ.WriteBinary(out1);
  std::istringstream in2(out1.str());
  const amloc::OccupancyMap again = amloc::OccupancyMap::ReadBinary(in2, "fuzz-again.bt");
  std::ostringstream out2;
  again.WriteBinary(out2);
  FUZZ_ASSERT(out1.str() == out2.str(), "octomap write/read/write is not bit-identical");
  return 0;
}
