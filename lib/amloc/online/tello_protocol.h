// The Tello SDK 2.0 text protocol, without sockets: command formatting with
// the SDK's ranges, reply and state-stream parsing. Used by TelloLink and
// by the fake Tello, so both sides agree on one written-down convention.
//
// Commands (UDP to the drone's port 8889, replies "ok" / "error ..." to the
// sending port): `command` (enter SDK mode, first), `takeoff`, `land`,
// `emergency`, `streamon`, `rc a b c d` (no reply), `go x y z speed`.
//   rc: a = left/right (+ right), b = forward/backward (+ forward),
//       c = up/down (+ up), d = yaw (+ clockwise seen from above), each an
//       integer in [-100, 100] (percent of the stick range).
//   go: x forward, y left, z up in cm, each in [-500, 500] and not all three
//       within [-20, 20]; speed 10..100 cm/s.
// State (UDP to port 8890, 10 Hz): "key:value;key:value;...;\r\n", e.g.
//   mid:-1;x:0;y:0;z:0;mpry:0,0,0;pitch:0;roll:0;yaw:-3;vgx:0;vgy:0;vgz:1;
//   templ:58;temph:60;tof:71;h:50;bat:82;baro:-57.14;time:14;agx:17.00;
//   agy:-4.00;agz:-956.00;
// pitch/roll/yaw in degrees (yaw + clockwise), h height above take-off in cm,
// bat percent, agx/agy/agz acceleration in 0.001 g in the aeronautical body
// frame (x forward, y right, z down: about -1000 at rest). The SDK guide does
// not define the axes and unit of vgx/vgy/vgz; we take them as dm/s in the
// take-off frame x forward, y right, z down (the fake Tello sends exactly
// that). Firmware differs in keys: unknown keys are kept, missing keys are
// fine.
#pragma once

#include <map>
#include <optional>
#include <string>

#include "amloc/online/drone_link.h"

namespace amloc::online {

struct TelloState {
  std::map<std::string, std::string> fields;  // every key:value as received
  std::optional<double> Number(const std::string& key) const;
};

// Parses one state datagram. False (a garbage line) if it holds no
// "key:value" pair with a non-empty key; pairs without ':' are skipped.
bool ParseTelloState(const std::string& text, TelloState* state);

// The stick scale that maps velocity commands onto rc percentages: rc 100
// means full_speed_mps horizontally, full_vertical_mps vertically and
// full_yaw_rate rad/s in yaw. The SDK does not document what rc 100 is in
// m/s; these are calibration values with assumed defaults (1 m/s, 1 m/s,
// 90 deg/s), to be measured on a vehicle.
struct TelloRcScale {
  double full_speed_mps = 1.0;
  double full_vertical_mps = 1.0;
  double full_yaw_rate = 1.5707963267948966;  // rad/s (90 deg/s)
};

struct TelloRc {
  int a = 0, b = 0, c = 0, d = 0;
  bool operator==(const TelloRc& o) const { return a == o.a && b == o.b && c == o.c && d == o.d; }
};

// Body FLU velocity command -> rc: a = -vy, b = vx, c = vz, d = -yaw_rate,
// each divided by its full scale, times 100, rounded, clamped to [-100, 100]
// (*clamped set if any component was out of range or non-finite).
TelloRc RcFromVelocity(const VelocityCommand& command, const TelloRcScale& scale,
                       bool* clamped = nullptr);
// The inverse (rc percentages -> body FLU velocity), for the fake Tello.
VelocityCommand VelocityFromRc(const TelloRc& rc, const TelloRcScale& scale);
std::string FormatRc(const TelloRc& rc);
// Parses "rc a b c d"; false unless four integers in [-100, 100].
bool ParseRc(const std::string& text, TelloRc* rc);

// "go x y z speed", or empty with *error set when a value is out of the
// SDK's range.
std::string FormatGo(int x_cm, int y_cm, int z_cm, int speed_cm_s, std::string* error);
// Parses and range-checks "go x y z speed".
bool ParseGo(const std::string& text, int* x_cm, int* y_cm, int* z_cm, int* speed_cm_s,
             std::string* error);

// Reply classification: "ok", "error ..." (any case), or something else
// (a read command's value, e.g. "87" for battery?).
enum class TelloReplyKind { kOk, kError, kValue };
TelloReplyKind ClassifyReply(const std::string& reply);
// Trims whitespace and trailing NULs / CR / LF.
std::string TrimReply(const std::string& text);

}  // namespace amloc::online
