#include "amloc/online/mavlink_link.h"

#include <chrono>
#include <cmath>
#include <limits>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"

namespace amloc::online {
namespace {

using namespace mavlink;  // NOLINT: the message names read better unqualified here

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string Fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.1f", v);
  return b;
}

constexpr uint32_t kPx4MainOffboard = 6;
constexpr uint32_t kArduCopterGuided = 4;
constexpr uint16_t kVelocityYawRateMask = kIgnorePosition | kIgnoreAcceleration | kIgnoreYaw;
constexpr uint16_t kPositionYawMask = kIgnoreVelocity | kIgnoreAcceleration | kIgnoreYawRate;

std::string CommandName(uint16_t c) {
  switch (c) {
    case kMavCmdNavLand:
      return "NAV_LAND";
    case kMavCmdNavTakeoff:
      return "NAV_TAKEOFF";
    case kMavCmdDoSetMode:
      return "DO_SET_MODE";
    case kMavCmdComponentArmDisarm:
      return "COMPONENT_ARM_DISARM";
    default:
      return "MAV_CMD " + std::to_string(c);
  }
}

}  // namespace

std::string AutopilotModeName(AutopilotFlavour flavour, uint32_t custom_mode) {
  if (flavour == AutopilotFlavour::kPx4) {
    const uint32_t main = (custom_mode >> 16) & 0xFF, sub = (custom_mode >> 24) & 0xFF;
    static const char* kMain[] = {"?",    "MANUAL",   "ALTCTL",     "POSCTL",   "AUTO",
                                  "ACRO", "OFFBOARD", "STABILIZED", "RATTITUDE"};
    static const char* kAuto[] = {"?", "READY", "TAKEOFF", "LOITER", "MISSION", "RTL", "LAND"};
    std::string name = main < 9 ? kMain[main] : "MAIN_" + std::to_string(main);
    if (main == 4) name += std::string(".") + (sub < 7 ? kAuto[sub] : std::to_string(sub).c_str());
    return name;
  }
  if (flavour == AutopilotFlavour::kArduPilot) {
    switch (custom_mode) {
      case 0:
        return "STABILIZE";
      case 2:
        return "ALT_HOLD";
      case 3:
        return "AUTO";
      case 4:
        return "GUIDED";
      case 5:
        return "LOITER";
      case 6:
        return "RTL";
      case 9:
        return "LAND";
      case 16:
        return "POSHOLD";
      case 17:
        return "BRAKE";
      default:
        return "MODE_" + std::to_string(custom_mode);
    }
  }
  return "MODE_" + std::to_string(custom_mode);
}

std::string AutopilotFlavourName(AutopilotFlavour f) {
  switch (f) {
    case AutopilotFlavour::kPx4:
      return "PX4";
    case AutopilotFlavour::kArduPilot:
      return "ArduPilot";
    default:
      return "unknown";
  }
}

MavlinkLink::MavlinkLink(MavlinkLinkOptions options) : options_(std::move(options)) {}

MavlinkLink::~MavlinkLink() { Shutdown(); }

std::string MavlinkLink::Describe() const {
  return "mavlink udp listen :" + std::to_string(options_.local_port) + " autopilot " +
         options_.autopilot_host + ":" +
         (options_.autopilot_port != 0 ? std::to_string(options_.autopilot_port) : "learnt") +
         " (" + AutopilotFlavourName(flavour()) +
         (options_.video_url.empty() ? ", no video" : ", video " + options_.video_url) +
         (dry_run_ ? ", dry run" : "") + ")";
}

Camera MavlinkLink::camera() const {
  if (options_.camera.params.empty() || options_.camera.width <= 0) {
    throw InputError("--link", "", "camera",
                     "mavlink: this link carries no camera (MAVLink has no video): give the "
                     "vehicle's video stream with --video URL and its intrinsics with "
                     "--camera FILE; a flight needs both");
  }
  return options_.camera;
}

std::vector<LinkFrame> MavlinkLink::PollFrames() {
  return video_ ? video_->Poll() : std::vector<LinkFrame>{};
}

