#include "amloc/online/tello_link.h"

#include <chrono>
#include <cmath>

#include "amloc/core/logging.h"

namespace amloc::online {
namespace {

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

constexpr double kDeg = M_PI / 180.0;
constexpr double kMilliG = 9.80665e-3;  // m/s^2 per 0.001 g

std::string Fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.1f", v);
  return b;
}

}  // namespace

TelloLink::TelloLink(TelloLinkOptions options) : options_(std::move(options)) {
  drone_ = UdpEndpoint{options_.drone_host, options_.drone_port};
}

TelloLink::~TelloLink() { Shutdown(); }

std::string TelloLink::Describe() const {
  return "tello " + options_.drone_host + ":" + std::to_string(options_.drone_port) +
         " (state port " + std::to_string(options_.state_port) + ", video " +
         (options_.video ? "port " + std::to_string(options_.video_port) : std::string("off")) +
         (dry_run_ ? ", dry run" : "") + ")";
}

double TelloLink::Now() const { return start_ > 0 ? SteadySeconds() - start_ : 0.0; }

void TelloLink::Shutdown() {
  running_ = false;
  if (io_thread_.joinable()) io_thread_.join();
  if (video_) video_->Stop();
  command_socket_.Close();
  state_socket_.Close();
}

bool TelloLink::SendRaw(const std::string& text) {
  const bool ok = command_socket_.SendTo(drone_, text);
  std::lock_guard<std::mutex> lock(mutex_);
  last_send_time_ = Now();
  return ok;
}

bool TelloLink::Connect(std::string* error) {
  std::string resolved;
  if (!ResolveIpv4(options_.drone_host, &resolved)) {
    if (error != nullptr) *error = "tello: cannot resolve drone host '" + options_.drone_host + "'";
    return false;
  }
  drone_.host = resolved;
  std::string e;
  if (!command_socket_.Open("0.0.0.0", options_.command_local_port, &e) ||
      !state_socket_.Open("0.0.0.0", options_.state_port, &e)) {
    if (error != nullptr) *error = "tello: " + e;
    command_socket_.Close();
    return false;
  }
  start_ = SteadySeconds();
  running_ = true;
  io_thread_ = std::thread([this] { IoLoop(); });
  std::string reply;
  if (!Exchange("command", options_.command_timeout_s, options_.command_attempts, &reply, &e) ||
      ClassifyReply(reply) != TelloReplyKind::kOk) {
    if (error != nullptr) {
      *error = "tello: no 'ok' to 'command' from " + drone_.host + ":" +
               std::to_string(drone_.port) + " (" + (e.empty() ? reply : e) + ")";
    }
    Shutdown();
    return false;
  }
  if (options_.video) {
    if (!Exchange("streamon", options_.command_timeout_s, options_.command_attempts, &reply, &e) ||
        ClassifyReply(reply) != TelloReplyKind::kOk) {
      LOG(WARNING) << "tello: streamon not acknowledged (" << (e.empty() ? reply : e)
                   << "); continuing without video";
    } else {
      VideoSourceOptions v;
      v.url = UdpVideoUrl(options_.video_port);
      v.name = "tello video";
      v.queue_size = 30;  // the newest second at 30 fps
      v.open_timeout_s = 2.0;
      v.read_timeout_s = 1.0;
      v.latency_s = options_.video_latency_s;
      video_ = std::make_unique<StreamVideoSource>(v, [this] { return Now(); });
      video_->Start();
    }
  }
  std::lock_guard<std::mutex> lock(mutex_);
  state_.status = std::string("connected") + (dry_run_ ? " (dry run: never takes off)" : "");
  return true;
}

