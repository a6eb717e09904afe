// Shared bits of the fuzz harnesses.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>

// A property violation found by a harness: print and abort so that libFuzzer
// records the input as a crash.
#define FUZZ_ASSERT(cond, what)                                          \
  do {                                                                   \
    if (!(cond)) {                                                       \
      std::fprintf(stderr, "fuzz property violated: %s (%s)\n", what, #cond); \
      std::abort();                                                      \
    }                                                                    \
  } while (0)

// Splits `data` into `n` parts at the first n-1 occurrences of the separator
// line "\n@@@\n" (missing parts are empty).
inline void SplitParts(const std::string& data, int n, std::string* parts) {
  static const std::string kSep = "\n@@@\n";
  size_t pos = 0;
  for (int i = 0; i < n; ++i) {
    if (i == n - 1) {
      parts[i] = pos <= data.size() ? data.substr(pos) : std::string();
      break;
    }
    const size_t next = data.find(kSep, pos);
    if (next == std::string::npos) {
      parts[i] = pos <= data.size() ? data.substr(pos) : std::string();
      pos = data.size() + 1;
    } else {
      parts[i] = data.substr(pos, next - pos);
      pos = next + kSep.size();
    }
  }
}
