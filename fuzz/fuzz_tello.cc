// libFuzzer harness: the Tello SDK text protocol (online/tello_protocol.h):
// state datagrams, command replies, and the "rc" / "go" commands the fake
// Tello parses.
//
// The input is split at lines "@@@" into a state datagram, a reply, an rc
// command and a go command. Any exception, any sanitizer report, and a parsed
// command that does not survive format -> parse unchanged, or an rc value
// outside [-100, 100], are failures.
#include <cmath>
#include <cstdint>
#include <string>

#include "amloc/online/tello_protocol.h"
#include "fuzz_common.h"

namespace on = amloc::online;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string parts[4];
  SplitParts(std::string(reinterpret_cast<const char*>(data), size), 4, parts);

  on::TelloState state;
  if (on::ParseTelloState(parts[0], &state)) {
    FUZZ_ASSERT(!state.fields.empty(), "a parsed state without fields");
    for (const auto& [key, value] : state.fields) {
      FUZZ_ASSERT(!key.empty(), "a state field with an empty key");
      const auto n = state.Number(key);
      if (n) FUZZ_ASSERT(std::isfinite(*n), "a state number that is not finite");
    }
  }

  const std::string trimmed = on::TrimReply(parts[1]);
  FUZZ_ASSERT(on::TrimReply(trimmed) == trimmed, "TrimReply is not idempotent");
  (void)on::ClassifyReply(parts[1]);

  on::TelloRc rc;
  if (on::ParseRc(parts[2], &rc)) {
    for (int v : {rc.a, rc.b, rc.c, rc.d}) FUZZ_ASSERT(v >= -100 && v <= 100, "rc out of range");
    on::TelloRc again;
    FUZZ_ASSERT(on::ParseRc(on::FormatRc(rc), &again) && again == rc, "rc format/parse differs");
    // The fake Tello's inverse and back: the same percentages.
    const on::TelloRcScale scale;
    FUZZ_ASSERT(on::RcFromVelocity(on::VelocityFromRc(rc, scale), scale) == rc,
                "rc -> velocity -> rc differs");
  }

  int x = 0, y = 0, z = 0, speed = 0;
  std::string error;
  if (on::ParseGo(parts[3], &x, &y, &z, &speed, &error)) {
    std::string format_error;
    const std::string text = on::FormatGo(x, y, z, speed, &format_error);
    FUZZ_ASSERT(!text.empty(), "a parsed go command does not format");
    int x2 = 0, y2 = 0, z2 = 0, s2 = 0;
    FUZZ_ASSERT(on::ParseGo(text, &x2, &y2, &z2, &s2, &error) && x2 == x && y2 == y &&
                    z2 == z && s2 == speed,
                "go format/parse differs");
  }
  return 0;
}
