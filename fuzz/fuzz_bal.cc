// libFuzzer harness: the BAL reader. Any exception other than
// amloc::InputError and any sanitizer report are failures; a parsed map must
// pass Map::Validate.
#include <cstdint>
#include <sstream>
#include <string>

#include "amloc/core/error.h"
#include "amloc/map/map_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  try {
    const amloc::Map map = amloc::ReadBal(in, "fuzz");
    map.Validate("fuzz");
  } catch (const amloc::InputError&) {
  }
  return 0;
}