bool TelloLink::Exchange(const std::string& text, double timeout_s, int attempts,
                         std::string* reply, std::string* error) {
  std::lock_guard<std::mutex> exchange(exchange_mutex_);
  std::unique_lock<std::mutex> lock(mutex_);
  // A keep-alive's "ok" may still be on its way: let it arrive first.
  reply_cv_.wait_until(
      lock,
      std::chrono::steady_clock::now() +
          std::chrono::duration<double>(std::max(0.0, keepalive_reply_until_ - Now())),
      [&] { return keepalive_reply_until_ < 0 || Now() >= keepalive_reply_until_; });
  keepalive_reply_until_ = -1.0;
  awaiting_reply_ = true;
  for (int attempt = 0; attempt < std::max(1, attempts); ++attempt) {
    replies_.clear();
    lock.unlock();
    const bool sent = SendRaw(text);
    lock.lock();
    if (!sent) continue;
    const bool got = reply_cv_.wait_for(lock, std::chrono::duration<double>(timeout_s),
                                        [&] { return !replies_.empty(); });
    if (got) {
      *reply = replies_.front();
      replies_.pop_front();
      awaiting_reply_ = false;
      return true;
    }
    LOG(WARNING) << "tello: no reply to '" << text << "' within " << timeout_s << " s (attempt "
                 << attempt + 1 << " of " << attempts << ")";
  }
  awaiting_reply_ = false;
  if (error != nullptr) {
    *error = "no reply to '" + text + "' after " + std::to_string(std::max(1, attempts)) +
             " attempt(s) of " + Fmt(timeout_s) + " s";
  }
  return false;
}

bool TelloLink::StateHeightIs(const std::function<bool(double)>& test) {
  // Waits for a state packet newer than now (up to state_timeout_s).
  const double asked = Now();
  const double deadline = asked + options_.state_timeout_s;
  while (Now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (last_state_time_ > asked && state_.has_position) return test(state_.position.z());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

bool TelloLink::Takeoff(std::string* error) {
  if (dry_run_) {
    std::lock_guard<std::mutex> lock(mutex_);
    state_.status = "dry run: takeoff not sent";
    LOG(INFO) << "tello: " << state_.status;
    return true;
  }
  std::string reply, e;
  if (!Exchange("takeoff", options_.command_timeout_s, options_.command_attempts, &reply, &e)) {
    if (error != nullptr) *error = "tello: takeoff: " + e;
    return false;
  }
  if (ClassifyReply(reply) != TelloReplyKind::kOk) {
    // A retry after a lost "ok" is refused by a drone already in the air:
    // believe the state stream's height then.
    if (!StateHeightIs([](double h) { return h > 0.2; })) {
      if (error != nullptr) *error = "tello: takeoff refused: '" + reply + "'";
      return false;
    }
    LOG(WARNING) << "tello: takeoff answered '" << reply << "' but the state shows it airborne";
  }
  std::lock_guard<std::mutex> lock(mutex_);
  state_.flying = true;
  state_.armed = true;
  failsafe_landing_ = false;
  last_velocity_time_ = Now();
  current_rc_ = "rc 0 0 0 0";
  state_.status = "flying";
  return true;
}

bool TelloLink::Land(std::string* error) {
  if (dry_run_) {
    std::lock_guard<std::mutex> lock(mutex_);
    state_.status = "dry run: land not sent";
    return true;
  }
  std::string reply, e;
  if (!Exchange("land", options_.command_timeout_s, options_.command_attempts, &reply, &e)) {
    if (error != nullptr) *error = "tello: land: " + e;
    return false;
  }
  if (ClassifyReply(reply) != TelloReplyKind::kOk) {
    if (!StateHeightIs([](double h) { return h < 0.1; })) {
      if (error != nullptr) *error = "tello: land refused: '" + reply + "'";
      return false;
    }
    LOG(WARNING) << "tello: land answered '" << reply << "' but the state shows it on the ground";
  }
  std::lock_guard<std::mutex> lock(mutex_);
  state_.flying = false;
  state_.armed = false;
  state_.status = "landed";
  return true;
}

void TelloLink::EmergencyStop() {
  for (int i = 0; i < 3; ++i) SendRaw("emergency");
  std::lock_guard<std::mutex> lock(mutex_);
  state_.flying = false;
  state_.armed = false;
  state_.status = "emergency stop sent (motors off)";
  LOG(WARNING) << "tello: " << state_.status;
}

bool TelloLink::Go(int x_cm, int y_cm, int z_cm, int speed_cm_s, std::string* error) {
  std::string e;
  const std::string text = FormatGo(x_cm, y_cm, z_cm, speed_cm_s, &e);
  if (text.empty()) {
    if (error != nullptr) *error = "tello: " + e;
    return false;
  }
  if (dry_run_) {
    std::lock_guard<std::mutex> lock(mutex_);
    state_.status = "dry run: '" + text + "' not sent";
    return true;
  }
  // Not retried: a lost "ok" may mean the move was flown.
  const double distance =
      std::sqrt(double(x_cm) * x_cm + double(y_cm) * y_cm + double(z_cm) * z_cm);
  std::string reply;
  if (!Exchange(text, options_.command_timeout_s + distance / speed_cm_s, 1, &reply, &e)) {
    if (error != nullptr) *error = "tello: " + e;
    return false;
  }
  if (ClassifyReply(reply) != TelloReplyKind::kOk) {
    if (error != nullptr) *error = "tello: '" + text + "' refused: '" + reply + "'";
    return false;
  }
  return true;
}

bool TelloLink::SendVelocity(const VelocityCommand& command) {
  bool clamped = false;
  const TelloRc rc = RcFromVelocity(command, options_.rc_scale, &clamped);
  const std::string text = FormatRc(rc);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    last_velocity_time_ = Now();
    if (dry_run_) {
      state_.status = "dry run: '" + text + "' not sent";
      return true;
    }
    if (!state_.flying) {
      state_.status = "not flying: velocity command ignored";
      return false;
    }
    if (!state_.connected || failsafe_landing_) return false;  // fail-safe owns the drone
    current_rc_ = text;
    hover_sent_ = false;
    state_.status = clamped ? "velocity clamped to the rc range: " + text : "flying";
  }
  return SendRaw(text);
}

void TelloLink::Advance(double dt) {
  if (dt > 0) std::this_thread::sleep_for(std::chrono::duration<double>(dt));
}

std::vector<LinkFrame> TelloLink::PollFrames() {
  // The Tello stream carries no capture time: frames are stamped when
  // decoded, on this link's clock (video_source.h).
  return video_ ? video_->Poll() : std::vector<LinkFrame>{};
}

std::vector<LinkImu> TelloLink::PollImu() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<LinkImu> out;
  out.swap(imu_);
  return out;
}

