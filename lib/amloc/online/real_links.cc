#include "amloc/online/real_links.h"

#include "amloc/core/error.h"

namespace amloc::online {

std::vector<std::string> RealLinkKinds() { return {}; }

std::unique_ptr<DroneLink> MakeRealLink(const std::string& spec,
                                        const RealLinkOptions& /*options*/) {
  const std::string kind = spec.substr(0, spec.find(':'));
  if (kind == "tello" || kind == "mavlink") {
    throw InputError("--link", "", "link", "link kind '" + kind + "' is not built yet");
  }
  throw InputError("--link", "", "link",
                   "unknown link '" + spec + "' (expected tello or mavlink:udp://HOST:PORT)");
}

}  // namespace amloc::online
