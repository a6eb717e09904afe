#include "amloc/core/logging.h"

namespace amloc {

void InitLogging(const char* argv0, bool verbose) {
  static bool initialised = false;
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = verbose ? 0 : 1;
  if (!initialised) {
    google::InitGoogleLogging(argv0);
    initialised = true;
  }
}

}  // namespace amloc
