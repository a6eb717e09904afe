// The MAVLink link's camera: while the fake autopilot runs, an H.264 stream
// (made here with cv::VideoWriter through FFmpeg/libx264) is sent to the
// link's video URL, as raw datagrams (udp://) and as RTP described by an SDP
// file (the way PX4 SITL's gazebo camera sends it to UDP 5600; sent in real
// time, 30 pictures per second), and must come
// out of PollFrames as grey frames of the camera's size with the content that
// went in. A stream that never comes leaves the link working.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <iterator>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "amloc/core/error.h"
#include "amloc/online/fake_autopilot.h"
#include "amloc/online/mavlink_link.h"
#include "common/test_util.h"
#include "common/video_test_util.h"

namespace amloc::online {
namespace {

using amloc::testing::FreeUdpPort;
using amloc::testing::H264TestStream;

// The NAL units of an Annex B stream (start codes removed).
std::vector<std::vector<uint8_t>> NalUnits(const std::vector<uint8_t>& b) {
  std::vector<size_t> starts;  // first byte after each start code
  for (size_t i = 0; i + 3 <= b.size(); ++i) {
    if (b[i] == 0 && b[i + 1] == 0 && b[i + 2] == 1) {
      starts.push_back(i + 3);
      i += 2;
    }
  }
  std::vector<std::vector<uint8_t>> nals;
  for (size_t k = 0; k < starts.size(); ++k) {
    size_t end = k + 1 < starts.size() ? starts[k + 1] - 3 : b.size();
    while (end > starts[k] && b[end - 1] == 0) --end;  // the 4-byte start code's zero
    nals.emplace_back(b.begin() + starts[k], b.begin() + end);
  }
  return nals;
}

// RTP/H.264 packets (RFC 6184: single NAL unit packets, FU-A above 1200
// bytes), payload type 96, 90 kHz clock, the marker bit on the last packet of
// each picture (one slice per picture, as x264 writes by default).
std::vector<std::vector<uint8_t>> RtpPackets(const std::vector<uint8_t>& annexb, uint16_t* seq,
                                             uint32_t* timestamp) {
  constexpr size_t kMax = 1200;
  std::vector<std::vector<uint8_t>> packets;
  auto header = [&](bool marker) {
    std::vector<uint8_t> h = {0x80,
                              static_cast<uint8_t>(96 | (marker ? 0x80 : 0)),
                              static_cast<uint8_t>(*seq >> 8),
                              static_cast<uint8_t>(*seq & 0xFF),
                              static_cast<uint8_t>(*timestamp >> 24),
                              static_cast<uint8_t>(*timestamp >> 16),
                              static_cast<uint8_t>(*timestamp >> 8),
                              static_cast<uint8_t>(*timestamp),
                              0x12,
                              0x34,
                              0x56,
                              0x78};  // SSRC
    ++*seq;
    return h;
  };
  for (const auto& nal : NalUnits(annexb)) {
    if (nal.empty()) continue;
    const int type = nal[0] & 0x1F;
    const bool picture = type == 1 || type == 5;
    if (nal.size() <= kMax) {
      auto p = header(picture);
      p.insert(p.end(), nal.begin(), nal.end());
      packets.push_back(std::move(p));
    } else {
      for (size_t off = 1; off < nal.size(); off += kMax) {
        const size_t n = std::min(kMax, nal.size() - off);
        const bool first = off == 1, last = off + n == nal.size();
        auto p = header(picture && last);
        p.push_back(static_cast<uint8_t>((nal[0] & 0xE0) | 28));  // FU indicator
        p.push_back(static_cast<uint8_t>((first ? 0x80 : 0) | (last ? 0x40 : 0) | type));
        p.insert(p.end(), nal.begin() + off, nal.begin() + off + n);
        packets.push_back(std::move(p));
      }
    }
    if (picture) *timestamp += 3000;  // 30 fps at 90 kHz
  }
  return packets;
}

struct Rig {
  // read_timeout_s: how long the link's video source waits for a decodable
  // frame before it reopens the stream, and the longest its shutdown waits.
  Rig(const std::string& video_url, Camera camera, double read_timeout_s = 1.0,
      double video_latency_s = 0.0) {
    FakeAutopilotOptions f;
    f.heartbeat_hz = 5.0;
    std::string error;
    EXPECT_TRUE(fake.Start(&error)) << error;
    MavlinkLinkOptions o;
    o.autopilot_host = "127.0.0.1";
    o.autopilot_port = fake.port();
    o.local_port = 0;
    o.heartbeat_rate_hz = 5.0;
    o.connect_timeout_s = 3.0;
    o.video_url = video_url;
    o.camera = camera;
    o.video_open_timeout_s = 1.0;
    o.video_read_timeout_s = read_timeout_s;
    o.video_reopen_delay_s = 0.2;
    o.video_latency_s = video_latency_s;
    link = std::make_unique<MavlinkLink>(o);
  }
  FakeAutopilot fake;
  std::unique_ptr<MavlinkLink> link;
};

// Sends datagrams to 127.0.0.1:port in rounds (FFmpeg probes the first
// packets, so one pass may be spent opening), polling the link after each
// round, until `want` frames arrived or the rounds are used up.
std::vector<LinkFrame> SendAndCollect(MavlinkLink& link, int port,
                                      const std::vector<std::vector<uint8_t>>& datagrams,
                                      size_t want) {
  UdpSocket sender;
  std::string error;
  EXPECT_TRUE(sender.Open("127.0.0.1", 0, &error)) << error;
  const UdpEndpoint to{"127.0.0.1", port};
  std::vector<LinkFrame> frames;
  for (int round = 0; round < 10 && frames.size() < want; ++round) {
    for (const auto& d : datagrams) {
      sender.SendTo(to, d.data(), d.size());
      std::this_thread::sleep_for(std::chrono::microseconds(300));  // loopback buffer
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    for (LinkFrame& f : link.PollFrames()) frames.push_back(std::move(f));
  }
  return frames;
}

std::vector<std::vector<uint8_t>> Chunks(const std::vector<uint8_t>& bytes, size_t size) {
  std::vector<std::vector<uint8_t>> out;
  for (size_t off = 0; off < bytes.size(); off += size)
    out.emplace_back(bytes.begin() + off, bytes.begin() + std::min(bytes.size(), off + size));
  return out;
}

// Bright left, dark right, wherever the bar is (means over wide columns).
void ExpectContent(const cv::Mat& g) {
  ASSERT_EQ(g.type(), CV_8UC1);
  const int w = g.cols, h = g.rows;
  const double left = cv::mean(g(cv::Rect(w / 16, 0, w * 6 / 16, h)))[0];
  const double right = cv::mean(g(cv::Rect(w * 9 / 16, 0, w * 6 / 16, h)))[0];
  EXPECT_GT(left, 170);
  EXPECT_LT(right, 90);
}

TEST(MavlinkVideo, DecodesRawH264FromUdpWhileTelemetryFlows) {
  amloc::testing::TempDir dir;
  const auto h264 = H264TestStream(dir, 60);
  if (h264.empty()) GTEST_SKIP() << "this OpenCV cannot write H.264 (no FFmpeg/libx264)";
  const int port = FreeUdpPort();
  ASSERT_GT(port, 0);
  // With the vehicle's capture-to-decode latency (0.15 s) given.
  Rig rig(UdpVideoUrl(port), Camera::Pinhole(1, 320, 240, 300, 300, 160, 120), 1.0, 0.15);
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  EXPECT_NE(rig.link->Describe().find("video udp://@0.0.0.0:" + std::to_string(port)),
            std::string::npos)
      << rig.link->Describe();
  const auto frames = SendAndCollect(*rig.link, port, Chunks(h264, 1460), 10);
  ASSERT_GE(frames.size(), 10u) << "decoded frames";
  const double now = rig.link->Now();
  for (size_t i = 0; i < frames.size(); ++i) {
    ASSERT_EQ(frames[i].gray.cols, 320);
    ASSERT_EQ(frames[i].gray.rows, 240);
    EXPECT_FALSE(frames[i].has_truth);  // no pose on a real link
    EXPECT_GT(frames[i].arrival_time, 0.0);
    EXPECT_LE(frames[i].arrival_time, now);
    EXPECT_NEAR(frames[i].arrival_time - frames[i].capture_time, 0.15, 1e-9);
    if (i > 0) {
      EXPECT_GT(frames[i].index, frames[i - 1].index);
      EXPECT_GE(frames[i].capture_time, frames[i - 1].capture_time);
    }
  }
  ExpectContent(frames.back().gray);
  // The autopilot's telemetry went on meanwhile.
  const LinkState s = rig.link->State();
  EXPECT_TRUE(s.connected);
  EXPECT_TRUE(s.has_position);
  EXPECT_EQ(rig.link->camera().width, 320);
  EXPECT_GE(rig.link->video_stats().opens, 1u);
}

TEST(MavlinkVideo, ResizesFramesToTheCamera) {
  amloc::testing::TempDir dir;
  const auto h264 = H264TestStream(dir, 60);
  if (h264.empty()) GTEST_SKIP() << "this OpenCV cannot write H.264 (no FFmpeg/libx264)";
  const int port = FreeUdpPort();
  ASSERT_GT(port, 0);
  Rig rig(UdpVideoUrl(port), Camera::Pinhole(1, 160, 120, 150, 150, 80, 60));
  std::string error;
  ASSERT_TRUE(rig.link->Connect(&error)) << error;
  const auto frames = SendAndCollect(*rig.link, port, Chunks(h264, 1460), 5);
  ASSERT_GE(frames.size(), 5u);
  ASSERT_EQ(frames.back().gray.cols, 160);
  ASSERT_EQ(frames.back().gray.rows, 120);
  ExpectContent(frames.back().gray);
  EXPECT_EQ(rig.link->video_stats().decoded_width, 320);
}

TEST(MavlinkVideo, DecodesRtpH264ThroughAnSdpFile) {
  amloc::testing::TempDir dir;
  const auto h264 = H264TestStream(dir, 30);  // one key frame per pass: every second
  if (h264.empty()) GTEST_SKIP() << "this OpenCV cannot write H.264 (no FFmpeg/libx264)";
  const int port = FreeUdpPort();
  ASSERT_GT(port, 0);
  // The SDP file PX4's documentation gives for its gazebo camera (port 5600
  // there), with our port.
  const std::string sdp = dir.File("stream.sdp");
  std::ofstream(sdp) << "v=0\n"
                     << "o=- 0 0 IN IP4 127.0.0.1\n"
                     << "s=amloc test\n"
                     << "c=IN IP4 127.0.0.1\n"
                     << "t=0 0\n"
                     << "m=video " << port << " RTP/AVP 96\n"
                     << "a=rtpmap:96 H264/90000\n"
                     << "a=fmtp:96 packetization-mode=1\n";
  // The decoder joins between two key frames (1 s apart): wait longer.
  auto rig = std::make_unique<Rig>(sdp, Camera::Pinhole(1, 320, 240, 300, 300, 160, 120), 1.5);
  std::string error;
  ASSERT_TRUE(rig->link->Connect(&error)) << error;
  // One live stream in real time (30 pictures a second, sequence numbers and
  // timestamps going on across passes), from its own thread until the end.
  std::atomic<bool> stop{false};
  std::thread sender([&] {
    UdpSocket s;
    std::string e;
    if (!s.Open("127.0.0.1", 0, &e)) return;
    const UdpEndpoint to{"127.0.0.1", port};
    uint16_t seq = 1;
    uint32_t timestamp = 0;
    for (int pass = 0; pass < 20 && !stop; ++pass) {
      for (const auto& p : RtpPackets(h264, &seq, &timestamp)) {
        if (stop) break;
        s.SendTo(to, p.data(), p.size());
        if (p[1] & 0x80) std::this_thread::sleep_for(std::chrono::microseconds(33333));
      }
    }
  });
  std::vector<LinkFrame> frames;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  while (frames.size() < 10 && std::chrono::steady_clock::now() < end) {
    rig->link->Advance(0.05);
    for (LinkFrame& f : rig->link->PollFrames()) frames.push_back(std::move(f));
  }
  const bool connected = rig->link->State().connected;
  rig.reset();  // while the stream still flows
  stop = true;
  sender.join();
  ASSERT_GE(frames.size(), 10u) << "decoded RTP frames";
  ASSERT_EQ(frames.back().gray.cols, 320);
  ASSERT_EQ(frames.back().gray.rows, 240);
  ExpectContent(frames.back().gray);
  EXPECT_TRUE(connected);
}

TEST(MavlinkVideo, MissingStreamLeavesTheLinkWorking) {
  const int port = FreeUdpPort();
  ASSERT_GT(port, 0);
  auto rig =
      std::make_unique<Rig>(UdpVideoUrl(port), Camera::Pinhole(1, 320, 240, 300, 300, 160, 120));
  std::string error;
  ASSERT_TRUE(rig->link->Connect(&error)) << error;
  // Telemetry arrives, frames do not, for longer than the video timeouts.
  size_t frames = 0;
  for (int i = 0; i < 15; ++i) {
    rig->link->Advance(0.1);
    frames += rig->link->PollFrames().size();
  }
  EXPECT_EQ(frames, 0u);
  const LinkState s = rig->link->State();
  EXPECT_TRUE(s.connected);
  EXPECT_TRUE(s.has_position);
  EXPECT_EQ(rig->link->video_stats().decoded, 0u);
  EXPECT_EQ(rig->link->camera().width, 320);
  // Our heartbeats reach the autopilot.
  EXPECT_TRUE(rig->fake.status().gcs_heartbeats > 0);
  // Shutting down does not hang on the decoder (the bound is a safety net).
  const auto t0 = std::chrono::steady_clock::now();
  rig.reset();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
}

TEST(MavlinkVideo, WithoutVideoTheCameraErrorNamesTheOptions) {
  MavlinkLinkOptions o;
  MavlinkLink link(o);
  EXPECT_TRUE(link.PollFrames().empty());
  try {
    link.camera();
    FAIL() << "no camera expected";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("--video"), std::string::npos) << what;
    EXPECT_NE(what.find("--camera"), std::string::npos) << what;
  }
  EXPECT_NE(link.Describe().find("no video"), std::string::npos) << link.Describe();
}

}  // namespace
}  // namespace amloc::online