std::vector<LinkImu> MavlinkLink::PollImu() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<LinkImu> out;
  out.swap(imu_);
  return out;
}

std::vector<LinkOdometry> MavlinkLink::PollOdometry() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<LinkOdometry> out;
  out.swap(odometry_);
  return out;
}

VideoSourceStats MavlinkLink::video_stats() const {
  return video_ ? video_->stats() : VideoSourceStats{};
}

double MavlinkLink::Now() const { return start_ > 0 ? SteadySeconds() - start_ : 0.0; }

AutopilotFlavour MavlinkLink::flavour() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return flavour_;
}

void MavlinkLink::Shutdown() {
  if (video_) video_->Stop();
  running_ = false;
  if (io_thread_.joinable()) io_thread_.join();
  socket_.Close();
}

template <typename Message>
bool MavlinkLink::SendMessage(const Message& message) {
  UdpEndpoint to;
  std::vector<uint8_t> bytes;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!have_autopilot_) return false;
    to = autopilot_;
    bytes = EncodeFrame(MakeFrame(message, seq_++, options_.sysid, options_.compid));
  }
  return socket_.SendTo(to, bytes.data(), bytes.size());
}

bool MavlinkLink::Connect(std::string* error) {
  std::string e;
  if (!socket_.Open("0.0.0.0", options_.local_port, &e)) {
    if (error != nullptr) *error = "mavlink: " + e;
    return false;
  }
  if (options_.autopilot_port != 0) {
    std::string host;
    if (!ResolveIpv4(options_.autopilot_host, &host)) {
      if (error != nullptr) *error = "mavlink: cannot resolve '" + options_.autopilot_host + "'";
      socket_.Close();
      return false;
    }
    autopilot_ = UdpEndpoint{host, options_.autopilot_port};
    have_autopilot_ = true;
  }
  start_ = SteadySeconds();
  running_ = true;
  io_thread_ = std::thread([this] { IoLoop(); });
  const double deadline = Now() + options_.connect_timeout_s;
  bool connected = false;
  while (!connected && Now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (state_.connected) {
        state_.status = "connected to " + AutopilotFlavourName(flavour_) + " system " +
                        std::to_string(target_system_) + (dry_run_ ? " (dry run: never arms)" : "");
        LOG(INFO) << "mavlink: " << state_.status;
        connected = true;
        break;
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (connected) {
    RequestStreams();
    if (!options_.video_url.empty()) {
      VideoSourceOptions v;
      v.url = options_.video_url;
      v.name = "mavlink video";
      if (!options_.camera.params.empty() && options_.camera.width > 0) {
        v.width = options_.camera.width;
        v.height = options_.camera.height;
      }
      v.open_timeout_s = options_.video_open_timeout_s;
      v.read_timeout_s = options_.video_read_timeout_s;
      v.reopen_delay_s = options_.video_reopen_delay_s;
      v.queue_size = options_.video_queue_size;
      v.latency_s = options_.video_latency_s;
      video_ = std::make_unique<StreamVideoSource>(v, [this] { return Now(); });
      video_->Start();
    }
    return true;
  }
  if (error != nullptr) {
    *error = "mavlink: no HEARTBEAT from an autopilot on UDP port " +
             std::to_string(socket_.local_port()) + " within " + Fmt(options_.connect_timeout_s) +
             " s";
  }
  Shutdown();
  return false;
}

bool MavlinkLink::Command(uint16_t command, const std::array<float, 7>& params,
                          std::string* error) {
  std::lock_guard<std::mutex> one(command_mutex_);
  CommandLong c;
  c.param = params;
  c.command = command;
  for (int attempt = 0; attempt < std::max(1, options_.command_attempts); ++attempt) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      c.target_system = target_system_;
      c.target_component = target_component_;
      awaiting_ack_ = true;
      awaited_command_ = command;
      got_ack_ = false;
    }
    c.confirmation = static_cast<uint8_t>(attempt);
    SendMessage(c);
    std::unique_lock<std::mutex> lock(mutex_);
    double wait = options_.ack_timeout_s;
    while (true) {
      const bool got =
          ack_cv_.wait_for(lock, std::chrono::duration<double>(wait), [&] { return got_ack_; });
      if (!got) break;
      if (ack_.result == kMavResultInProgress) {  // keep waiting for the final result
        got_ack_ = false;
        wait = options_.ack_timeout_s;
        continue;
      }
      awaiting_ack_ = false;
      if (ack_.result == kMavResultAccepted) return true;
      if (error != nullptr) {
        *error = "mavlink: " + CommandName(command) + " refused: " + MavResultName(ack_.result);
      }
      return false;
    }
    awaiting_ack_ = false;
    LOG(WARNING) << "mavlink: no COMMAND_ACK for " << CommandName(command) << " (attempt "
                 << attempt + 1 << ")";
  }
  if (error != nullptr) {
    *error = "mavlink: no COMMAND_ACK for " + CommandName(command) + " after " +
             std::to_string(options_.command_attempts) + " attempt(s) of " +
             Fmt(options_.ack_timeout_s) + " s";
  }
  return false;
}

