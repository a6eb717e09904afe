// Client commands of a flight (issue 9: "the client sends goal poses, a list
// or one at a time over a local control socket, can pause, take over or stop
// at any time"). One command per line, from `amloc fly --commands FILE` (a
// file read as it grows) or `amloc fly --control PATH` (a local Unix-domain
// stream socket, one reply line per command):
//
//   pause                           hover, no planning (mode `paused`)
//   resume                          end the pause
//   stop                            land ("stopped by the client")
//   estop                           emergency stop: motors off
//   takeover VX VY VZ YAW_RATE      send this body velocity (FLU, m/s and
//                                   rad/s) instead of the controller's
//                                   (mode `takeover`; the link's limits apply)
//   release                         end the take-over
//   goal TX,TY,TZ,QW,QX,QY,QZ       append a body pose goal (position and yaw)
//   status                          reply: the last tick as one line of JSON
//   # ...   and empty lines         ignored (no reply)
//
// Replies: `ok`, the status JSON, or `error: <message>` (the command is
// ignored). The status JSON has TickRecord's fields under its names: time,
// phase, mode, tracking, link, goal_index, keyframes, points, collisions,
// quality, est_position [x, y, z] (null without an estimate), est_yaw (null
// likewise), target_position, target_yaw.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "amloc/geometry/rigid3.h"
#include "amloc/online/drone_link.h"

namespace amloc::online {

class FlightLoop;
struct TickRecord;

struct ControlCommand {
  enum class Kind { kNone, kPause, kResume, kStop, kEstop, kTakeOver, kRelease, kGoal, kStatus };
  Kind kind = Kind::kNone;  // kNone: a comment or an empty line
  VelocityCommand velocity;  // kTakeOver
  Rigid3d world_from_body;   // kGoal
};

// Parses one line (a trailing '\r' is dropped). Throws InputError(source,
// record, field, message) for an unknown command or bad arguments, e.g.
// `commands.txt: line 3: field 'vx': not a number`.
ControlCommand ParseControlCommand(const std::string& line, const std::string& source,
                                   const std::string& record);

// The status line of `status`.
std::string TickStatusJson(const TickRecord& tick);

// Applies a parsed command to the loop (its thread-safe hooks). Goals get
// ids from *next_goal_id on. Returns the reply: "ok", or the status JSON of
// *last_tick ("error: no tick yet" before the first).
std::string ApplyControlCommand(const ControlCommand& command, FlightLoop* loop,
                                int64_t* next_goal_id, const TickRecord* last_tick);

// The control socket: a Unix-domain stream socket at a path, polled by the
// flight's thread once per tick (non-blocking; several clients at a time).
class ControlSocket {
 public:
  // Binds and listens at `path`. A socket file already there (a flight that
  // did not clean up) is replaced; any other file there, a path longer than
  // the 107 bytes a socket address holds, or a failed bind is an InputError.
  explicit ControlSocket(const std::string& path);
  ~ControlSocket();  // closes every connection and removes the socket file
  ControlSocket(const ControlSocket&) = delete;
  ControlSocket& operator=(const ControlSocket&) = delete;

  // Accepts waiting clients, reads what they sent, calls `handle` on every
  // complete line (in order, per client) and writes its reply and '\n' back
  // to that client (no reply for an empty one). A client that hangs up or
  // cannot take its reply is dropped. Never blocks. Returns the number of
  // lines handled.
  int Poll(const std::function<std::string(const std::string& line)>& handle);

  const std::string& path() const { return path_; }
  size_t num_clients() const { return clients_.size(); }

 private:
  struct Client {
    int fd = -1;
    std::string buffer;  // bytes after the last complete line
  };
  std::string path_;
  int listen_fd_ = -1;
  std::vector<Client> clients_;
};

}  // namespace amloc::online
