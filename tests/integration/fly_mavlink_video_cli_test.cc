// `amloc fly --link mavlink:... --video URL --camera ...` end to end: the fake
// autopilot runs in this process, a thread sends an H.264 stream (made with
// cv::VideoWriter through FFmpeg/libx264) as raw UDP datagrams to the video
// port, and a dry-run flight of a few seconds must receive the frames. Also
// the option checks (one error line, exit 2, no output).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "amloc/online/fake_autopilot.h"
#include "amloc/online/udp_socket.h"
#include "common/test_util.h"
#include "common/video_test_util.h"

namespace amloc::testing {
namespace {

namespace fs = std::filesystem;
using online::FakeAutopilot;
using online::FakeAutopilotOptions;
using online::UdpEndpoint;
using online::UdpSocket;


std::string WriteGoals(const TempDir& dir) {
  const std::string path = dir.File("goals.csv");
  std::ofstream(path) << "id,tx,ty,tz,qw,qx,qy,qz\n1,1,0,1,1,0,0,0\n";
  return path;
}

TEST(FlyMavlinkVideoCli, DryRunReceivesTheVideoFrames) {
  TempDir dir;
  // 15 frames (0.5 s): a key frame with SPS/PPS at the start of every pass,
  // as a live sender configured for frequent key frames (docs/links.md).
  const auto h264 = H264TestStream(dir, 15);
  if (h264.empty()) GTEST_SKIP() << "this OpenCV cannot write H.264 (no FFmpeg/libx264)";
  FakeAutopilotOptions f;
  f.heartbeat_hz = 5.0;
  FakeAutopilot fake(f);
  std::string error;
  ASSERT_TRUE(fake.Start(&error)) << error;
  const int local_port = FreeUdpPort(), video_port = FreeUdpPort();
  ASSERT_GT(local_port, 0);
  ASSERT_GT(video_port, 0);

  std::atomic<bool> stop{false};
  std::thread sender([&] {
    UdpSocket s;
    std::string e;
    if (!s.Open("127.0.0.1", 0, &e)) return;
    const UdpEndpoint to{"127.0.0.1", video_port};
    // About real time: the 15 frames (30 fps) of one pass spread over 0.5 s.
    const size_t datagrams = (h264.size() + 1459) / 1460;
    const auto gap = std::chrono::duration<double>(0.5 / static_cast<double>(datagrams));
    while (!stop) {
      for (size_t off = 0; off < h264.size() && !stop; off += 1460) {
        s.SendTo(to, h264.data() + off, std::min<size_t>(1460, h264.size() - off));
        std::this_thread::sleep_for(gap);
      }
    }
  });
  const std::string out = dir.File("flight");
  const CommandResult r = RunAmloc(
      "fly --link mavlink:udp://127.0.0.1:" + std::to_string(local_port) + " --drone-port " +
      std::to_string(fake.port()) + " --video udp://@0.0.0.0:" + std::to_string(video_port) +
      " --camera 300,300,159.5,119.5,320,240 --slam orb --goals " + WriteGoals(dir) +
      " --dry-run --max-duration 3 --no-plots --json -o " + out);
  stop = true;
  sender.join();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  RecordProperty("frames_received", j["frames_received"].get<int>());
  RecordProperty("frames_processed", j["frames_processed"].get<int>());
  EXPECT_GE(j["frames_received"].get<int>(), 10) << r.err;
  EXPECT_NE(j["link"].get<std::string>().find("video udp://@0.0.0.0:" + std::to_string(video_port)),
            std::string::npos)
      << j["link"];
  EXPECT_TRUE(fs::exists(out + "/report.json"));
  // A dry run never arms.
  EXPECT_FALSE(fake.status().ever_armed);
}

TEST(FlyMavlinkVideoCli, VideoAndCameraOptionsAreChecked) {
  TempDir dir;
  const std::string goals = WriteGoals(dir);
  const std::string out = dir.File("flight");
  const std::string mav = "fly --link mavlink:udp://127.0.0.1:1 --drone-port 2 --goals " + goals +
                          " --dry-run --no-plots -o " + out;
  const std::string bad_camera = dir.File("cam.yaml");
  std::ofstream(bad_camera) << "model: PINHOLE\nwidth: 320\n";  // no height, no params
  struct Case {
    std::string args, must_name;
  };
  const std::vector<Case> cases = {
      {mav + " --video udp://@0.0.0.0:5600", "--camera"},
      {mav + " --camera 300,300,160,120,320,240", "--video"},
      {mav + " --video udp://@0.0.0.0:5600 --camera 300,300,160,120", "fx,fy,cx,cy,w,h"},
      {mav + " --video udp://@0.0.0.0:5600 --camera 300,300,160,120,0,240", "w,h"},
      {mav + " --video " + dir.File("no_such.mp4") + " --camera 300,300,160,120,320,240",
       "no_such.mp4"},
      {mav + " --video udp://@0.0.0.0:5600 --camera " + bad_camera, "cam.yaml"},
      {"fly --link tello --goals " + goals + " --video udp://@0.0.0.0:5600 -o " + out, "--video"},
      {"fly --world lab --video udp://@0.0.0.0:5600 -o " + out, "--video"},
      // The latency: seconds in [0, 5), for a link with video.
      {mav + " --video udp://@0.0.0.0:5600 --camera 300,300,160,120,320,240 "
             "--video-latency=-0.1",
       "--video-latency"},
      {mav + " --video udp://@0.0.0.0:5600 --camera 300,300,160,120,320,240 "
             "--video-latency 150",
       "not milliseconds"},
      {mav + " --video-latency 0.15", "--video-latency"},
      {"fly --world lab --video-latency 0.15 -o " + out, "--video-latency"},
  };
  for (const Case& c : cases) {
    const CommandResult r = RunAmloc(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("amloc: error:", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(c.must_name), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.args;
  }
}

TEST(FlyMavlinkVideoCli, WithoutVideoTheErrorNamesTheVideoOption) {
  TempDir dir;
  FakeAutopilotOptions f;
  f.heartbeat_hz = 5.0;
  FakeAutopilot fake(f);
  std::string error;
  ASSERT_TRUE(fake.Start(&error)) << error;
  const int local_port = FreeUdpPort();
  ASSERT_GT(local_port, 0);
  const std::string out = dir.File("flight");
  const CommandResult r =
      RunAmloc("fly --link mavlink:udp://127.0.0.1:" + std::to_string(local_port) +
               " --drone-port " + std::to_string(fake.port()) + " --goals " + WriteGoals(dir) +
               " --dry-run --max-duration 3 --no-plots -o " + out);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--video URL"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--camera"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fake.status().ever_armed);
}

TEST(FlyMavlinkVideoCli, HelpNamesTheVideoOptions) {
  const CommandResult r = RunAmloc("fly --help");
  ASSERT_EQ(r.exit_code, 0);
  for (const char* k :
       {"--video", "--camera", "fx,fy,cx,cy,w,h", "udp://@0.0.0.0:5600", ".sdp", "--video-latency"})
    EXPECT_NE(r.out.find(k), std::string::npos) << k;
}

}  // namespace
}  // namespace amloc::testing
