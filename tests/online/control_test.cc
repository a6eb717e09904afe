#include "amloc/online/control.h"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/online/flight_loop.h"
#include "common/test_util.h"

namespace amloc::online {
namespace {

using Kind = ControlCommand::Kind;

ControlCommand Parse(const std::string& line) { return ParseControlCommand(line, "cmds", "line 1"); }

InputError ErrorOf(const std::string& line) {
  try {
    Parse(line);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for '" << line << "'";
  return InputError("", "", "", "");
}

TEST(ControlCommand, ParsesEveryCommand) {
  EXPECT_EQ(Parse("pause").kind, Kind::kPause);
  EXPECT_EQ(Parse("  resume ").kind, Kind::kResume);
  EXPECT_EQ(Parse("stop\r").kind, Kind::kStop);
  EXPECT_EQ(Parse("estop").kind, Kind::kEstop);
  EXPECT_EQ(Parse("release").kind, Kind::kRelease);
  EXPECT_EQ(Parse("status").kind, Kind::kStatus);
  EXPECT_EQ(Parse("").kind, Kind::kNone);
  EXPECT_EQ(Parse("# a comment").kind, Kind::kNone);
  const ControlCommand t = Parse("takeover 0.5 -0.25\t0.1 0.3");
  EXPECT_EQ(t.kind, Kind::kTakeOver);
  EXPECT_EQ(t.velocity.velocity, Eigen::Vector3d(0.5, -0.25, 0.1));
  EXPECT_EQ(t.velocity.yaw_rate, 0.3);
  const ControlCommand g = Parse("goal 2,1,1.4,0.7071067811865476,0,0,0.7071067811865476");
  EXPECT_EQ(g.kind, Kind::kGoal);
  EXPECT_EQ(g.world_from_body.translation, Eigen::Vector3d(2, 1, 1.4));
  EXPECT_NEAR((g.world_from_body.rotation * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(),
              0.0, 1e-12);
}

TEST(ControlCommand, ErrorsNameTheRecordAndTheField) {
  InputError e = ErrorOf("fly");
  EXPECT_EQ(e.source(), "cmds");
  EXPECT_EQ(e.record(), "line 1");
  EXPECT_EQ(e.field(), "command");
  EXPECT_NE(e.message().find("unknown command 'fly'"), std::string::npos) << e.message();
  EXPECT_EQ(ErrorOf("pause now").field(), "pause");
  EXPECT_EQ(ErrorOf("takeover 1 2").field(), "takeover");
  EXPECT_EQ(ErrorOf("takeover 0 0 x 0").field(), "vz");
  EXPECT_EQ(ErrorOf("takeover 0 0 0 inf").field(), "yaw_rate");
  EXPECT_EQ(ErrorOf("goal").field(), "goal");
  e = ErrorOf("goal 1,2,3,2,0,0,0");
  EXPECT_EQ(e.record(), "line 1");
  EXPECT_NE(e.message().find("unit"), std::string::npos) << e.message();
}

TEST(ControlCommand, StatusIsTheLastTickAsJson) {
  TickRecord t;
  t.time = 12.5;
  t.phase = "fly";
  t.mode = "explore";
  t.tracking = "good";
  t.goal_index = 1;
  t.has_estimate = true;
  t.est_position = Eigen::Vector3d(1, 2, 3);
  EXPECT_EQ(TickStatusJson(t).substr(0, 1), "{");
  EXPECT_NE(TickStatusJson(t).find("\"est_position\":[1.0,2.0,3.0]"), std::string::npos)
      << TickStatusJson(t);
  EXPECT_NE(TickStatusJson(t).find("\"mode\":\"explore\""), std::string::npos);
  t.has_estimate = false;
  EXPECT_NE(TickStatusJson(t).find("\"est_position\":null"), std::string::npos);
}

// A connected client socket (fails the test if it cannot connect).
int Connect(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  EXPECT_EQ(connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0)
      << std::strerror(errno);
  return fd;
}

void Send(int fd, const std::string& s) {
  ASSERT_EQ(send(fd, s.data(), s.size(), MSG_NOSIGNAL), static_cast<ssize_t>(s.size()));
}

std::string ReadSome(int fd) {
  char buf[256];
  const ssize_t n = recv(fd, buf, sizeof(buf), MSG_DONTWAIT);
  return n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string();
}

TEST(ControlSocket, AnswersEachCompleteLineOfEachClient) {
  amloc::testing::TempDir dir;
  const std::string path = dir.File("c.sock");
  std::vector<std::string> lines;
  auto handle = [&](const std::string& line) {
    lines.push_back(line);
    return line == "quiet" ? std::string() : "re " + line;
  };
  {
    ControlSocket server(path);
    EXPECT_TRUE(std::filesystem::exists(path));
    const int a = Connect(path), b = Connect(path);
    Send(a, "pau");
    EXPECT_EQ(server.Poll(handle), 0);  // no complete line yet
    EXPECT_EQ(server.num_clients(), 2u);
    Send(a, "se\nquiet\nstatus\n");
    Send(b, "stop\n");
    EXPECT_EQ(server.Poll(handle), 4);
    EXPECT_EQ(lines, (std::vector<std::string>{"pause", "quiet", "status", "stop"}));
    EXPECT_EQ(ReadSome(a), "re pause\nre status\n");
    EXPECT_EQ(ReadSome(b), "re stop\n");
    // A client that sends and hangs up: its line counts, then it is dropped.
    const int c = Connect(path);
    Send(c, "estop\n");
    close(c);
    close(b);
    EXPECT_EQ(server.Poll(handle), 1);
    EXPECT_EQ(lines.back(), "estop");
    EXPECT_EQ(server.num_clients(), 1u);
    close(a);
  }
  EXPECT_FALSE(std::filesystem::exists(path)) << "removed by the destructor";
}

TEST(ControlSocket, ReplacesAStaleSocketButNoOtherFile) {
  amloc::testing::TempDir dir;
  const std::string path = dir.File("c.sock");
  {
    ControlSocket first(path);
    // A second server at the same path replaces the first's socket file.
    ControlSocket second(path);
    EXPECT_TRUE(std::filesystem::exists(path));
  }
  const std::string file = dir.File("notes.txt");
  std::ofstream(file) << "keep me\n";
  try {
    ControlSocket s(file);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(e.message().find("not a socket"), std::string::npos) << e.message();
  }
  std::ifstream in(file);
  std::string text;
  std::getline(in, text);
  EXPECT_EQ(text, "keep me");
  EXPECT_THROW(ControlSocket(std::string(200, 'x')), InputError);
}

}  // namespace
}  // namespace amloc::online
