// The Tello video path: an H.264 elementary stream (made here with
// cv::VideoWriter through FFmpeg/libx264, as the Tello sends raw H.264 over
// UDP) is sent in 1460-byte datagrams to the link's video port and must come
// out of PollFrames as gray images with the content that went in.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <iterator>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "amloc/online/fake_tello.h"
#include "amloc/online/tello_link.h"
#include "common/test_util.h"
#include "common/video_test_util.h"

namespace amloc::online {
namespace {

using amloc::testing::FreeUdpPort;

TEST(TelloVideo, DecodesAnH264StreamFromUdp) {
  amloc::testing::TempDir dir;
  const std::vector<uint8_t> bytes = amloc::testing::H264TestStream(dir, 60);
  if (bytes.empty()) GTEST_SKIP() << "this OpenCV cannot write H.264 (no FFmpeg/libx264)";
  ASSERT_GT(bytes.size(), 1000u);
  // Raw H.264 starts with an Annex B start code, as the Tello's stream.
  EXPECT_EQ(bytes[0], 0);
  EXPECT_EQ(bytes[1], 0);
  EXPECT_EQ(bytes[2], 0);
  EXPECT_EQ(bytes[3], 1);

  FakeTelloOptions f;
  f.state_port = 0;
  FakeTello fake(f);
  std::string error;
  ASSERT_TRUE(fake.Start(&error)) << error;
  TelloLinkOptions o;
  o.drone_host = "127.0.0.1";
  o.drone_port = fake.command_port();
  o.state_port = 0;
  o.video = true;
  o.video_port = FreeUdpPort();
  ASSERT_GT(o.video_port, 0);
  o.command_timeout_s = 0.5;
  TelloLink link(o);
  ASSERT_TRUE(link.Connect(&error)) << error;
  EXPECT_TRUE(fake.ReceivedCommand("streamon"));

  UdpSocket sender;
  ASSERT_TRUE(sender.Open("127.0.0.1", 0, &error)) << error;
  const UdpEndpoint to{"127.0.0.1", o.video_port};
  std::vector<LinkFrame> frames;
  // Send the stream a few times (FFmpeg probes the first packets), 1460-byte
  // datagrams as the Tello does, paced so the loopback buffer never overflows.
  for (int round = 0; round < 8 && frames.size() < 10; ++round) {
    for (size_t off = 0; off < bytes.size(); off += 1460) {
      const size_t n = std::min<size_t>(1460, bytes.size() - off);
      sender.SendTo(to, bytes.data() + off, n);
      std::this_thread::sleep_for(std::chrono::microseconds(300));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    for (LinkFrame& fr : link.PollFrames()) frames.push_back(std::move(fr));
  }
  ASSERT_GE(frames.size(), 10u) << "decoded frames";
  for (size_t i = 1; i < frames.size(); ++i) EXPECT_GT(frames[i].index, frames[i - 1].index);
  const cv::Mat& g = frames.back().gray;
  ASSERT_EQ(g.type(), CV_8UC1);
  ASSERT_EQ(g.cols, 320);
  ASSERT_EQ(g.rows, 240);
  // Content survives the lossy codec: bright left, dark right (bar excluded
  // by taking medians of columns far from the edge).
  const double left = cv::mean(g(cv::Rect(20, 0, 120, 240)))[0];
  const double right = cv::mean(g(cv::Rect(180, 0, 120, 240)))[0];
  EXPECT_GT(left, 170);
  EXPECT_LT(right, 90);
}

}  // namespace
}  // namespace amloc::online