void MavlinkLink::RequestStreams() {
  if (dry_run_) return;
  const std::pair<uint32_t, double> streams[] = {
      {LocalPositionNed::kId, options_.telemetry_request_hz},
      {Attitude::kId, options_.telemetry_request_hz},
      {HighresImu::kId, options_.imu_request_hz}};
  for (const auto& [msgid, hz] : streams) {
    if (!(hz > 0)) continue;
    CommandLong c;
    c.command = kMavCmdSetMessageInterval;
    c.param[0] = static_cast<float>(msgid);
    c.param[1] = static_cast<float>(1e6 / hz);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      c.target_system = target_system_;
      c.target_component = target_component_;
    }
    SendMessage(c);
  }
  LOG(INFO) << "mavlink: asked for LOCAL_POSITION_NED and ATTITUDE at "
            << options_.telemetry_request_hz << " Hz, HIGHRES_IMU at " << options_.imu_request_hz
            << " Hz (SET_MESSAGE_INTERVAL)";
}

bool MavlinkLink::WaitAltitude(double altitude_m, std::string* error) {
  const double deadline = Now() + options_.takeoff_timeout_s;
  while (Now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const double climbed = frame_.origin_ned.z() - local_ned_.z();
      if (climbed >= 0.9 * altitude_m) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (error != nullptr) {
    *error = "mavlink: take-off altitude " + Fmt(altitude_m) + " m not reached within " +
             Fmt(options_.takeoff_timeout_s) + " s";
  }
  return false;
}

bool MavlinkLink::Takeoff(std::string* error) {
  AutopilotFlavour flavour;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (dry_run_) {
      state_.status = "dry run: no mode switch, arm or takeoff sent";
      LOG(INFO) << "mavlink: " << state_.status;
      return true;
    }
    if (!state_.connected) {
      if (error != nullptr) *error = "mavlink: takeoff: link not connected";
      return false;
    }
    if (!have_local_) {
      if (error != nullptr)
        *error = "mavlink: takeoff: no LOCAL_POSITION_NED from the autopilot yet";
      return false;
    }
    flavour = flavour_;
    frame_.origin_ned = local_ned_;
    frame_.yaw0_ned = yaw_ned_;
    frame_set_ = true;
    failsafe_landing_ = false;
    odometry_.clear();  // in the previous take-off frame
  }
  const float alt = static_cast<float>(options_.takeoff_altitude_m);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::string e;
  if (flavour == AutopilotFlavour::kPx4) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      setpoint_ = SetPositionTargetLocalNed{};
      setpoint_.coordinate_frame = kMavFrameLocalNed;
      setpoint_.type_mask = kPositionYawMask;
      setpoint_.x = static_cast<float>(frame_.origin_ned.x());
      setpoint_.y = static_cast<float>(frame_.origin_ned.y());
      setpoint_.z = static_cast<float>(frame_.origin_ned.z() - options_.takeoff_altitude_m);
      setpoint_.yaw = static_cast<float>(frame_.yaw0_ned);
      setpoint_mode_ = SetpointMode::kPosition;
      state_.status = "streaming setpoints before OFFBOARD";
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(options_.pre_stream_s));
    if (!Command(kMavCmdDoSetMode, {kMavModeFlagCustomModeEnabled, kPx4MainOffboard, 0, 0, 0, 0, 0},
                 &e) ||
        !Command(kMavCmdComponentArmDisarm, {1, 0, 0, 0, 0, 0, 0}, &e)) {
      std::lock_guard<std::mutex> lock(mutex_);
      setpoint_mode_ = SetpointMode::kNone;
      if (error != nullptr) *error = e;
      return false;
    }
  } else if (flavour == AutopilotFlavour::kArduPilot) {
    if (!Command(kMavCmdDoSetMode,
                 {kMavModeFlagCustomModeEnabled, kArduCopterGuided, 0, 0, 0, 0, 0}, &e) ||
        !Command(kMavCmdComponentArmDisarm, {1, 0, 0, 0, 0, 0, 0}, &e) ||
        !Command(kMavCmdNavTakeoff, {0, 0, 0, nan, nan, nan, alt}, &e)) {
      if (error != nullptr) *error = e;
      return false;
    }
  } else {
    if (error != nullptr)
      *error = "mavlink: takeoff: unknown autopilot (neither PX4 nor ArduPilot)";
    return false;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    state_.status = "armed, climbing to " + Fmt(options_.takeoff_altitude_m) + " m";
  }
  if (!WaitAltitude(options_.takeoff_altitude_m, &e)) {
    if (error != nullptr) *error = e;
    return false;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  setpoint_ = SetPositionTargetLocalNed{};
  setpoint_.coordinate_frame = kMavFrameBodyOffsetNed;
  setpoint_.type_mask = kVelocityYawRateMask;
  setpoint_mode_ = SetpointMode::kVelocity;
  last_velocity_time_ = Now();
  state_.flying = true;
  state_.status = "flying (" + AutopilotFlavourName(flavour) + ")";
  return true;
}

