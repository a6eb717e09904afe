// Real drone links behind one factory, so `amloc fly --link ...` and the
// tests can open any of them from a spec string:
//   "tello"                          Tello SDK 2.0 over UDP (defaults below)
//   "mavlink:udp://HOST:PORT"        MAVLink v2 over UDP (PX4 offboard /
//                                    ArduPilot guided; default 127.0.0.1:14540),
//                                    video from RealLinkOptions::video_url
// The simulator ("sim") is not built here: the flight loop makes it from the
// world and seed (sim_link.h).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "amloc/online/drone_link.h"

namespace amloc::online {

struct RealLinkOptions {
  // Drone address; empty: the link's default (Tello 192.168.10.1:8889,
  // MAVLink from the spec or 127.0.0.1:14540).
  std::string drone_host;
  int drone_port = 0;            // 0: default
  // Local ports (0: default). Tello: state 8890, video 11111, commands from
  // an ephemeral port. MAVLink: local port the autopilot sends to (14540).
  int local_port = 0;
  int state_port = 0;
  int video_port = 0;
  // Talk to the drone but never arm, take off or move.
  bool dry_run = false;
  // Reply timeout for commands (s).
  double command_timeout_s = 7.0;
  // Setpoint stream rate (Hz); MAVLink offboard needs >= 2, we default to 20.
  double setpoint_rate_hz = 20.0;
  // Video decoding (Tello H.264 on video_port); off: feature-less, state only.
  bool video = true;
  // MAVLink: the vehicle's video stream, any URL StreamVideoSource opens
  // (video_source.h: udp://@0.0.0.0:5600, rtsp://..., FILE.sdp, /dev/video0,
  // a video file); empty: no video (the link then has no camera). Tello: must
  // be empty (its video is the H.264 stream on video_port).
  std::string video_url;
  // Capture-to-decode latency of the video (s, >= 0, < kMaxVideoLatencyS of
  // video_source.h): the frames are stamped this much before they were
  // decoded (VideoSourceOptions::latency_s). Both links.
  double video_latency_s = 0.0;
  // The camera's intrinsics. MAVLink: required for a flight (with
  // video_url); Tello: replaces the spec-sheet default (tello_link.h).
  std::optional<Camera> camera;
};

// The link kinds this build has ("tello", "mavlink").
std::vector<std::string> RealLinkKinds();

// Opens nothing yet (Connect() does); throws InputError naming the spec on an
// unknown kind or a malformed address.
std::unique_ptr<DroneLink> MakeRealLink(const std::string& spec, const RealLinkOptions& options);

}  // namespace amloc::online
