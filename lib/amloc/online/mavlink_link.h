// DroneLink over MAVLink v2 / UDP for PX4 (offboard) and ArduPilot (guided),
// with our own codec (mavlink_codec.h) and explicit frames
// (mavlink_frames.h). One I/O thread receives, sends our HEARTBEAT at 1 Hz
// and streams SET_POSITION_TARGET_LOCAL_NED at setpoint_rate_hz while
// flying, so the stream never depends on how often the flight loop calls in.
//
// Addressing (as MAVSDK's "udp://:14540"): we listen on local_port; the
// autopilot's address is autopilot_host:autopilot_port if the port is given
// (we send our heartbeat there first), else learnt from its first packet.
// The autopilot's flavour comes from its HEARTBEAT (autopilot field).
//
// Sequences (each COMMAND_LONG waits for its COMMAND_ACK, ack_timeout_s,
// retried command_attempts times with the confirmation field counting up):
//   PX4 takeoff: stream position setpoints (take-off point, takeoff_altitude_m
//     up) for pre_stream_s at >= 10 Hz, MAV_CMD_DO_SET_MODE (base mode
//     CUSTOM_MODE_ENABLED, main mode 6 = OFFBOARD), MAV_CMD_COMPONENT_ARM_DISARM
//     (1), wait for the altitude; then velocity setpoints.
//   ArduPilot takeoff: DO_SET_MODE (custom mode 4 = GUIDED), arm,
//     MAV_CMD_NAV_TAKEOFF (param7 = altitude, m, relative), wait for the
//     altitude; then velocity setpoints.
//   Land (both): MAV_CMD_NAV_LAND; the setpoint stream stops; flying ends
//     when the HEARTBEAT shows the vehicle disarmed.
//   Velocity: body FLU -> MAV_FRAME_BODY_OFFSET_NED (vx, -vy, -vz,
//     yaw_rate turned clockwise), type mask: velocity + yaw rate only.
//     No SendVelocity for velocity_hold_s: zero velocity (hover), said so.
//   Vision: SendVisionPose -> VISION_POSITION_ESTIMATE (NED position, FRD
//     roll/pitch/yaw in NED, covariance unknown: NaN first element).
//   Mode loss: a HEARTBEAT outside OFFBOARD (PX4) / GUIDED (ArduPilot) while
//     flying -> status says so, SendVelocity returns false (the autopilot
//     ignores setpoints now; it flies its own mode, e.g. HOLD).
//   Link loss: no HEARTBEAT for link_timeout_s -> connected = false; we keep
//     streaming zero velocity (the autopilot holds if it hears us) and, once
//     the loss lasted failsafe_land_after_s while flying, send NAV_LAND every
//     second. The autopilot's own failsafes (PX4 leaves offboard when
//     setpoints fall below 2 Hz) act on its side.
//   Dry run: heartbeats and telemetry only; never a mode switch, arm,
//   takeoff, land or setpoint.
// Streams: after the first HEARTBEAT the link asks for LOCAL_POSITION_NED
// and ATTITUDE at telemetry_request_hz and HIGHRES_IMU at imu_request_hz
// (MAV_CMD_SET_MESSAGE_INTERVAL, PX4 and ArduPilot both know it; sent once,
// not waited for: an autopilot that refuses keeps its own rates; 0: not
// asked). Not in a dry run, which sends no COMMAND_LONG at all.
// Telemetry: LOCAL_POSITION_NED -> position (world frame, see TakeoffFrame;
// set at the first position received, reset at Takeoff), ATTITUDE -> yaw.
// Odometry (HasOdometry): every LOCAL_POSITION_NED after the first ATTITUDE
// is also a LinkOdometry sample (PollOdometry): position and velocity in the
// world frame, yaw and yaw rate of the latest ATTITUDE, stamped on this
// link's clock at arrival (as the video frames are). This is the autopilot's
// EKF estimate, metric, and what the flight loop dead-reckons on by default
// (FlightOptions::dead_reckoning "auto"): the initialisation's baseline is
// then the translation the autopilot measured. The queue keeps the newest
// kQueueLimit samples between polls and is emptied at Takeoff (new frame).
// IMU: HIGHRES_IMU (PX4 streams it on the onboard link; ArduPilot sends
// RAW_IMU / SCALED_IMU instead, not decoded here) -> LinkImu: specific force
// and angular velocity from body FRD to the level FLU body frame with the
// latest ATTITUDE roll and pitch (LevelFluFromBodyFrd), stamped at arrival,
// dt from the autopilot's time_usec (else from the arrival times).
// Camera: MAVLink carries none; the vehicle's video comes on a separate
// stream (PX4 SITL / companion computers: H.264 over UDP or RTSP, an SDP file
// for RTP, a local V4L2 device). With video_url set, a StreamVideoSource
// (video_source.h) decodes it from Connect() on, resized to the camera's
// size, and PollFrames returns its frames, stamped on this link's clock when
// decoded (no pose, no autopilot time). A missing or dead stream only means
// no frames: telemetry and commands go on.
#pragma once

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "amloc/online/drone_link.h"
#include "amloc/online/mavlink_codec.h"
#include "amloc/online/mavlink_frames.h"
#include "amloc/online/udp_socket.h"
#include "amloc/online/video_source.h"