bool MavlinkLink::Land(std::string* error) {
  if (dry_run_) {
    std::lock_guard<std::mutex> lock(mutex_);
    state_.status = "dry run: land not sent";
    return true;
  }
  std::string e;
  if (!Command(kMavCmdNavLand, {0, 0, 0, std::numeric_limits<float>::quiet_NaN(), 0, 0, 0}, &e)) {
    // A retry after a lost ACK can be refused by a vehicle that has landed
    // and disarmed meanwhile: the next heartbeats tell.
    const double deadline = Now() + options_.link_timeout_s;
    while (Now() < deadline) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!state_.armed) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::lock_guard<std::mutex> lock(mutex_);
    if (state_.connected && !state_.armed) {
      setpoint_mode_ = SetpointMode::kNone;
      state_.flying = false;
      state_.status = "landed (NAV_LAND: " + e + ", but the vehicle is disarmed)";
      return true;
    }
    if (error != nullptr) *error = e;
    return false;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  setpoint_mode_ = SetpointMode::kNone;
  state_.status = "landing";
  return true;
}

void MavlinkLink::EmergencyStop() {
  CommandLong c;
  c.command = kMavCmdComponentArmDisarm;
  c.param[0] = 0;
  c.param[1] = 21196;  // force disarm, even in flight
  {
    std::lock_guard<std::mutex> lock(mutex_);
    c.target_system = target_system_;
    c.target_component = target_component_;
    setpoint_mode_ = SetpointMode::kNone;
    state_.status = "emergency stop sent (force disarm)";
  }
  for (int i = 0; i < 3; ++i) SendMessage(c);
  LOG(WARNING) << "mavlink: emergency stop sent (force disarm)";
}

