// libFuzzer harness: the COLMAP text readers. The input is split into
// cameras.txt, images.txt and points3D.txt at lines "@@@". Any exception other
// than amloc::InputError, any sanitizer report, and a parsed map whose export
// does not re-import to the same export are failures.
#include <cstdint>
#include <string>

#include "amloc/core/error.h"
#include "amloc/map/map_io.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  std::string parts[3];
  SplitParts(bytes, 3, parts);
  amloc::Map map;
  try {
    map = amloc::ParseColmapText(parts[0], parts[1], parts[2], "fuzz");
  } catch (const amloc::InputError&) {
    return 0;
  }
  map.Validate("fuzz");
  std::string c1, i1, p1;
  amloc::FormatColmapText(map, &c1, &i1, &p1);
  amloc::Map again;
  try {
    again = amloc::ParseColmapText(c1, i1, p1, "fuzz-again");
  } catch (const amloc::InputError& e) {
    // Names with leading/trailing blanks are the one documented loss.
    std::fprintf(stderr, "re-import failed: %s\n", e.what());
    FUZZ_ASSERT(false, "exported COLMAP text does not re-import");
  }
  std::string c2, i2, p2;
  amloc::FormatColmapText(again, &c2, &i2, &p2);
  FUZZ_ASSERT(c1 == c2 && i1 == i2 && p1 == p2, "COLMAP text export/import/export differs");
  return 0;
}
