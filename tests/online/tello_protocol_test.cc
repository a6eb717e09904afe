// The Tello SDK text protocol: state parsing, rc mapping, go ranges.
#include "amloc/online/tello_protocol.h"

#include <gtest/gtest.h>

#include <cmath>

namespace amloc::online {
namespace {

TEST(TelloState, ParsesTheSdkExampleLine) {
  TelloState s;
  ASSERT_TRUE(ParseTelloState(
      "mid:-1;x:-100;y:-100;z:-100;mpry:-1,-1,-1;pitch:0;roll:0;yaw:-3;vgx:0;vgy:0;vgz:1;"
      "templ:58;temph:60;tof:71;h:50;bat:82;baro:-57.14;time:14;agx:17.00;agy:-4.00;agz:-956.00;"
      "\r\n",
      &s));
  EXPECT_EQ(s.Number("yaw"), -3.0);
  EXPECT_EQ(s.Number("h"), 50.0);
  EXPECT_EQ(s.Number("bat"), 82.0);
  EXPECT_DOUBLE_EQ(*s.Number("baro"), -57.14);
  EXPECT_DOUBLE_EQ(*s.Number("agz"), -956.0);
  EXPECT_EQ(s.fields.at("mpry"), "-1,-1,-1");  // not a number, kept as text
  EXPECT_FALSE(s.Number("mpry").has_value());
  EXPECT_EQ(s.fields.size(), 21u);
}

TEST(TelloState, KeepsUnknownKeysAndToleratesMissingOnes) {
  TelloState s;
  ASSERT_TRUE(ParseTelloState("pitch:1;roll:2;newkey:abc;yaw:90", &s));  // no trailing ';'
  EXPECT_EQ(s.fields.at("newkey"), "abc");
  EXPECT_EQ(s.Number("yaw"), 90.0);
  EXPECT_FALSE(s.Number("bat").has_value());
  EXPECT_FALSE(s.Number("h").has_value());
}

TEST(TelloState, RejectsGarbage) {
  TelloState s;
  EXPECT_FALSE(ParseTelloState("", &s));
  EXPECT_FALSE(ParseTelloState("ok", &s));
  EXPECT_FALSE(ParseTelloState(";;;:5;", &s));  // empty key
  EXPECT_FALSE(ParseTelloState(std::string("\x01\x02\xff", 3), &s));
}

TEST(TelloRc, MapsBodyVelocityWithTheScale) {
  TelloRcScale scale;  // 1 m/s, 1 m/s, pi/2 rad/s
  VelocityCommand c;
  c.velocity = Eigen::Vector3d(0.5, 0.25, -0.1);  // forward, left, down
  c.yaw_rate = 0.5;                               // CCW
  bool clamped = true;
  const TelloRc rc = RcFromVelocity(c, scale, &clamped);
  EXPECT_FALSE(clamped);
  EXPECT_EQ(rc.a, -25);  // left is negative a (a + is right)
  EXPECT_EQ(rc.b, 50);
  EXPECT_EQ(rc.c, -10);
  EXPECT_EQ(rc.d, -32);  // 0.5 / (pi/2) = 0.318 -> 32, CCW is negative d
  EXPECT_EQ(FormatRc(rc), "rc -25 50 -10 -32");
}

TEST(TelloRc, ClampsToTheStickRange) {
  TelloRcScale scale;
  scale.full_speed_mps = 0.5;
  VelocityCommand c;
  c.velocity = Eigen::Vector3d(2.0, 0.0, std::nan(""));
  bool clamped = false;
  const TelloRc rc = RcFromVelocity(c, scale, &clamped);
  EXPECT_TRUE(clamped);
  EXPECT_EQ(rc.b, 100);
  EXPECT_EQ(rc.c, 0);
}

TEST(TelloRc, ParsesOnlyValidCommands) {
  TelloRc rc;
  EXPECT_TRUE(ParseRc("rc 10 -20 30 -100", &rc));
  EXPECT_EQ(rc, (TelloRc{10, -20, 30, -100}));
  EXPECT_FALSE(ParseRc("rc 10 -20 30", &rc));
  EXPECT_FALSE(ParseRc("rc 10 -20 30 101", &rc));
  EXPECT_FALSE(ParseRc("rc 1 2 3 x", &rc));
  EXPECT_FALSE(ParseRc("go 1 2 3 4", &rc));
}

TEST(TelloGo, EnforcesTheSdkRanges) {
  std::string error;
  EXPECT_EQ(FormatGo(100, -50, 0, 50, &error), "go 100 -50 0 50");
  EXPECT_EQ(FormatGo(500, -500, 500, 10, &error), "go 500 -500 500 10");
  EXPECT_EQ(FormatGo(501, 0, 0, 50, &error), "");
  EXPECT_NE(error.find("[-500, 500]"), std::string::npos);
  EXPECT_EQ(FormatGo(20, -20, 20, 50, &error), "");  // all within [-20, 20]
  EXPECT_NE(error.find("[-20, 20]"), std::string::npos);
  EXPECT_EQ(FormatGo(21, 0, 0, 50, &error), "go 21 0 0 50");
  EXPECT_EQ(FormatGo(100, 0, 0, 9, &error), "");
  EXPECT_EQ(FormatGo(100, 0, 0, 101, &error), "");
  int x, y, z, s;
  EXPECT_TRUE(ParseGo("go 30 0 0 10", &x, &y, &z, &s, &error));
  EXPECT_EQ(x, 30);
  EXPECT_FALSE(ParseGo("go 0 0 0 10", &x, &y, &z, &s, &error));
}

TEST(TelloReply, Classifies) {
  EXPECT_EQ(ClassifyReply("ok"), TelloReplyKind::kOk);
  EXPECT_EQ(ClassifyReply("OK\r\n"), TelloReplyKind::kOk);
  EXPECT_EQ(ClassifyReply("error Motor stop"), TelloReplyKind::kError);
  EXPECT_EQ(ClassifyReply("87"), TelloReplyKind::kValue);
  EXPECT_EQ(TrimReply(std::string("ok\0\0", 4)), "ok");
}

}  // namespace
}  // namespace amloc::online
