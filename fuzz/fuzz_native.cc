// libFuzzer harness: the native snapshot reader.
//
// Each input is parsed twice: as is (exercises the header, size and checksum
// checks) and "re-sealed" (payload size and checksum in the header rewritten to
// match the mutated payload, so the mutations reach the record parser). Any
// exception other than amloc::InputError, any sanitizer report, and a
// successfully parsed map that does not survive write -> read -> write
// bit-identically are failures.
#include <cstdint>
#include <cstring>
#include <sstream>
#include <string>

#include "amloc/core/error.h"
#include "amloc/map/map_io.h"
#include "fuzz_common.h"

namespace {

void Check(const std::string& bytes) {
  amloc::Map map;
  try {
    std::istringstream in(bytes);
    map = amloc::ReadNativeMap(in, "fuzz");
  } catch (const amloc::InputError&) {
    return;
  }
  map.Validate("fuzz");  // must not throw: the reader validated
  std::ostringstream out1;
  amloc::WriteNativeMap(map, out1);
  std::istringstream in2(out1.str());
  const amloc::Map again = amloc::ReadNativeMap(in2, "fuzz-again");
  std::ostringstream out2;
  amloc::WriteNativeMap(again, out2);
  FUZZ_ASSERT(out1.str() == out2.str(), "native write/read/write is not bit-identical");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  Check(bytes);
  if (size >= 32) {
    std::string sealed = bytes;
    const uint64_t payload = size - 32;
    std::memcpy(&sealed[16], &payload, 8);
    const uint64_t sum = amloc::NativeChecksum(sealed.data() + 32, payload);
    std::memcpy(&sealed[24], &sum, 8);
    Check(sealed);
  }
  return 0;
}