LinkState TelloLink::State() const {
  std::lock_guard<std::mutex> lock(mutex_);
  LinkState s = state_;
  s.time = Now();
  return s;
}

// Called with mutex_ held.
void TelloLink::HandleState(const std::string& text, double now) {
  TelloState ts;
  if (!ParseTelloState(text, &ts)) {
    ++garbage_;
    return;
  }
  const double dt = last_state_time_ >= 0 ? now - last_state_time_ : 0.0;
  if (!state_.connected) {
    if (lost_since_ >= 0) {
      state_.status = "link back after " + Fmt(now - lost_since_) + " s" +
                      (failsafe_landing_ ? " (still landing)" : "");
      LOG(WARNING) << "tello: " << state_.status;
    }
    lost_since_ = -1.0;
  }
  state_.connected = true;
  last_state_time_ = now;
  if (auto bat = ts.Number("bat")) state_.battery = std::clamp(*bat / 100.0, 0.0, 1.0);
  if (auto yaw = ts.Number("yaw")) state_.yaw = -*yaw * kDeg;
  auto vgx = ts.Number("vgx"), vgy = ts.Number("vgy");
  if (vgx && vgy && dt > 0 && dt < 1.0) {
    // dm/s, take-off frame x forward, y right -> m/s, y left.
    state_.position.x() += *vgx * 0.1 * dt;
    state_.position.y() += -*vgy * 0.1 * dt;
  }
  if (auto h = ts.Number("h")) {
    state_.position.z() = *h / 100.0;
    state_.has_position = true;
    if (failsafe_landing_ && state_.flying && *h < 10.0) {
      // The fail-safe `land` was flown (its "ok" may have been lost).
      state_.flying = false;
      state_.armed = false;
      state_.status = "fail-safe landing done (height " + Fmt(*h / 100.0) + " m)";
      LOG(WARNING) << "tello: " << state_.status;
    }
  }
  auto agx = ts.Number("agx"), agy = ts.Number("agy"), agz = ts.Number("agz");
  auto roll = ts.Number("roll"), pitch = ts.Number("pitch"), yaw = ts.Number("yaw");
  if (agx && agy && agz) {
    LinkImu imu;
    imu.time = now;
    imu.dt = dt;
    imu.accel = Eigen::Vector3d(*agx, -*agy, -*agz) * kMilliG;  // FRD -> FLU
    if (roll && pitch && yaw) {
      // FRD roll/pitch/yaw (deg) -> FLU angles (rad): roll same, pitch and
      // yaw change sign.
      const Eigen::Vector3d att(*roll * kDeg, -*pitch * kDeg, -*yaw * kDeg);
      if (last_att_time_ >= 0 && now > last_att_time_) {
        Eigen::Vector3d d = att - last_att_;
        for (int i = 0; i < 3; ++i) d[i] = std::remainder(d[i], 2 * M_PI);
        imu.gyro = d / (now - last_att_time_);
      }
      last_att_ = att;
      last_att_time_ = now;
    }
    imu_.push_back(imu);
  }
}

