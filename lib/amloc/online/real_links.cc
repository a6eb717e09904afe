#include "amloc/online/real_links.h"

#include <cstdlib>
#include <sstream>

#include "amloc/core/error.h"
#include "amloc/online/mavlink_link.h"
#include "amloc/online/tello_link.h"

namespace amloc::online {
namespace {

void CheckPort(int port, const std::string& name) {
  if (port < 0 || port > 65535) {
    throw InputError(name, "", "port", "port " + std::to_string(port) + " is not in 0..65535");
  }
}

// "udp://HOST:PORT" (HOST may be empty: the default host).
void ParseUdpAddress(const std::string& spec, const std::string& address, std::string* host,
                     int* port) {
  const std::string prefix = "udp://";
  if (address.rfind(prefix, 0) != 0) {
    throw InputError("--link", "", "link",
                     "'" + spec + "': expected mavlink:udp://HOST:PORT (only UDP is built)");
  }
  const std::string rest = address.substr(prefix.size());
  const size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon + 1 >= rest.size()) {
    throw InputError("--link", "", "link", "'" + spec + "': missing :PORT in udp://HOST:PORT");
  }
  *host = rest.substr(0, colon);
  const std::string port_text = rest.substr(colon + 1);
  char* end = nullptr;
  const long p = std::strtol(port_text.c_str(), &end, 10);
  if (end == nullptr || *end != '\0' || p <= 0 || p > 65535) {
    throw InputError("--link", "", "link", "'" + spec + "': bad port '" + port_text + "'");
  }
  *port = static_cast<int>(p);
}

}  // namespace

std::vector<std::string> RealLinkKinds() { return {"tello", "mavlink"}; }

std::unique_ptr<DroneLink> MakeRealLink(const std::string& spec, const RealLinkOptions& options) {
  CheckPort(options.drone_port, "--drone-port");
  CheckPort(options.local_port, "--local-port");
  CheckPort(options.state_port, "--state-port");
  CheckPort(options.video_port, "--video-port");
  if (!(options.command_timeout_s > 0)) {
    throw InputError("--command-timeout", "", "command_timeout_s", "must be > 0");
  }
  if (!(options.video_latency_s >= 0.0 && options.video_latency_s < kMaxVideoLatencyS)) {
    std::ostringstream why;
    why << "must be >= 0 and < " << kMaxVideoLatencyS << " s (seconds, not milliseconds)";
    throw InputError("--video-latency", "", "video_latency_s", why.str());
  }
  std::unique_ptr<DroneLink> link;
  if (spec == "tello") {
    TelloLinkOptions o;
    if (!options.drone_host.empty()) o.drone_host = options.drone_host;
    if (options.drone_port != 0) o.drone_port = options.drone_port;
    o.command_local_port = options.local_port;
    if (options.state_port != 0) o.state_port = options.state_port;
    if (options.video_port != 0) o.video_port = options.video_port;
    o.video = options.video;
    o.video_latency_s = options.video_latency_s;
    o.command_timeout_s = options.command_timeout_s;
    if (!options.video_url.empty()) {
      throw InputError("--video", "", "video",
                       "tello: its video is the H.264 stream on --video-port; --video URL is "
                       "for mavlink links");
    }
    if (options.camera) o.camera = *options.camera;
    link = std::make_unique<TelloLink>(o);
  } else if (spec == "mavlink" || spec.rfind("mavlink:", 0) == 0) {
    MavlinkLinkOptions o;
    if (spec != "mavlink") {
      std::string host;
      int port = 0;
      ParseUdpAddress(spec, spec.substr(std::string("mavlink:").size()), &host, &port);
      if (!host.empty()) o.autopilot_host = host;
      o.local_port = port;
    }
    if (!options.drone_host.empty()) o.autopilot_host = options.drone_host;
    if (options.drone_port != 0) o.autopilot_port = options.drone_port;
    if (options.local_port != 0) o.local_port = options.local_port;
    if (!(options.setpoint_rate_hz >= 2.0)) {
      throw InputError("--setpoint-rate", "", "setpoint_rate_hz",
                       "must be >= 2 Hz (PX4 leaves offboard below 2 Hz); 20 is the default");
    }
    o.setpoint_rate_hz = options.setpoint_rate_hz;
    // The command timeout covers all attempts of one COMMAND_LONG.
    o.ack_timeout_s = options.command_timeout_s / o.command_attempts;
    o.video_url = options.video_url;
    o.video_latency_s = options.video_latency_s;
    if (options.camera) o.camera = *options.camera;
    link = std::make_unique<MavlinkLink>(o);
  } else {
    throw InputError("--link", "", "link",
                     "unknown link '" + spec + "' (expected tello or mavlink:udp://HOST:PORT)");
  }
  link->set_dry_run(options.dry_run);
  return link;
}

}  // namespace amloc::online
