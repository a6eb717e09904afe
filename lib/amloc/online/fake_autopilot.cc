#include "amloc/online/fake_autopilot.h"

#include <chrono>
#include <cmath>

#include "amloc/core/logging.h"

namespace amloc::online {
namespace {

using namespace mavlink;  // NOLINT

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// PX4 custom mode: main mode in bits 16..23, sub mode in bits 24..31.
constexpr uint32_t Px4Mode(uint32_t main, uint32_t sub) { return (main << 16) | (sub << 24); }
constexpr uint32_t kPx4Manual = 1, kPx4Auto = 4, kPx4Offboard = 6;
constexpr uint32_t kPx4AutoTakeoff = 2, kPx4AutoLoiter = 3, kPx4AutoLand = 6;
// ArduCopter mode numbers.
constexpr uint32_t kApStabilize = 0, kApGuided = 4, kApLoiter = 5, kApLand = 9;

Eigen::Vector3d Clamp(const Eigen::Vector3d& v, double max_norm) {
  const double n = v.norm();
  return n > max_norm ? Eigen::Vector3d(v * (max_norm / n)) : v;
}

}  // namespace

FakeAutopilot::FakeAutopilot(FakeAutopilotOptions options)
    : options_(std::move(options)), rng_(options_.seed) {
  p_ = options_.start_ned;
  yaw_ = options_.yaw0_ned;
  telemetry_hz_ = options_.telemetry_hz;
  imu_hz_ = options_.imu_hz;
}

FakeAutopilot::~FakeAutopilot() { Stop(); }

double FakeAutopilot::Now() const { return SteadySeconds() - start_; }

bool FakeAutopilot::Start(std::string* error) {
  if (running_) return true;
  if (!socket_.Open(options_.bind_host, options_.port, error)) return false;
  if (options_.gcs_port > 0) {
    peer_ = UdpEndpoint{"127.0.0.1", options_.gcs_port};
    have_peer_ = true;
  }
  start_ = SteadySeconds();
  running_ = true;
  thread_ = std::thread([this] { Loop(); });
  return true;
}

void FakeAutopilot::Stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
  socket_.Close();
}

FakeAutopilotStatus FakeAutopilot::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  FakeAutopilotStatus s = counters_;
  s.armed = armed_;
  s.mode = ModeName();
  s.position_ned = p_;
  s.yaw_ned = yaw_;
  return s;
}

std::string FakeAutopilot::ModeName() const {
  switch (mode_) {
    case Mode::kManual:
      return options_.px4 ? "MANUAL" : "STABILIZE";
    case Mode::kOffboard:
      return "OFFBOARD";
    case Mode::kHold:
      return options_.px4 ? "HOLD" : "LOITER";
    case Mode::kTakeoff:
      return "TAKEOFF";
    case Mode::kLand:
      return "LAND";
    case Mode::kGuided:
      return "GUIDED";
  }
  return "?";
}

uint32_t FakeAutopilot::CustomMode() const {
  if (options_.px4) {
    switch (mode_) {
      case Mode::kOffboard:
        return Px4Mode(kPx4Offboard, 0);
      case Mode::kHold:
        return Px4Mode(kPx4Auto, kPx4AutoLoiter);
      case Mode::kTakeoff:
        return Px4Mode(kPx4Auto, kPx4AutoTakeoff);
      case Mode::kLand:
        return Px4Mode(kPx4Auto, kPx4AutoLand);
      default:
        return Px4Mode(kPx4Manual, 0);
    }
  }
  switch (mode_) {
    case Mode::kGuided:
      return kApGuided;
    case Mode::kHold:
      return kApLoiter;
    case Mode::kLand:
      return kApLand;
    default:
      return kApStabilize;
  }
}

// Called with mutex_ held.
template <typename Message>
void FakeAutopilot::Send(const Message& message) {
  if (silent_ || !have_peer_) return;
  if (options_.drop_fraction > 0 &&
      std::uniform_real_distribution<double>(0, 1)(rng_) < options_.drop_fraction) {
    ++seq_;  // a lost packet still used its sequence number
    return;
  }
  const std::vector<uint8_t> bytes =
      EncodeFrame(MakeFrame(message, seq_++, options_.sysid, options_.compid));
  socket_.SendTo(peer_, bytes.data(), bytes.size());
}

void FakeAutopilot::Say(uint8_t severity, const std::string& text) {
  StatusText st;
  st.severity = severity;
  st.text = text;
  Send(st);
  LOG(INFO) << "fake autopilot: " << text;
}

