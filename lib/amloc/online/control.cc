#include "amloc/online/control.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/map/pose_io.h"
#include "amloc/online/flight_loop.h"

namespace amloc::online {

ControlCommand ParseControlCommand(const std::string& line, const std::string& source,
                                   const std::string& record) {
  std::string text = line;
  if (!text.empty() && text.back() == '\r') text.pop_back();
  ControlCommand c;
  const std::string_view trimmed = Trim(text);
  if (trimmed.empty() || trimmed[0] == '#') return c;
  const size_t space = trimmed.find_first_of(" \t");
  const std::string name(trimmed.substr(0, space));
  const std::string_view args =
      space == std::string_view::npos ? std::string_view() : Trim(trimmed.substr(space));
  const ParseContext ctx{source, record};
  auto no_args = [&](ControlCommand::Kind kind) {
    if (!args.empty()) throw InputError(source, record, name, "takes no arguments");
    c.kind = kind;
    return c;
  };
  if (name == "pause") return no_args(ControlCommand::Kind::kPause);
  if (name == "resume") return no_args(ControlCommand::Kind::kResume);
  if (name == "stop") return no_args(ControlCommand::Kind::kStop);
  if (name == "estop") return no_args(ControlCommand::Kind::kEstop);
  if (name == "release") return no_args(ControlCommand::Kind::kRelease);
  if (name == "status") return no_args(ControlCommand::Kind::kStatus);
  if (name == "takeover") {
    const auto f = SplitWhitespace(args);
    if (f.size() != 4)
      throw InputError(source, record, "takeover", "expected 4 values: VX VY VZ YAW_RATE");
    c.kind = ControlCommand::Kind::kTakeOver;
    c.velocity.velocity = Eigen::Vector3d(ParseDouble(f[0], ctx, "vx"), ParseDouble(f[1], ctx, "vy"),
                                          ParseDouble(f[2], ctx, "vz"));
    c.velocity.yaw_rate = ParseDouble(f[3], ctx, "yaw_rate");
    return c;
  }
  if (name == "goal") {
    if (args.empty()) throw InputError(source, record, "goal", "expected TX,TY,TZ,QW,QX,QY,QZ");
    try {
      c.world_from_body = ParsePoseString(std::string(args), source);
    } catch (const InputError& e) {
      throw InputError(source, record, e.field(), e.message());
    }
    c.kind = ControlCommand::Kind::kGoal;
    return c;
  }
  throw InputError(source, record, "command",
                   "unknown command '" + name.substr(0, 40) +
                       "' (pause, resume, stop, estop, takeover, release, goal, status)");
}

std::string TickStatusJson(const TickRecord& t) {
  nlohmann::json j;
  j["time"] = t.time;
  j["phase"] = t.phase;
  j["mode"] = t.mode;
  j["tracking"] = t.tracking;
  j["link"] = t.link;
  j["goal_index"] = t.goal_index;
  j["keyframes"] = t.keyframes;
  j["points"] = t.points;
  j["collisions"] = t.collisions;
  j["quality"] = t.quality;
  if (t.has_estimate) {
    j["est_position"] = {t.est_position.x(), t.est_position.y(), t.est_position.z()};
    j["est_yaw"] = t.est_yaw;
  } else {
    j["est_position"] = nullptr;
    j["est_yaw"] = nullptr;
  }
  j["target_position"] = {t.target_position.x(), t.target_position.y(), t.target_position.z()};
  j["target_yaw"] = t.target_yaw;
  return j.dump();
}

std::string ApplyControlCommand(const ControlCommand& command, FlightLoop* loop,
                                int64_t* next_goal_id, const TickRecord* last_tick) {
  using Kind = ControlCommand::Kind;
  switch (command.kind) {
    case Kind::kNone: return "";
    case Kind::kPause: loop->SetPaused(true); break;
    case Kind::kResume: loop->SetPaused(false); break;
    case Kind::kStop: loop->RequestStop(); break;
    case Kind::kEstop: loop->EmergencyStop(); break;
    case Kind::kTakeOver: loop->TakeOver(command.velocity); break;
    case Kind::kRelease: loop->ReleaseTakeOver(); break;
    case Kind::kGoal:
      loop->AddGoal(GoalsFromPoses({PoseRecord{(*next_goal_id)++, command.world_from_body}})[0]);
      break;
    case Kind::kStatus:
      return last_tick ? TickStatusJson(*last_tick) : "error: no tick yet";
  }
  return "ok";
}

// ---- the socket ---------------------------------------------------------------

namespace {

std::string Errno() { return std::strerror(errno); }

void SetNonBlocking(int fd) {
  const int flags = fcntl(fd, F_GETFL, 0);
  fcntl(fd, F_SETFL, flags | O_NONBLOCK);
  fcntl(fd, F_SETFD, FD_CLOEXEC);
}

}  // namespace

ControlSocket::ControlSocket(const std::string& path) : path_(path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof(addr.sun_path))
    throw InputError(path, "", "--control",
                     "a socket path must have 1 to " + std::to_string(sizeof(addr.sun_path) - 1) +
                         " bytes");
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  struct stat st{};
  if (lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode))
      throw InputError(path, "", "--control", "exists and is not a socket; not replaced");
    unlink(path.c_str());  // a stale socket of an earlier flight
  }
  listen_fd_ = socket(AF_UNIX, SOCK_STREAM, 0);
  if (listen_fd_ < 0) throw InputError(path, "", "--control", "socket: " + Errno());
  if (bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 ||
      listen(listen_fd_, 8) != 0) {
    const std::string e = Errno();
    close(listen_fd_);
    listen_fd_ = -1;
    throw InputError(path, "", "--control", "cannot listen: " + e);
  }
  SetNonBlocking(listen_fd_);
}

