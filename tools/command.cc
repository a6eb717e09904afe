#include "command.h"

#include <algorithm>

namespace amloc::cli {
namespace {
std::vector<CommandEntry>& Registry() {
  static std::vector<CommandEntry> registry;
  return registry;
}
}  // namespace

int RegisterCommand(const char* name, int order, SetupFn setup) {
  Registry().push_back({name, order, setup});
  return static_cast<int>(Registry().size());
}

std::vector<CommandEntry> RegisteredCommands() {
  std::vector<CommandEntry> out = Registry();
  std::sort(out.begin(), out.end(), [](const CommandEntry& a, const CommandEntry& b) {
    return a.order != b.order ? a.order < b.order : a.name < b.name;
  });
  return out;
}

}  // namespace amloc::cli