// Called with mutex_ held.
void FakeAutopilot::HandleCommand(const CommandLong& c, double now) {
  ++counters_.commands[c.command];
  uint8_t result = kMavResultAccepted;
  const bool on_ground = p_.z() >= options_.start_ned.z() - 0.05;
  switch (c.command) {
    case kMavCmdDoSetMode: {
      const auto custom = static_cast<uint32_t>(c.param[1]);
      if (options_.px4) {
        if (custom == kPx4Offboard) {
          // PX4 refuses OFFBOARD unless setpoints are already streaming.
          if (last_setpoint_ >= 0 && now - last_setpoint_ < options_.offboard_loss_s) {
            mode_ = Mode::kOffboard;
          } else {
            result = kMavResultDenied;
          }
        } else if (custom == kPx4Auto) {
          const auto sub = static_cast<uint32_t>(c.param[2]);
          mode_ = sub == kPx4AutoLand ? Mode::kLand : Mode::kHold;
        } else if (custom == kPx4Manual) {
          mode_ = Mode::kManual;
        } else {
          result = kMavResultUnsupported;
        }
      } else {
        if (custom == kApGuided)
          mode_ = Mode::kGuided;
        else if (custom == kApLoiter)
          mode_ = Mode::kHold;
        else if (custom == kApLand)
          mode_ = Mode::kLand;
        else if (custom == kApStabilize)
          mode_ = Mode::kManual;
        else
          result = kMavResultUnsupported;
      }
      break;
    }
    case kMavCmdComponentArmDisarm:
      if (c.param[0] == 1.0f) {
        armed_ = true;
        counters_.ever_armed = true;
      } else if (on_ground || c.param[1] == 21196.0f) {
        armed_ = false;  // forced disarm in the air: the vehicle falls (here: lands at once)
        p_.z() = options_.start_ned.z();
        v_.setZero();
      } else {
        result = kMavResultDenied;
      }
      break;
    case kMavCmdNavTakeoff:
      if (!armed_ || (!options_.px4 && mode_ != Mode::kGuided)) {
        result = kMavResultDenied;
      } else {
        // param7: altitude (ArduPilot: relative; PX4: AMSL, taken as
        // relative here); NaN: a default of 2.5 m.
        target_altitude_ = std::isfinite(c.param[6]) ? std::max(0.0f, c.param[6]) : 2.5;
        if (options_.px4) mode_ = Mode::kTakeoff;  // ArduPilot climbs in GUIDED
        takeoff_pending_ = true;
      }
      break;
    case kMavCmdSetMessageInterval: {
      const auto msgid = static_cast<uint32_t>(c.param[0]);
      const double interval_us = c.param[1];
      double* rate = msgid == LocalPositionNed::kId || msgid == Attitude::kId ? &telemetry_hz_
                     : msgid == HighresImu::kId                               ? &imu_hz_
                                                                              : nullptr;
      if (rate == nullptr || !std::isfinite(interval_us)) {
        result = kMavResultUnsupported;
      } else if (interval_us < 0) {
        *rate = 0.0;
      } else if (interval_us == 0) {
        *rate = msgid == HighresImu::kId ? options_.imu_hz : options_.telemetry_hz;
      } else {
        *rate = 1e6 / interval_us;
      }
      break;
    }
    case kMavCmdNavLand:
      if (!armed_)
        result = kMavResultDenied;
      else
        mode_ = Mode::kLand;
      break;
    default:
      result = kMavResultUnsupported;
  }
  CommandAck ack;
  ack.command = c.command;
  ack.result = result;
  Send(ack);
}

// Called with mutex_ held.
void FakeAutopilot::Handle(const Frame& frame, const UdpEndpoint& from, double now) {
  if (!have_peer_ || options_.gcs_port == 0) {
    peer_ = from;
    have_peer_ = true;
  }
  switch (frame.msgid) {
    case Heartbeat::kId:
      ++counters_.gcs_heartbeats;
      break;
    case SetPositionTargetLocalNed::kId:
      setpoint_ = SetPositionTargetLocalNed::Unpack(frame.payload);
      last_setpoint_ = now;
      ++counters_.setpoints;
      break;
    case CommandLong::kId:
      HandleCommand(CommandLong::Unpack(frame.payload), now);
      break;
    case VisionPositionEstimate::kId: {
      const VisionPositionEstimate v = VisionPositionEstimate::Unpack(frame.payload);
      counters_.last_vision = {v.x, v.y, v.z, v.roll, v.pitch, v.yaw};
      ++counters_.vision_estimates;
      break;
    }
    default:
      break;
  }
}