ControlSocket::~ControlSocket() {
  for (Client& c : clients_) close(c.fd);
  if (listen_fd_ >= 0) {
    close(listen_fd_);
    unlink(path_.c_str());
  }
}

int ControlSocket::Poll(const std::function<std::string(const std::string& line)>& handle) {
  for (;;) {
    const int fd = accept(listen_fd_, nullptr, nullptr);
    if (fd < 0) break;  // EAGAIN: nobody waiting (or a transient error)
    SetNonBlocking(fd);
    clients_.push_back(Client{fd, {}});
  }
  int handled = 0;
  for (size_t i = 0; i < clients_.size();) {
    Client& c = clients_[i];
    bool hung_up = false, broken = false;
    char buf[4096];
    for (;;) {
      const ssize_t n = recv(c.fd, buf, sizeof(buf), 0);
      if (n > 0) {
        c.buffer.append(buf, static_cast<size_t>(n));
        if (c.buffer.size() > (1u << 20)) broken = true;  // 1 MiB without a line end
        if (broken) break;
        continue;
      }
      if (n == 0) hung_up = true;  // lines it sent before closing still count
      else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) broken = true;
      break;
    }
    size_t start = 0;
    for (size_t nl; !broken && (nl = c.buffer.find('\n', start)) != std::string::npos;
         start = nl + 1) {
      const std::string reply = handle(c.buffer.substr(start, nl - start));
      ++handled;
      if (reply.empty()) continue;
      const std::string out = reply + "\n";
      // Replies are short; a client that cannot take one (its buffer full,
      // or gone) gets no more.
      if (send(c.fd, out.data(), out.size(), MSG_NOSIGNAL | MSG_DONTWAIT) !=
          static_cast<ssize_t>(out.size()))
        hung_up = true;
    }
    c.buffer.erase(0, start);
    if (hung_up || broken) {
      close(c.fd);
      clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));
    } else {
      ++i;
    }
  }
  return handled;
}

}  // namespace amloc::online
