// Test helper: flies a simulated link with one velocity command.
#pragma once

#include <cmath>
#include <utility>
#include <vector>

#include "amloc/online/sim_link.h"

namespace amloc::online::testing_sim {

// Sends `c` every 0.1 s for `seconds` of link time; the frames that arrived.
inline std::vector<LinkFrame> FlyFor(SimDroneLink* link, const VelocityCommand& c,
                                     double seconds) {
  std::vector<LinkFrame> out;
  for (int i = 0; i < static_cast<int>(std::lround(seconds / 0.1)); ++i) {
    link->SendVelocity(c);
    link->Advance(0.1);
    for (auto& f : link->PollFrames()) out.push_back(std::move(f));
  }
  return out;
}

}  // namespace amloc::online::testing_sim