// Called with mutex_ held.
void FakeAutopilot::Step(double dt, double now) {
  const double ground = options_.start_ned.z();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  double yaw_rate = 0.0;
  if (armed_) {
    const bool follows_setpoints = mode_ == Mode::kOffboard || mode_ == Mode::kGuided;
    if (mode_ == Mode::kOffboard && now - last_setpoint_ > options_.offboard_loss_s) {
      mode_ = Mode::kHold;
      ++counters_.offboard_losses;
      Say(4, "Offboard lost: switching to Hold");
    } else if (takeoff_pending_) {
      const double climbed = ground - p_.z();
      if (climbed < target_altitude_) {
        v.z() = -options_.climb_speed_mps;
      } else {
        takeoff_pending_ = false;
        if (mode_ == Mode::kTakeoff) mode_ = Mode::kHold;
      }
    } else if (follows_setpoints && last_setpoint_ >= 0 &&
               (mode_ == Mode::kOffboard || now - last_setpoint_ < 3.0)) {
      const SetPositionTargetLocalNed& s = setpoint_;
      if ((s.type_mask & kIgnoreVelocity) == 0) {
        Eigen::Vector3d sv(s.vx, s.vy, s.vz);
        if (s.coordinate_frame == kMavFrameBodyOffsetNed ||
            s.coordinate_frame == kMavFrameBodyNed) {
          const double c = std::cos(yaw_), sn = std::sin(yaw_);
          sv = Eigen::Vector3d(c * s.vx - sn * s.vy, sn * s.vx + c * s.vy, s.vz);
        }
        v = sv;
      } else if ((s.type_mask & kIgnorePosition) == 0 && s.coordinate_frame == kMavFrameLocalNed) {
        v = Clamp(3.0 * (Eigen::Vector3d(s.x, s.y, s.z) - p_), options_.climb_speed_mps);
      }
      if ((s.type_mask & kIgnoreYawRate) == 0) yaw_rate = s.yaw_rate;
    } else if (mode_ == Mode::kLand) {
      v.z() = options_.land_speed_mps;
    }
  }
  p_ += v * dt;
  yaw_ = std::remainder(yaw_ + yaw_rate * dt, 2 * M_PI);
  if (p_.z() >= ground) {
    p_.z() = ground;
    if (v.z() > 0) v.z() = 0;
    if (armed_ && mode_ == Mode::kLand) {
      armed_ = false;  // landed: disarm
      Say(6, "Landing detected: disarmed");
    }
  }
  v_ = v;
  yaw_rate_ = yaw_rate;
}

void FakeAutopilot::Loop() {
  Parser parser;
  std::vector<uint8_t> data;
  UdpEndpoint from;
  double last_step = Now(), last_hb = -1.0, last_tm = -1.0;
  while (running_) {
    const bool got = socket_.Receive(&data, 0.002, &from);
    std::lock_guard<std::mutex> lock(mutex_);
    const double now = Now();
    if (got && !(options_.drop_fraction > 0 &&
                 std::uniform_real_distribution<double>(0, 1)(rng_) < options_.drop_fraction)) {
      parser.Reset();
      parser.Feed(data);
      Frame frame;
      while (parser.Next(&frame)) Handle(frame, from, now);
    }
    Step(now - last_step, now);
    last_step = now;
    if (last_hb < 0 || now - last_hb >= 1.0 / options_.heartbeat_hz) {
      last_hb = now;
      Heartbeat hb;
      hb.type = kMavTypeQuadrotor;
      hb.autopilot = options_.px4 ? kMavAutopilotPx4 : kMavAutopilotArdupilotMega;
      hb.base_mode = kMavModeFlagCustomModeEnabled | (armed_ ? kMavModeFlagSafetyArmed : 0);
      hb.custom_mode = CustomMode();
      hb.system_status = armed_ ? kMavStateActive : kMavStateStandby;
      Send(hb);
    }
    if (telemetry_hz_ > 0 && (last_tm < 0 || now - last_tm >= 1.0 / telemetry_hz_)) {
      last_tm = now;
      LocalPositionNed lp;
      lp.time_boot_ms = static_cast<uint32_t>(now * 1000);
      lp.x = static_cast<float>(p_.x());
      lp.y = static_cast<float>(p_.y());
      lp.z = static_cast<float>(p_.z());
      lp.vx = static_cast<float>(v_.x());
      lp.vy = static_cast<float>(v_.y());
      lp.vz = static_cast<float>(v_.z());
      Send(lp);
      Attitude a;
      a.time_boot_ms = lp.time_boot_ms;
      a.yaw = static_cast<float>(yaw_);
      a.yawspeed = static_cast<float>(yaw_rate_);
      Send(a);
    }
    if (imu_hz_ > 0 && (last_imu_ < 0 || now - last_imu_ >= 1.0 / imu_hz_)) {
      constexpr double kGravity = 9.80665;
      const double dt = last_imu_ < 0 ? 0.0 : now - last_imu_;
      const Eigen::Vector3d a_ned =
          dt > 0 ? Eigen::Vector3d((v_ - imu_velocity_) / dt) : Eigen::Vector3d::Zero();
      const Eigen::Vector3d f_ned = a_ned - Eigen::Vector3d(0, 0, kGravity);
      const double c = std::cos(yaw_), sn = std::sin(yaw_);
      // Rz(yaw)' f: NED -> level FRD body.
      const Eigen::Vector3d f_frd(c * f_ned.x() + sn * f_ned.y(), -sn * f_ned.x() + c * f_ned.y(),
                                  f_ned.z());
      HighresImu m;
      m.time_usec = static_cast<uint64_t>(now * 1e6);
      m.xacc = static_cast<float>(f_frd.x());
      m.yacc = static_cast<float>(f_frd.y());
      m.zacc = static_cast<float>(f_frd.z());
      m.zgyro = static_cast<float>(yaw_rate_);
      m.fields_updated = kHighresImuUpdatedAcc | kHighresImuUpdatedGyro;
      last_imu_ = now;
      imu_velocity_ = v_;
      Send(m);
    }
  }
}

}  // namespace amloc::online
