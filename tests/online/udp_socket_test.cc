// The UDP socket wrapper on 127.0.0.1 with ephemeral ports.
#include "amloc/online/udp_socket.h"

#include <gtest/gtest.h>

namespace amloc::online {
namespace {

TEST(UdpSocket, EphemeralPortsSendAndReceive) {
  UdpSocket a, b;
  std::string error;
  ASSERT_TRUE(a.Open("127.0.0.1", 0, &error)) << error;
  ASSERT_TRUE(b.Open("127.0.0.1", 0, &error)) << error;
  EXPECT_GT(a.local_port(), 0);
  EXPECT_NE(a.local_port(), b.local_port());
  ASSERT_TRUE(a.SendTo({"127.0.0.1", b.local_port()}, "hello"));
  std::vector<uint8_t> data;
  UdpEndpoint from;
  ASSERT_TRUE(b.Receive(&data, 2.0, &from));
  EXPECT_EQ(std::string(data.begin(), data.end()), "hello");
  EXPECT_EQ(from.host, "127.0.0.1");
  EXPECT_EQ(from.port, a.local_port());
  // Nothing more: a zero timeout returns at once with false.
  EXPECT_FALSE(b.Receive(&data, 0.0));
  const std::vector<size_t> none = WaitReadable({&a, &b}, 0.0);
  EXPECT_TRUE(none.empty());
  ASSERT_TRUE(b.SendTo({"127.0.0.1", a.local_port()}, "x"));
  const std::vector<size_t> ready = WaitReadable({&a, &b}, 2.0);
  ASSERT_EQ(ready.size(), 1u);
  EXPECT_EQ(ready[0], 0u);
}

TEST(UdpSocket, ReportsBindErrors) {
  UdpSocket a, b;
  std::string error;
  ASSERT_TRUE(a.Open("127.0.0.1", 0, &error)) << error;
  EXPECT_FALSE(b.Open("127.0.0.1", a.local_port(), &error));  // taken
  EXPECT_NE(error.find("cannot bind"), std::string::npos) << error;
  EXPECT_FALSE(b.Open("127.0.0.1", 70000, &error));
  EXPECT_FALSE(b.Open("no.such.host.invalid", 0, &error));
  EXPECT_FALSE(b.is_open());
  EXPECT_FALSE(b.SendTo({"127.0.0.1", a.local_port()}, "x", &error));
}

TEST(UdpSocket, MovesOwnership) {
  UdpSocket a;
  std::string error;
  ASSERT_TRUE(a.Open("127.0.0.1", 0, &error)) << error;
  const int port = a.local_port();
  UdpSocket b = std::move(a);
  EXPECT_FALSE(a.is_open());  // NOLINT(bugprone-use-after-move): moved-from state is defined
  EXPECT_TRUE(b.is_open());
  EXPECT_EQ(b.local_port(), port);
}

TEST(UdpSocket, ResolvesNumericAndLocalhost) {
  std::string address;
  EXPECT_TRUE(ResolveIpv4("192.168.10.1", &address));
  EXPECT_EQ(address, "192.168.10.1");
  EXPECT_TRUE(ResolveIpv4("localhost", &address));
  EXPECT_EQ(address.rfind("127.", 0), 0u) << address;
}

}  // namespace
}  // namespace amloc::online
