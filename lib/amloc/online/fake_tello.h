// A fake Tello on a local UDP port, for tests and `amloc fake-drone tello`:
// it speaks the SDK 2.0 text protocol (tello_protocol.h), streams state at
// a fixed rate to the address that sent `command`, integrates rc commands
// into a pose (first order: the commanded velocity is flown at once),
// auto-lands after auto_land_s without any command (the Tello's 15 s rule),
// drops a seeded fraction of packets in both directions and goes silent on
// demand (silent: it still hears and executes commands but sends nothing,
// like a drone whose downlink died). No video.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "amloc/online/tello_protocol.h"
#include "amloc/online/udp_socket.h"

namespace amloc::online {

struct FakeTelloOptions {
  std::string bind_host = "127.0.0.1";
  int command_port = 0;   // 0: ephemeral (see command_port())
  int state_port = 8890;  // where state goes (host: the `command` sender); 0: none
  double state_rate_hz = 10.0;
  double drop_fraction = 0.0;  // of received commands and of sent packets
  uint64_t seed = 1;
  double auto_land_s = 15.0;
  double takeoff_height_m = 0.8;
  double takeoff_time_s = 0.2;  // until "ok" to takeoff
  double battery = 0.87;
  TelloRcScale rc_scale;
};

struct FakeTelloPose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // take-off frame, z up, m
  double yaw = 0.0;                                    // rad, CCW
  bool flying = false;
};

class FakeTello {
 public:
  explicit FakeTello(FakeTelloOptions options = {});
  ~FakeTello();
  FakeTello(const FakeTello&) = delete;
  FakeTello& operator=(const FakeTello&) = delete;

  bool Start(std::string* error);
  void Stop();
  int command_port() const { return socket_.local_port(); }
  void set_state_port(int port);
  void set_silent(bool silent) { silent_ = silent; }
  void set_drop_fraction(double f);

  FakeTelloPose pose() const;
  // Every command text received (after the drop), in order.
  std::vector<std::string> received() const;
  bool ReceivedCommand(const std::string& word) const;  // any command starting with word
  uint64_t auto_lands() const { return auto_lands_; }
  uint64_t state_packets_sent() const { return state_sent_; }

 private:
  void Loop();
  void Handle(const std::string& text, const UdpEndpoint& from, double now);
  void Send(const UdpEndpoint& to, const std::string& text);
  void Land();
  double Now() const;

  FakeTelloOptions options_;
  UdpSocket socket_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> silent_{false};
  std::atomic<uint64_t> auto_lands_{0};
  std::atomic<uint64_t> state_sent_{0};
  mutable std::mutex mutex_;
  std::mt19937_64 rng_;
  std::vector<std::string> received_;
  bool sdk_mode_ = false;
  UdpEndpoint client_;
  FakeTelloPose pose_;
  TelloRc rc_;
  double last_command_time_ = 0.0;
  double pending_takeoff_reply_ = -1.0;  // time to send "ok" to takeoff
  double flight_start_ = 0.0;
  double last_state_time_ = -1.0;
  double start_time_ = 0.0;
};

}  // namespace amloc::online
