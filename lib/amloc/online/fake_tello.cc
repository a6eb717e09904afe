#include "amloc/online/fake_tello.h"

#include <chrono>
#include <cmath>
#include <cstdio>

#include "amloc/core/logging.h"

namespace amloc::online {
namespace {

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

FakeTello::FakeTello(FakeTelloOptions options)
    : options_(std::move(options)), rng_(options_.seed) {}

FakeTello::~FakeTello() { Stop(); }

double FakeTello::Now() const { return SteadySeconds() - start_time_; }

bool FakeTello::Start(std::string* error) {
  if (running_) return true;
  if (!socket_.Open(options_.bind_host, options_.command_port, error)) return false;
  start_time_ = SteadySeconds();
  running_ = true;
  thread_ = std::thread([this] { Loop(); });
  return true;
}

void FakeTello::Stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
  socket_.Close();
}

void FakeTello::set_state_port(int port) {
  std::lock_guard<std::mutex> lock(mutex_);
  options_.state_port = port;
}

void FakeTello::set_drop_fraction(double f) {
  std::lock_guard<std::mutex> lock(mutex_);
  options_.drop_fraction = f;
}

FakeTelloPose FakeTello::pose() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return pose_;
}

std::vector<std::string> FakeTello::received() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return received_;
}

bool FakeTello::ReceivedCommand(const std::string& word) const {
  std::lock_guard<std::mutex> lock(mutex_);
  for (const std::string& r : received_) {
    if (r == word || r.rfind(word + " ", 0) == 0) return true;
  }
  return false;
}

// Called with mutex_ held.
void FakeTello::Send(const UdpEndpoint& to, const std::string& text) {
  if (silent_) return;
  if (options_.drop_fraction > 0 &&
      std::uniform_real_distribution<double>(0, 1)(rng_) < options_.drop_fraction) {
    return;
  }
  socket_.SendTo(to, text);
}

void FakeTello::Land() {
  pose_.flying = false;
  pose_.position.z() = 0.0;
  rc_ = TelloRc{};
}

// Called with mutex_ held.
void FakeTello::Handle(const std::string& raw, const UdpEndpoint& from, double now) {
  const std::string text = TrimReply(raw);
  received_.push_back(text);
  last_command_time_ = now;
  if (text == "command") {
    sdk_mode_ = true;
    client_ = from;
    Send(from, "ok");
    return;
  }
  if (!sdk_mode_) return;  // a Tello outside SDK mode ignores text commands
  client_ = from;
  TelloRc rc;
  if (text.rfind("rc", 0) == 0) {
    if (ParseRc(text, &rc) && pose_.flying) rc_ = rc;
    return;  // rc has no reply
  }
  if (text == "takeoff") {
    if (pose_.flying) {
      Send(from, "error Motor stop");  // what some firmware answers; any error will do
      return;
    }
    pose_.flying = true;
    pose_.position.z() = options_.takeoff_height_m;
    flight_start_ = now;
    pending_takeoff_reply_ = now + options_.takeoff_time_s;
    return;
  }
  if (text == "land" || text == "emergency") {
    Land();
    Send(from, "ok");
    return;
  }
  if (text.rfind("go", 0) == 0) {
    int x, y, z, speed;
    std::string error;
    if (!pose_.flying) {
      Send(from, "error Not flying");
    } else if (!ParseGo(text, &x, &y, &z, &speed, &error)) {
      Send(from, "error " + error);
    } else {
      // Flown at once (body frame: x forward, y left, z up).
      const double c = std::cos(pose_.yaw), s = std::sin(pose_.yaw);
      pose_.position += Eigen::Vector3d(c * x - s * y, s * x + c * y, z) / 100.0;
      pose_.position.z() = std::max(0.1, pose_.position.z());
      Send(from, "ok");
    }
    return;
  }
  if (text == "streamon" || text == "streamoff" || text == "stop" || text.rfind("speed ", 0) == 0) {
    if (text == "stop") rc_ = TelloRc{};
    Send(from, "ok");
    return;
  }
  if (text == "battery?") {
    Send(from, std::to_string(static_cast<int>(std::round(options_.battery * 100))));
    return;
  }
  Send(from, "error");
}