bool MavlinkLink::SendVelocity(const VelocityCommand& command) {
  bool clamped = false;
  const VelocityCommand v = ClampVelocity(command, options_.max_speed, options_.max_vertical_speed,
                                          options_.max_yaw_rate, &clamped);
  std::lock_guard<std::mutex> lock(mutex_);
  last_velocity_time_ = Now();
  if (dry_run_) {
    state_.status = "dry run: velocity not sent";
    return true;
  }
  if (!state_.flying || setpoint_mode_ != SetpointMode::kVelocity) {
    state_.status = "not flying: velocity command ignored";
    return false;
  }
  if (!state_.connected || failsafe_landing_ || mode_lost_) return false;
  // Body FLU -> MAV_FRAME_BODY_OFFSET_NED (FRD axes, yaw rate clockwise).
  const Eigen::Vector3d frd = FrdFromFlu(v.velocity);
  setpoint_.vx = static_cast<float>(frd.x());
  setpoint_.vy = static_cast<float>(frd.y());
  setpoint_.vz = static_cast<float>(frd.z());
  setpoint_.yaw_rate = static_cast<float>(-v.yaw_rate);
  hover_ = false;
  state_.status = clamped ? "velocity clamped to the link's limits" : "flying";
  return true;
}

void MavlinkLink::SendVisionPose(double time, const Rigid3d& world_from_body) {
  VisionPositionEstimate m;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!frame_set_ || dry_run_) return;
    const Eigen::Vector3d p = frame_.NedFromWorld(world_from_body.translation);
    const Eigen::Vector3d rpy = RollPitchYawFromRotation(
        frame_.NedFrdFromWorldFlu(world_from_body.rotation.toRotationMatrix()));
    m.usec = static_cast<uint64_t>(std::max(0.0, time) * 1e6);
    m.x = static_cast<float>(p.x());
    m.y = static_cast<float>(p.y());
    m.z = static_cast<float>(p.z());
    m.roll = static_cast<float>(rpy.x());
    m.pitch = static_cast<float>(rpy.y());
    m.yaw = static_cast<float>(rpy.z());
    m.covariance.fill(0.0f);
    m.covariance[0] = std::numeric_limits<float>::quiet_NaN();  // unknown
  }
  SendMessage(m);
}

void MavlinkLink::Advance(double dt) {
  if (dt > 0) std::this_thread::sleep_for(std::chrono::duration<double>(dt));
}

LinkState MavlinkLink::State() const {
  std::lock_guard<std::mutex> lock(mutex_);
  LinkState s = state_;
  s.time = Now();
  return s;
}