namespace amloc::online {

enum class AutopilotFlavour { kUnknown, kPx4, kArduPilot };
std::string AutopilotFlavourName(AutopilotFlavour f);
// HEARTBEAT custom_mode as a name: PX4 "OFFBOARD", "AUTO.LOITER", ...
// (main mode in bits 16..23, sub mode in 24..31); ArduCopter "GUIDED", ...
std::string AutopilotModeName(AutopilotFlavour flavour, uint32_t custom_mode);

struct MavlinkLinkOptions {
  std::string autopilot_host = "127.0.0.1";
  int autopilot_port = 0;  // 0: learnt from the autopilot's first packet
  int local_port = 14540;  // 0: ephemeral (see local_port())
  uint8_t sysid = 245;     // ours (a companion computer)
  uint8_t compid = 191;    // MAV_COMP_ID_ONBOARD_COMPUTER
  double setpoint_rate_hz = 20.0;
  double heartbeat_rate_hz = 1.0;
  double ack_timeout_s = 1.0;
  int command_attempts = 3;
  double connect_timeout_s = 5.0;  // for the first HEARTBEAT
  double link_timeout_s = 1.5;     // no HEARTBEAT this long: link lost
  double failsafe_land_after_s = 3.0;
  double velocity_hold_s = 1.0;
  double pre_stream_s = 1.0;  // PX4: setpoints before the mode switch
  double takeoff_altitude_m = 1.5;
  double takeoff_timeout_s = 20.0;
  double telemetry_request_hz = 30.0;  // LOCAL_POSITION_NED, ATTITUDE (0: not asked)
  double imu_request_hz = 50.0;        // HIGHRES_IMU (0: not asked)
  double max_speed = 2.0, max_vertical_speed = 1.0, max_yaw_rate = 1.0;  // clamp
  // The vehicle's video stream (video_source.h for the URLs); empty: no
  // video, PollFrames stays empty.
  std::string video_url;
  // Intrinsics of that camera; none by default. Frames are resized to its
  // width x height when the stream differs.
  Camera camera;
  double video_open_timeout_s = 2.0;  // FFmpeg open timeout per attempt
  // No decoded frame this long: reopen the stream. Must exceed the sender's
  // key-frame interval (video_source.h); Shutdown waits at most this long.
  double video_read_timeout_s = 5.0;
  double video_reopen_delay_s = 0.5;
  size_t video_queue_size = 30;  // newest frames kept between PollFrames
  // Capture-to-decode latency of the video (s; VideoSourceOptions::latency_s):
  // subtracted from the decode time to stamp the frames' capture_time.
  double video_latency_s = 0.0;
};

class MavlinkLink : public DroneLink {
 public:
  explicit MavlinkLink(MavlinkLinkOptions options);
  ~MavlinkLink() override;

