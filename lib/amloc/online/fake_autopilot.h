// A fake MAVLink v2 autopilot on a local UDP port, for tests and
// `amloc fake-drone mavlink`: PX4 or ArduPilot flavour, HEARTBEAT at
// heartbeat_hz, LOCAL_POSITION_NED and ATTITUDE at telemetry_hz, HIGHRES_IMU
// at imu_hz (consistent with the motion, see below), COMMAND_ACK
// for DO_SET_MODE / COMPONENT_ARM_DISARM / NAV_TAKEOFF / NAV_LAND, mode
// switching with PX4's rule (OFFBOARD only with setpoints streaming) and its
// offboard loss (no setpoint for offboard_loss_s -> HOLD, with a
// STATUSTEXT), ArduPilot GUIDED (velocity setpoints time out after 3 s),
// first-order kinematics (setpoint velocities flown at once, position
// setpoints at up to 1 m/s), landing at 0.7 m/s with disarm on the ground.
// MAV_CMD_SET_MESSAGE_INTERVAL sets the rate of LOCAL_POSITION_NED and
// ATTITUDE (one shared telemetry rate here) or HIGHRES_IMU (interval in us;
// -1 stops it, 0 restores the option's default).
// It sends to the address of the first packet it hears (and to gcs_port on
// 127.0.0.1 if given, as PX4 SITL sends to 14540). Drops a seeded fraction
// of packets both ways, goes silent on demand (still hears and acts).
// The vehicle stays level (roll = pitch = 0). HIGHRES_IMU carries, in body
// FRD, the specific force of the mean acceleration since the previous IMU
// message, f = Rz(yaw)' ((v_now - v_prev) / (t_now - t_prev) - (0, 0, g)) with
// g = 9.80665 m/s^2 (at rest zacc = -g), and the angular velocity (0, 0,
// yaw rate); time_usec is the fake's clock. Integrating it (v += a dt,
// p += v dt) therefore reproduces the velocity at the sample times exactly
// and the position up to |dv| / (2 imu_hz) per velocity change.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "amloc/online/mavlink_codec.h"
#include "amloc/online/udp_socket.h"

namespace amloc::online {

struct FakeAutopilotOptions {
  std::string bind_host = "127.0.0.1";
  int port = 0;      // 0: ephemeral (see port())
  int gcs_port = 0;  // also send to 127.0.0.1:gcs_port (0: only to who talks to us)
  bool px4 = true;   // false: ArduPilot (ArduCopter)
  uint8_t sysid = 1, compid = 1;
  double heartbeat_hz = 1.0;
  double telemetry_hz = 30.0;
  double imu_hz = 50.0;          // HIGHRES_IMU (0: not sent)
  double offboard_loss_s = 0.5;  // PX4: setpoints below 2 Hz leave OFFBOARD
  double drop_fraction = 0.0;
  uint64_t seed = 1;
  double yaw0_ned = 0.0;         // initial heading (rad, clockwise from north)
  double climb_speed_mps = 1.0;  // take-off climb and position-setpoint speed limit
  double land_speed_mps = 0.7;
  Eigen::Vector3d start_ned = Eigen::Vector3d::Zero();
};

struct FakeAutopilotStatus {
  bool armed = false;
  bool ever_armed = false;
  std::string mode;  // "STABILIZED", "OFFBOARD", "HOLD", "TAKEOFF", "LAND" / "GUIDED", ...
  Eigen::Vector3d position_ned = Eigen::Vector3d::Zero();
  double yaw_ned = 0.0;
  uint64_t setpoints = 0;  // SET_POSITION_TARGET_LOCAL_NED received
  uint64_t vision_estimates = 0;
  uint64_t gcs_heartbeats = 0;
  uint64_t offboard_losses = 0;
  std::map<uint16_t, uint64_t> commands;  // COMMAND_LONG received by command id
  std::vector<float> last_vision;         // x, y, z, roll, pitch, yaw of the last estimate
};

class FakeAutopilot {
 public:
  explicit FakeAutopilot(FakeAutopilotOptions options = {});
  ~FakeAutopilot();
  FakeAutopilot(const FakeAutopilot&) = delete;
  FakeAutopilot& operator=(const FakeAutopilot&) = delete;

  bool Start(std::string* error);
  void Stop();
  int port() const { return socket_.local_port(); }
  void set_silent(bool silent) { silent_ = silent; }
  FakeAutopilotStatus status() const;

 private:
  enum class Mode { kManual, kOffboard, kHold, kTakeoff, kLand, kGuided };
  void Loop();
  void Handle(const mavlink::Frame& frame, const UdpEndpoint& from, double now);
  void HandleCommand(const mavlink::CommandLong& c, double now);
  void Step(double dt, double now);
  template <typename Message>
  void Send(const Message& message);
  void Say(uint8_t severity, const std::string& text);
  uint32_t CustomMode() const;
  std::string ModeName() const;
  double Now() const;

  FakeAutopilotOptions options_;
  UdpSocket socket_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> silent_{false};
  mutable std::mutex mutex_;
  std::mt19937_64 rng_;
  double start_ = 0.0;
  bool have_peer_ = false;
  UdpEndpoint peer_;
  uint8_t seq_ = 0;
  Mode mode_ = Mode::kManual;
  bool armed_ = false;
  FakeAutopilotStatus counters_;
  Eigen::Vector3d p_ = Eigen::Vector3d::Zero(), v_ = Eigen::Vector3d::Zero();
  double yaw_ = 0.0, yaw_rate_ = 0.0;
  Eigen::Vector3d imu_velocity_ = Eigen::Vector3d::Zero();  // v_ at the last HIGHRES_IMU
  double last_imu_ = -1.0;
  double telemetry_hz_ = 0.0, imu_hz_ = 0.0;  // current rates (SET_MESSAGE_INTERVAL)
  mavlink::SetPositionTargetLocalNed setpoint_;
  double last_setpoint_ = -1.0;
  double target_altitude_ = 0.0;  // takeoff, m above start
  bool takeoff_pending_ = false;
};

}  // namespace amloc::online