// Called with mutex_ held.
void MavlinkLink::Handle(const Frame& frame, const UdpEndpoint& from, double now) {
  if (frame.msgid == Heartbeat::kId) {
    const Heartbeat hb = Heartbeat::Unpack(frame.payload);
    if (hb.autopilot == kMavAutopilotInvalid) return;  // a GCS or companion, not the vehicle
    if (!have_autopilot_ || options_.autopilot_port == 0) {
      autopilot_ = from;
      have_autopilot_ = true;
    }
    target_system_ = frame.sysid;
    target_component_ = frame.compid;
    flavour_ = hb.autopilot == kMavAutopilotPx4             ? AutopilotFlavour::kPx4
               : hb.autopilot == kMavAutopilotArdupilotMega ? AutopilotFlavour::kArduPilot
                                                            : AutopilotFlavour::kUnknown;
    custom_mode_ = hb.custom_mode;
    // The autopilot left the mode we fly in (PX4 OFFBOARD, ArduPilot GUIDED),
    // e.g. its own failsafe or the pilot's switch: our setpoints are ignored.
    const bool in_our_mode = flavour_ == AutopilotFlavour::kPx4
                                 ? ((hb.custom_mode >> 16) & 0xFF) == kPx4MainOffboard
                                 : hb.custom_mode == kArduCopterGuided;
    if (state_.flying && setpoint_mode_ == SetpointMode::kVelocity && !in_our_mode) {
      if (!mode_lost_) {
        state_.status = "autopilot left " +
                        std::string(flavour_ == AutopilotFlavour::kPx4 ? "OFFBOARD" : "GUIDED") +
                        " (now " + AutopilotModeName(flavour_, hb.custom_mode) +
                        "): velocity commands are ignored by the autopilot";
        LOG(WARNING) << "mavlink: " << state_.status;
      }
      mode_lost_ = true;
    } else {
      mode_lost_ = false;
    }
    const bool was_armed = state_.armed;
    state_.armed = (hb.base_mode & kMavModeFlagSafetyArmed) != 0;
    if (was_armed && !state_.armed && state_.flying) {
      state_.flying = false;
      setpoint_mode_ = SetpointMode::kNone;
      state_.status = "disarmed (landed)";
    }
    if (!state_.connected && lost_since_ >= 0) {
      state_.status = "link back after " + Fmt(now - lost_since_) + " s" +
                      (failsafe_landing_ ? " (still landing)" : "");
      LOG(WARNING) << "mavlink: " << state_.status;
    }
    lost_since_ = -1.0;
    state_.connected = true;
    last_heartbeat_rx_ = now;
  } else if (frame.msgid == LocalPositionNed::kId) {
    const LocalPositionNed lp = LocalPositionNed::Unpack(frame.payload);
    local_ned_ = Eigen::Vector3d(lp.x, lp.y, lp.z);
    have_local_ = true;
    if (!frame_set_ && have_attitude_) {
      frame_.origin_ned = local_ned_;
      frame_.yaw0_ned = yaw_ned_;
      frame_set_ = true;
    }
    if (frame_set_) {
      state_.position = frame_.WorldFromNed(local_ned_);
      state_.has_position = true;
      if (have_attitude_) {
        LinkOdometry o;
        o.time = now;
        o.position = state_.position;
        o.yaw = frame_.WorldYawFromNedYaw(yaw_ned_);
        o.velocity = frame_.WorldFromNedDirection(Eigen::Vector3d(lp.vx, lp.vy, lp.vz));
        o.yaw_rate = -yawspeed_ned_;  // NED yaw clockwise, world yaw counter-clockwise
        odometry_.push_back(o);
        if (odometry_.size() > kQueueLimit) odometry_.erase(odometry_.begin());
      }
    }
  } else if (frame.msgid == Attitude::kId) {
    const Attitude a = Attitude::Unpack(frame.payload);
    yaw_ned_ = a.yaw;
    roll_ = a.roll;
    pitch_ = a.pitch;
    yawspeed_ned_ = a.yawspeed;
    have_attitude_ = true;
    if (frame_set_) state_.yaw = frame_.WorldYawFromNedYaw(a.yaw);
  } else if (frame.msgid == HighresImu::kId) {
    const HighresImu m = HighresImu::Unpack(frame.payload);
    const Eigen::Vector3d acc(m.xacc, m.yacc, m.zacc), gyro(m.xgyro, m.ygyro, m.zgyro);
    if (!acc.allFinite() || !gyro.allFinite()) return;
    LinkImu imu;
    imu.time = now;
    // The sample period on the autopilot's clock when it is plausible, else
    // on ours; the first sample covers nothing.
    const double dt_autopilot = m.time_usec > last_imu_usec_
                                    ? 1e-6 * static_cast<double>(m.time_usec - last_imu_usec_)
                                    : -1.0;
    if (last_imu_rx_ < 0)
      imu.dt = 0.0;
    else if (last_imu_usec_ > 0 && dt_autopilot > 0 && dt_autopilot < 0.5)
      imu.dt = dt_autopilot;
    else
      imu.dt = std::max(0.0, now - last_imu_rx_);
    last_imu_rx_ = now;
    last_imu_usec_ = m.time_usec;
    imu.accel = LevelFluFromBodyFrd(acc, roll_, pitch_);
    imu.gyro = LevelFluFromBodyFrd(gyro, roll_, pitch_);
    imu_.push_back(imu);
    if (imu_.size() > kQueueLimit) imu_.erase(imu_.begin());
  } else if (frame.msgid == CommandAck::kId) {
    const CommandAck ack = CommandAck::Unpack(frame.payload);
    if (awaiting_ack_ && ack.command == awaited_command_) {
      ack_ = ack;
      got_ack_ = true;
      ack_cv_.notify_all();
    }
  } else if (frame.msgid == StatusText::kId) {
    const StatusText st = StatusText::Unpack(frame.payload);
    state_.status = "autopilot: " + st.text;
    LOG(WARNING) << "mavlink: autopilot says '" << st.text << "'";
  }
}

