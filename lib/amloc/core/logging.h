// Logging goes through glog (it comes with Ceres). The library never prints
// to std::cout; the CLI writes results to stdout and logs to stderr.
#pragma once

#include <glog/logging.h>

namespace amloc {

// Initialise glog for a program: logs to stderr, no log files. `verbose`
// lowers the threshold to INFO, otherwise WARNING and above are shown.
void InitLogging(const char* argv0, bool verbose);

}  // namespace amloc
