// TelloLink against the fake Tello on 127.0.0.1 (ephemeral ports).
#include "amloc/online/tello_link.h"

#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <thread>

#include "amloc/core/error.h"
#include "amloc/online/fake_tello.h"
#include "amloc/online/real_links.h"

namespace amloc::online {
namespace {

// Polls cond every 10 ms for up to timeout_s (the bound is a safety net so a
// broken link fails instead of hanging; the tests do not measure time).
bool WaitFor(const std::function<bool()>& cond, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (cond()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return cond();
}

struct Rig {
  explicit Rig(FakeTelloOptions fake_options = {}, bool dry_run = false,
               const std::function<void(TelloLinkOptions*)>& tweak = nullptr)
      : fake(MakeFake(fake_options)) {
    std::string error;
    EXPECT_TRUE(fake.Start(&error)) << error;
    TelloLinkOptions o;
    o.drone_host = "127.0.0.1";
    o.drone_port = fake.command_port();
    o.state_port = 0;  // ephemeral; handed to the fake after Connect
    o.video = false;
    o.command_timeout_s = 0.3;
    o.command_attempts = 5;
    o.state_timeout_s = 0.5;
    o.failsafe_land_after_s = 0.8;
    o.keepalive_s = 0.3;
    o.velocity_hold_s = 0.5;
    if (tweak) tweak(&o);
    link = std::make_unique<TelloLink>(o);
    link->set_dry_run(dry_run);
  }
  static FakeTelloOptions MakeFake(FakeTelloOptions f) {
    f.state_port = 0;
    f.takeoff_time_s = 0.05;
    return f;
  }
  bool Connect() {
    std::string error;
    const bool ok = link->Connect(&error);
    EXPECT_TRUE(ok) << error;
    fake.set_state_port(link->state_port());
    return ok;
  }
  FakeTello fake;
  std::unique_ptr<TelloLink> link;
};

TEST(TelloLink, ConnectsWithCommandFirstAndReceivesState) {
  Rig rig;
  ASSERT_TRUE(rig.Connect());
  ASSERT_FALSE(rig.fake.received().empty());
  EXPECT_EQ(rig.fake.received().front(), "command");
  ASSERT_TRUE(WaitFor([&] { return rig.link->State().connected; }, 3.0));
  const LinkState s = rig.link->State();
  EXPECT_NEAR(s.battery, 0.87, 1e-9);
  EXPECT_TRUE(s.has_position);
  EXPECT_DOUBLE_EQ(s.position.z(), 0.0);
  EXPECT_FALSE(s.flying);
  // IMU from the state stream: at rest agz = -1000 mg -> +9.80665 m/s^2 up (FLU).
  ASSERT_TRUE(WaitFor([&] { return !rig.link->PollImu().empty(); }, 2.0));
  ASSERT_TRUE(WaitFor(
      [&] {
        const auto imu = rig.link->PollImu();
        return !imu.empty() && std::abs(imu.back().accel.z() - 9.80665) < 1e-9;
      },
      2.0));
}

TEST(TelloLink, TakesOffFliesAVelocityCommandAndLands) {
  Rig rig;
  ASSERT_TRUE(rig.Connect());
  std::string error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  EXPECT_TRUE(rig.link->State().flying);
  EXPECT_TRUE(rig.fake.pose().flying);
  ASSERT_TRUE(WaitFor([&] { return std::abs(rig.link->State().position.z() - 0.8) < 1e-9; }, 2.0));
  // 0.5 m/s forward (rc b = 50 with the default 1 m/s full scale) for about
  // a second: the fake moves forward, not sideways, and the link's dead
  // reckoning sees it move.
  VelocityCommand forward;
  forward.velocity.x() = 0.5;
  for (int i = 0; i < 10; ++i) {
    EXPECT_TRUE(rig.link->SendVelocity(forward));
    rig.link->Advance(0.1);
  }
  const FakeTelloPose p = rig.fake.pose();
  EXPECT_GT(p.position.x(), 0.25);
  EXPECT_LT(p.position.x(), 0.9);
  EXPECT_NEAR(p.position.y(), 0.0, 1e-9);
  EXPECT_TRUE(rig.fake.ReceivedCommand("rc"));
  EXPECT_GT(rig.link->State().position.x(), 0.15);
  // Yaw: +0.5 rad/s CCW turns the fake CCW and the link reports it.
  VelocityCommand turn;
  turn.yaw_rate = 0.5;
  for (int i = 0; i < 5; ++i) {
    rig.link->SendVelocity(turn);
    rig.link->Advance(0.1);
  }
  EXPECT_GT(rig.fake.pose().yaw, 0.1);
  ASSERT_TRUE(WaitFor([&] { return rig.link->State().yaw > 0.05; }, 1.0));
  ASSERT_TRUE(rig.link->Land(&error)) << error;
  EXPECT_FALSE(rig.link->State().flying);
  EXPECT_FALSE(rig.fake.pose().flying);
}

TEST(TelloLink, GoEnforcesRangesBeforeSending) {
  Rig rig;
  ASSERT_TRUE(rig.Connect());
  std::string error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  EXPECT_FALSE(rig.link->Go(600, 0, 0, 50, &error));
  EXPECT_FALSE(rig.fake.ReceivedCommand("go"));
  ASSERT_TRUE(rig.link->Go(100, 0, 0, 100, &error)) << error;
  EXPECT_NEAR(rig.fake.pose().position.x(), 1.0, 0.05);
}

TEST(TelloLink, ToleratesPacketLoss) {
  FakeTelloOptions f;
  f.drop_fraction = 0.3;
  f.seed = 7;
  // A 1 s state timeout: ten state packets in a row would have to be lost.
  Rig rig(f, false, [](TelloLinkOptions* o) { o->state_timeout_s = 1.0; });
  ASSERT_TRUE(rig.Connect());  // "command" retried until a reply gets through
  std::string error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  ASSERT_TRUE(WaitFor([&] { return rig.link->State().connected; }, 2.0));
  // 30 % of the 10 Hz state lost still leaves about 7 Hz.
  for (int i = 0; i < 10; ++i) {
    rig.link->Advance(0.1);
    EXPECT_TRUE(rig.link->State().connected);
  }
  ASSERT_TRUE(rig.link->Land(&error)) << error;
}

TEST(TelloLink, DetectsSilenceHoversThenLands) {
  Rig rig;
  ASSERT_TRUE(rig.Connect());
  std::string error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  VelocityCommand forward;
  forward.velocity.x() = 0.3;
  ASSERT_TRUE(rig.link->SendVelocity(forward));
  ASSERT_TRUE(WaitFor([&] { return rig.link->State().connected; }, 2.0));
  rig.fake.set_silent(true);
  // state_timeout_s = 0.5: lost within that plus the I/O poll period.
  ASSERT_TRUE(WaitFor([&] { return !rig.link->State().connected; }, 1.5));
  EXPECT_NE(rig.link->State().status.find("link lost"), std::string::npos);
  EXPECT_FALSE(rig.link->SendVelocity(forward));  // refused while lost
  // Hover first, then (failsafe_land_after_s = 0.8) land: the fake still
  // hears commands and lands.
  ASSERT_TRUE(WaitFor([&] { return !rig.fake.pose().flying; }, 3.0));
  const std::vector<std::string> got = rig.fake.received();
  size_t hover = got.size(), land = got.size();
  for (size_t i = 0; i < got.size(); ++i) {
    if (got[i] == "rc 0 0 0 0" && hover == got.size() && i > 0) hover = i;
    if (got[i] == "land" && land == got.size()) land = i;
  }
  EXPECT_LT(hover, land);
  EXPECT_NE(rig.link->State().status.find("fail-safe landing"), std::string::npos);
  rig.fake.set_silent(false);
  ASSERT_TRUE(WaitFor([&] { return rig.link->State().connected; }, 2.0));
  // Back on the ground: the state's height ends the flight.
  ASSERT_TRUE(WaitFor([&] { return !rig.link->State().flying; }, 2.0));
  EXPECT_NE(rig.link->State().status.find("fail-safe landing done"), std::string::npos);
}

TEST(TelloLink, KeepAlivePreventsTheAutoLand) {
  FakeTelloOptions f;
  f.auto_land_s = 0.8;  // the real drone's 15 s, shortened
  Rig rig(f);
  ASSERT_TRUE(rig.Connect());
  std::string error;
  ASSERT_TRUE(rig.link->Takeoff(&error)) << error;
  // 2 s without any SendVelocity: the link's keep-alive (every 0.3 s)
  // counts as a command for the drone.
  rig.link->Advance(2.0);
  EXPECT_TRUE(rig.fake.pose().flying);
  EXPECT_EQ(rig.fake.auto_lands(), 0u);
  // The velocity watchdog hovered the drone meanwhile.
  EXPECT_NE(rig.link->State().status.find("hover"), std::string::npos);
}

TEST(FakeTello, AutoLandsWithoutCommands) {
  FakeTelloOptions f;
  f.auto_land_s = 0.3;
  f.state_port = 0;
  FakeTello fake(f);
  std::string error;
  ASSERT_TRUE(fake.Start(&error)) << error;
  UdpSocket s;
  ASSERT_TRUE(s.Open("127.0.0.1", 0, &error)) << error;
  const UdpEndpoint to{"127.0.0.1", fake.command_port()};
  std::vector<uint8_t> reply;
  s.SendTo(to, "command");
  ASSERT_TRUE(s.Receive(&reply, 2.0));
  EXPECT_EQ(std::string(reply.begin(), reply.end()), "ok");
  s.SendTo(to, "takeoff");
  ASSERT_TRUE(s.Receive(&reply, 2.0));
  ASSERT_TRUE(fake.pose().flying);
  ASSERT_TRUE(WaitFor([&] { return !fake.pose().flying; }, 2.0));
  EXPECT_EQ(fake.auto_lands(), 1u);
}

TEST(TelloLink, DryRunTalksButNeverFlies) {
  Rig rig({}, /*dry_run=*/true);
  ASSERT_TRUE(rig.Connect());
  ASSERT_TRUE(WaitFor([&] { return rig.link->State().connected; }, 2.0));
  std::string error;
  EXPECT_TRUE(rig.link->Takeoff(&error));
  VelocityCommand forward;
  forward.velocity.x() = 0.5;
  EXPECT_TRUE(rig.link->SendVelocity(forward));
  EXPECT_TRUE(rig.link->Go(100, 0, 0, 50, &error));
  EXPECT_TRUE(rig.link->Land(&error));
  rig.link->Advance(0.5);
  EXPECT_FALSE(rig.fake.pose().flying);
  EXPECT_TRUE(rig.fake.ReceivedCommand("command"));
  for (const char* word : {"takeoff", "rc", "go", "land"}) {
    EXPECT_FALSE(rig.fake.ReceivedCommand(word)) << word;
  }
  EXPECT_NE(rig.link->State().status.find("dry run"), std::string::npos);
}

TEST(TelloLink, ConnectFailsWithoutADrone) {
  UdpSocket nobody;  // a bound port nobody answers on
  std::string error;
  ASSERT_TRUE(nobody.Open("127.0.0.1", 0, &error));
  TelloLinkOptions o;
  o.drone_host = "127.0.0.1";
  o.drone_port = nobody.local_port();
  o.state_port = 0;
  o.video = false;
  o.command_timeout_s = 0.1;
  o.command_attempts = 2;
  TelloLink link(o);
  EXPECT_FALSE(link.Connect(&error));
  EXPECT_NE(error.find("no 'ok' to 'command'"), std::string::npos) << error;
}

TEST(RealLinks, FactoryParsesSpecsAndRejectsBadOnes) {
  RealLinkOptions o;
  EXPECT_EQ(MakeRealLink("tello", o)->Name(), "tello");
  EXPECT_EQ(MakeRealLink("mavlink:udp://127.0.0.1:14540", o)->Name(), "mavlink");
  EXPECT_EQ(MakeRealLink("mavlink:udp://:14550", o)->Name(), "mavlink");
  EXPECT_EQ(MakeRealLink("mavlink", o)->Name(), "mavlink");
  EXPECT_THROW(MakeRealLink("crazyflie", o), InputError);
  EXPECT_THROW(MakeRealLink("mavlink:tcp://1.2.3.4:5760", o), InputError);
  EXPECT_THROW(MakeRealLink("mavlink:udp://host", o), InputError);
  EXPECT_THROW(MakeRealLink("mavlink:udp://host:99999", o), InputError);
  o.drone_port = 70000;
  EXPECT_THROW(MakeRealLink("tello", o), InputError);
  o.drone_port = 0;
  o.dry_run = true;
  EXPECT_TRUE(MakeRealLink("tello", o)->dry_run());
  const std::vector<std::string> kinds = RealLinkKinds();
  EXPECT_EQ(kinds, (std::vector<std::string>{"tello", "mavlink"}));
}

}  // namespace
}  // namespace amloc::online