void MavlinkLink::IoLoop() {
  Parser parser;
  std::vector<uint8_t> data;
  UdpEndpoint from;
  while (running_) {
    if (socket_.Receive(&data, 0.005, &from)) {
      parser.Reset();  // frames never span datagrams
      parser.Feed(data);
      Frame frame;
      std::lock_guard<std::mutex> lock(mutex_);
      const double now = Now();
      while (parser.Next(&frame)) Handle(frame, from, now);
    }
    bool send_heartbeat = false, send_setpoint = false, send_land = false;
    SetPositionTargetLocalNed sp;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const double now = Now();
      if (last_heartbeat_tx_ < 0 || now - last_heartbeat_tx_ >= 1.0 / options_.heartbeat_rate_hz) {
        send_heartbeat = true;
        last_heartbeat_tx_ = now;
      }
      if (state_.connected && now - last_heartbeat_rx_ > options_.link_timeout_s) {
        state_.connected = false;
        lost_since_ = last_heartbeat_rx_;
        state_.status = "link lost: no HEARTBEAT for " + Fmt(now - last_heartbeat_rx_) + " s";
        if (state_.flying && !dry_run_) {
          state_.status +=
              "; streaming hover, land after " + Fmt(options_.failsafe_land_after_s) + " s";
        }
        LOG(WARNING) << "mavlink: " << state_.status;
      }
      if (!state_.connected && state_.flying && !dry_run_) {
        if (setpoint_mode_ == SetpointMode::kVelocity && !hover_) {
          setpoint_.vx = setpoint_.vy = setpoint_.vz = setpoint_.yaw_rate = 0.0f;
          hover_ = true;
        }
        if (lost_since_ >= 0 && now - lost_since_ > options_.failsafe_land_after_s &&
            (last_land_sent_ < 0 || now - last_land_sent_ > 1.0)) {
          send_land = true;
          last_land_sent_ = now;
          if (!failsafe_landing_) {
            failsafe_landing_ = true;
            state_.status =
                "link lost for " + Fmt(now - lost_since_) + " s: fail-safe landing (NAV_LAND sent)";
            LOG(WARNING) << "mavlink: " << state_.status;
          }
        }
      }
      if (setpoint_mode_ == SetpointMode::kVelocity && !hover_ && last_velocity_time_ >= 0 &&
          now - last_velocity_time_ > options_.velocity_hold_s) {
        setpoint_.vx = setpoint_.vy = setpoint_.vz = setpoint_.yaw_rate = 0.0f;
        hover_ = true;
        state_.status = "no velocity command for " + Fmt(now - last_velocity_time_) + " s: hover";
      }
      if (setpoint_mode_ != SetpointMode::kNone && !dry_run_ &&
          (last_setpoint_tx_ < 0 || now - last_setpoint_tx_ >= 1.0 / options_.setpoint_rate_hz)) {
        send_setpoint = true;
        last_setpoint_tx_ = now;
        sp = setpoint_;
        sp.time_boot_ms = static_cast<uint32_t>(now * 1000.0);
        sp.target_system = target_system_;
        sp.target_component = target_component_;
        ++setpoints_sent_;
      }
    }
    if (send_heartbeat) {
      Heartbeat hb;
      hb.type = kMavTypeOnboardController;
      hb.autopilot = kMavAutopilotInvalid;
      hb.system_status = kMavStateActive;
      SendMessage(hb);
    }
    if (send_setpoint) SendMessage(sp);
    if (send_land) {
      CommandLong c;
      c.command = kMavCmdNavLand;
      c.param[3] = std::numeric_limits<float>::quiet_NaN();
      {
        std::lock_guard<std::mutex> lock(mutex_);
        c.target_system = target_system_;
        c.target_component = target_component_;
      }
      SendMessage(c);
    }
  }
}

}  // namespace amloc::online