void FakeTello::Loop() {
  std::vector<uint8_t> data;
  UdpEndpoint from;
  double last_tick = Now();
  while (running_) {
    const bool got = socket_.Receive(&data, 0.005, &from);
    std::lock_guard<std::mutex> lock(mutex_);
    const double now = Now();
    if (got) {
      const bool drop = options_.drop_fraction > 0 &&
                        std::uniform_real_distribution<double>(0, 1)(rng_) < options_.drop_fraction;
      if (!drop) Handle(std::string(data.begin(), data.end()), from, now);
    }
    const double dt = now - last_tick;
    last_tick = now;
    if (pose_.flying) {
      const VelocityCommand v = VelocityFromRc(rc_, options_.rc_scale);
      const double c = std::cos(pose_.yaw), s = std::sin(pose_.yaw);
      pose_.position.x() += (c * v.velocity.x() - s * v.velocity.y()) * dt;
      pose_.position.y() += (s * v.velocity.x() + c * v.velocity.y()) * dt;
      pose_.position.z() = std::max(0.1, pose_.position.z() + v.velocity.z() * dt);
      pose_.yaw = std::remainder(pose_.yaw + v.yaw_rate * dt, 2 * M_PI);
      if (now - last_command_time_ > options_.auto_land_s) {
        LOG(INFO) << "fake tello: no command for " << options_.auto_land_s << " s: auto-landing";
        Land();
        ++auto_lands_;
      }
    }
    if (pending_takeoff_reply_ >= 0 && now >= pending_takeoff_reply_) {
      pending_takeoff_reply_ = -1.0;
      Send(client_, "ok");
    }
    if (sdk_mode_ && options_.state_port > 0 && options_.state_rate_hz > 0 &&
        (last_state_time_ < 0 || now - last_state_time_ >= 1.0 / options_.state_rate_hz)) {
      last_state_time_ = now;
      const VelocityCommand v =
          pose_.flying ? VelocityFromRc(rc_, options_.rc_scale) : VelocityCommand{};
      const double c = std::cos(pose_.yaw), s = std::sin(pose_.yaw);
      // Take-off frame velocity (x forward, y left, z up) -> vg* (dm/s,
      // x forward, y right, z down).
      const double wx = c * v.velocity.x() - s * v.velocity.y();
      const double wy = s * v.velocity.x() + c * v.velocity.y();
      char line[512];
      std::snprintf(line, sizeof(line),
                    "mid:-1;x:0;y:0;z:0;mpry:0,0,0;pitch:0;roll:0;yaw:%d;vgx:%d;vgy:%d;vgz:%d;"
                    "templ:60;temph:62;tof:%d;h:%d;bat:%d;baro:%.2f;time:%d;agx:0.00;agy:0.00;"
                    "agz:-1000.00;\r\n",
                    static_cast<int>(std::lround(-pose_.yaw * 180.0 / M_PI)),
                    static_cast<int>(std::lround(wx * 10)), static_cast<int>(std::lround(-wy * 10)),
                    static_cast<int>(std::lround(-v.velocity.z() * 10)),
                    static_cast<int>(std::lround(pose_.position.z() * 100 + 10)),
                    static_cast<int>(std::lround(pose_.position.z() * 100)),
                    static_cast<int>(std::lround(options_.battery * 100)), pose_.position.z(),
                    pose_.flying ? static_cast<int>(now - flight_start_) : 0);
      if (!silent_) ++state_sent_;
      Send(UdpEndpoint{client_.host, options_.state_port}, line);
    }
  }
}

}  // namespace amloc::online
