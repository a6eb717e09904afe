// DroneLink over the Tello SDK 2.0 (tello_protocol.h for the protocol and its
// conventions). One I/O thread receives replies and the 10 Hz state stream,
// watches the link and sends the keep-alive; a StreamVideoSource
// (video_source.h) decodes the H.264 video (udp://@0.0.0.0:11111) through
// OpenCV's FFmpeg backend in its own thread.
//
// Behaviour:
//   * Connect: `command` (with retries) must be answered "ok"; then
//     `streamon` if video is on. The state stream marks the link connected.
//   * Takeoff / Land / go wait for "ok" (command_timeout_s, retried
//     command_attempts times for the idempotent takeoff/land; go is never
//     retried, a lost reply could mean the move was flown).
//   * SendVelocity sends `rc` (no reply) after clamping to the rc range
//     (TelloRcScale). If no SendVelocity arrives for velocity_hold_s while
//     flying, the link sends `rc 0 0 0 0` (hover) and says so.
//   * Keep-alive: if nothing was sent for keepalive_s (< the drone's 15 s
//     auto-land), the link resends the current rc while flying, or
//     `command` on the ground.
//   * Link loss: no state for state_timeout_s -> connected = false; while
//     flying the link sends hover (`rc 0 0 0 0`) at once and `land` every
//     second once the loss lasted failsafe_land_after_s; State().status
//     says so. When state returns the link is connected again; a height
//     below 10 cm after a fail-safe landing ends the flight (flying false).
//   * Dry run: `command` (and `streamon`) and the state stream as usual;
//     takeoff, land, rc and go are never sent (logged, acknowledged true).
//   * Odometry: height from `h`, yaw from `yaw` (turned CCW), x/y dead-
//     reckoned from vgx/vgy; IMU from agx/agy/agz (body FLU, m/s^2) and the
//     finite difference of roll/pitch/yaw between state packets as the gyro
//     (coarse: 1 degree resolution at 10 Hz).
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "amloc/online/drone_link.h"
#include "amloc/online/tello_protocol.h"
#include "amloc/online/udp_socket.h"
#include "amloc/online/video_source.h"

namespace amloc::online {

struct TelloLinkOptions {
  std::string drone_host = "192.168.10.1";
  int drone_port = 8889;
  int command_local_port = 0;  // 0: ephemeral
  int state_port = 8890;       // 0: ephemeral (tests; see state_port())
  int video_port = 11111;
  bool video = true;
  // Capture-to-decode latency of the video (s; VideoSourceOptions::latency_s):
  // subtracted from the decode time to stamp the frames' capture_time.
  double video_latency_s = 0.0;
  double command_timeout_s = 7.0;
  int command_attempts = 3;
  double state_timeout_s = 1.0;        // no state this long: link lost
  double failsafe_land_after_s = 3.0;  // lost this long while flying: send land
  double keepalive_s = 5.0;
  double velocity_hold_s = 1.0;  // no SendVelocity this long: hover
  TelloRcScale rc_scale;
  // Forward camera: 960x720, focal length from the 82.6 deg diagonal field
  // of view of the spec sheet (f = 600 / tan(41.3 deg) = 683 px); not a
  // calibration.
  Camera camera = Camera::Pinhole(1, 960, 720, 683.0, 683.0, 480.0, 360.0);
};

class TelloLink : public DroneLink {
 public:
  explicit TelloLink(TelloLinkOptions options);
  ~TelloLink() override;

  std::string Name() const override { return "tello"; }
  std::string Describe() const override;
  Camera camera() const override { return options_.camera; }

  bool Connect(std::string* error) override;
  bool Takeoff(std::string* error) override;
  bool Land(std::string* error) override;
  void EmergencyStop() override;
  bool SendVelocity(const VelocityCommand& command) override;
  // A relative move (body frame: x forward, y left, z up, cm) at speed cm/s,
  // with the SDK's ranges enforced; waits for "ok".
  bool Go(int x_cm, int y_cm, int z_cm, int speed_cm_s, std::string* error);

  void Advance(double dt) override;
  double Now() const override;
  std::vector<LinkFrame> PollFrames() override;
  std::vector<LinkImu> PollImu() override;
  LinkState State() const override;

  // The bound local ports (after Connect).
  int state_port() const { return state_socket_.local_port(); }
  int command_port() const { return command_socket_.local_port(); }
  uint64_t garbage_state_packets() const { return garbage_; }

 private:
  // Sends text and waits for a reply (attempts times); true with the reply.
  bool Exchange(const std::string& text, double timeout_s, int attempts, std::string* reply,
                std::string* error);
  bool SendRaw(const std::string& text);
  // Whether the height of the next state packet passes test.
  bool StateHeightIs(const std::function<bool(double)>& test);
  void IoLoop();
  void HandleState(const std::string& text, double now);
  void Shutdown();

  TelloLinkOptions options_;
  UdpEndpoint drone_;
  UdpSocket command_socket_, state_socket_;
  std::thread io_thread_;
  std::unique_ptr<StreamVideoSource> video_;  // after streamon, if video is on
  std::atomic<bool> running_{false};
  double start_ = 0.0;  // steady clock seconds at Connect

  std::mutex exchange_mutex_;  // one reply-expecting command at a time
  mutable std::mutex mutex_;   // everything below
  std::condition_variable reply_cv_;
  std::deque<std::string> replies_;
  bool awaiting_reply_ = false;
  double keepalive_reply_until_ = -1.0;  // a keep-alive "ok" may still come
  LinkState state_;
  double last_state_time_ = -1.0;
  double lost_since_ = -1.0;
  double last_send_time_ = 0.0;
  double last_velocity_time_ = -1.0;
  double last_land_sent_ = -1.0;
  bool failsafe_landing_ = false;
  bool hover_sent_ = false;
  std::string current_rc_ = "rc 0 0 0 0";
  double last_att_time_ = -1.0;
  Eigen::Vector3d last_att_ = Eigen::Vector3d::Zero();  // roll, pitch, yaw (rad, FLU)
  std::vector<LinkImu> imu_;
  std::atomic<uint64_t> garbage_{0};
};

}  // namespace amloc::online