void TelloLink::IoLoop() {
  std::vector<uint8_t> data;
  UdpEndpoint from;
  while (running_) {
    const std::vector<size_t> ready = WaitReadable({&command_socket_, &state_socket_}, 0.02);
    std::vector<std::string> to_send;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const double now = Now();
      for (size_t i : ready) {
        UdpSocket& s = i == 0 ? command_socket_ : state_socket_;
        while (s.Receive(&data, 0.0, &from)) {
          const std::string text(data.begin(), data.end());
          if (i == 0) {
            if (awaiting_reply_) {
              replies_.push_back(TrimReply(text));
              reply_cv_.notify_all();
            } else if (keepalive_reply_until_ >= 0) {
              keepalive_reply_until_ = -1.0;  // the keep-alive's answer
              reply_cv_.notify_all();
            } else {
              LOG(INFO) << "tello: unsolicited reply '" << TrimReply(text) << "'";
            }
          } else {
            HandleState(text, now);
          }
        }
      }
      // Link watch.
      const double silence = last_state_time_ >= 0 ? now - last_state_time_ : now;
      if (state_.connected && silence > options_.state_timeout_s) {
        state_.connected = false;
        lost_since_ = now - silence;
        state_.status = "link lost: no state for " + Fmt(silence) + " s";
        if (state_.flying && !dry_run_) {
          to_send.push_back("rc 0 0 0 0");
          current_rc_ = "rc 0 0 0 0";
          state_.status +=
              "; sent hover (rc 0 0 0 0), land after " + Fmt(options_.failsafe_land_after_s) + " s";
        }
        LOG(WARNING) << "tello: " << state_.status;
      }
      if (!state_.connected && lost_since_ >= 0 && state_.flying && !dry_run_ &&
          now - lost_since_ > options_.failsafe_land_after_s &&
          (last_land_sent_ < 0 || now - last_land_sent_ > 1.0)) {
        to_send.push_back("land");
        last_land_sent_ = now;
        if (!failsafe_landing_) {
          failsafe_landing_ = true;
          state_.status =
              "link lost for " + Fmt(now - lost_since_) + " s: fail-safe landing (land sent)";
          LOG(WARNING) << "tello: " << state_.status;
        }
      }
      // Velocity watchdog: the flight loop went quiet, hover.
      if (state_.flying && !dry_run_ && !hover_sent_ && last_velocity_time_ >= 0 &&
          now - last_velocity_time_ > options_.velocity_hold_s) {
        to_send.push_back("rc 0 0 0 0");
        current_rc_ = "rc 0 0 0 0";
        hover_sent_ = true;
        state_.status = "no velocity command for " + Fmt(now - last_velocity_time_) + " s: hover";
      }
      // Keep-alive.
      if (now - last_send_time_ > options_.keepalive_s && to_send.empty()) {
        if (state_.flying && !dry_run_) {
          to_send.push_back(current_rc_);
        } else if (!awaiting_reply_) {
          to_send.push_back("command");
          keepalive_reply_until_ = now + 1.0;
        }
      }
    }
    for (const std::string& t : to_send) SendRaw(t);
  }
}

}  // namespace amloc::online