  std::string Name() const override { return "mavlink"; }
  std::string Describe() const override;
  // options.camera; throws InputError when none is set (the default), naming
  // the --video and --camera options: SLAM cannot run without a camera.
  Camera camera() const override;

  bool Connect(std::string* error) override;
  bool Takeoff(std::string* error) override;
  bool Land(std::string* error) override;
  void EmergencyStop() override;
  bool SendVelocity(const VelocityCommand& command) override;
  void SendVisionPose(double time, const Rigid3d& world_from_body) override;

  void Advance(double dt) override;
  double Now() const override;
  // The decoded frames since the last call (empty without video_url).
  std::vector<LinkFrame> PollFrames() override;
  // HIGHRES_IMU samples since the last call (empty if the autopilot does
  // not stream it).
  std::vector<LinkImu> PollImu() override;
  bool HasOdometry() const override { return true; }
  std::vector<LinkOdometry> PollOdometry() override;
  // Newest samples kept between polls (per kind).
  static constexpr size_t kQueueLimit = 2000;
  LinkState State() const override;

  int local_port() const { return socket_.local_port(); }
  AutopilotFlavour flavour() const;
  // The video source's counters (all zero without video_url or before
  // Connect).
  VideoSourceStats video_stats() const;
  // Sends COMMAND_LONG and waits for its COMMAND_ACK; true if ACCEPTED.
  bool Command(uint16_t command, const std::array<float, 7>& params, std::string* error);

 private:
  enum class SetpointMode { kNone, kPosition, kVelocity };
  void IoLoop();
  void Handle(const mavlink::Frame& frame, const UdpEndpoint& from, double now);
  template <typename Message>
  bool SendMessage(const Message& message);
  bool WaitAltitude(double altitude_m, std::string* error);
  void RequestStreams();
  void Shutdown();

  MavlinkLinkOptions options_;
  UdpSocket socket_;
  std::thread io_thread_;
  std::unique_ptr<StreamVideoSource> video_;  // from Connect, with video_url
  std::atomic<bool> running_{false};
  double start_ = 0.0;

  std::mutex command_mutex_;  // one COMMAND_LONG at a time
  mutable std::mutex mutex_;  // everything below
  std::condition_variable ack_cv_;
  bool have_autopilot_ = false;
  UdpEndpoint autopilot_;
  uint8_t target_system_ = 1, target_component_ = 1;
  uint8_t seq_ = 0;
  AutopilotFlavour flavour_ = AutopilotFlavour::kUnknown;
  uint32_t custom_mode_ = 0;
  bool awaiting_ack_ = false;
  uint16_t awaited_command_ = 0;
  bool got_ack_ = false;
  mavlink::CommandAck ack_;
  LinkState state_;
  double last_heartbeat_rx_ = -1.0, last_heartbeat_tx_ = -1.0, last_setpoint_tx_ = -1.0;
  double lost_since_ = -1.0, last_land_sent_ = -1.0;
  bool failsafe_landing_ = false;
  bool frame_set_ = false, have_local_ = false, have_attitude_ = false;
  TakeoffFrame frame_;
  Eigen::Vector3d local_ned_ = Eigen::Vector3d::Zero();
  double yaw_ned_ = 0.0;
  double roll_ = 0.0, pitch_ = 0.0, yawspeed_ned_ = 0.0;  // latest ATTITUDE
  std::vector<LinkOdometry> odometry_;
  std::vector<LinkImu> imu_;
  double last_imu_rx_ = -1.0;
  uint64_t last_imu_usec_ = 0;
  SetpointMode setpoint_mode_ = SetpointMode::kNone;
  mavlink::SetPositionTargetLocalNed setpoint_;
  double last_velocity_time_ = -1.0;
  bool hover_ = false;
  bool mode_lost_ = false;  // flying, but the autopilot left OFFBOARD / GUIDED
  uint64_t setpoints_sent_ = 0;
};

}  // namespace amloc::online
