// StreamVideoSource on files (MJPEG in AVI, written here with
// cv::VideoWriter): frames in order with the content that went in, grey,
// resized, the bounded queue keeping the newest, looping with the index going
// on, and sources that never open (retried, not busy-looped, stoppable).
#include "amloc/online/video_source.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "amloc/online/udp_socket.h"
#include "common/test_util.h"

namespace amloc::online {
namespace {

constexpr int kFrames = 20;

// Frame i is a flat grey 30 + 10 i (30 ... 220) with a dark 40x40 square in
// the top-left corner (so a transposed or flipped decode would show).
int Level(int i) { return 30 + 10 * i; }
cv::Mat TestFrame(int i) {
  cv::Mat m(240, 320, CV_8UC3, cv::Scalar::all(Level(i)));
  m(cv::Rect(0, 0, 40, 40)).setTo(cv::Scalar::all(0));
  return m;
}

// An MJPEG AVI (OpenCV's FFmpeg writer; MJPEG needs no external encoder).
bool WriteMjpeg(const std::string& path) {
  cv::VideoWriter w(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30,
                    cv::Size(320, 240));
  if (!w.isOpened()) return false;
  for (int i = 0; i < kFrames; ++i) w.write(TestFrame(i));
  w.release();
  return true;
}

bool WaitFor(const std::function<bool()>& cond, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (cond()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return cond();
}

double Clock() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Mean of the frame away from the dark corner square.
double BodyMean(const cv::Mat& g) {
  return cv::mean(g(cv::Rect(g.cols / 4, g.rows / 4, g.cols / 2, g.rows / 2)))[0];
}

class VideoSourceFile : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = dir_.File("clip.avi");
    if (!WriteMjpeg(path_)) GTEST_SKIP() << "this OpenCV cannot write MJPEG through FFmpeg";
  }
  VideoSourceOptions Options() const {
    VideoSourceOptions o;
    o.url = path_;
    o.pace_files = false;  // as fast as it decodes: the test needs no wall-clock pacing
    o.queue_size = 100;
    o.reopen_delay_s = 0.05;
    return o;
  }
  amloc::testing::TempDir dir_;
  std::string path_;
};

TEST_F(VideoSourceFile, DeliversEveryFrameInOrderAsGrey) {
  StreamVideoSource source(Options(), Clock);
  const double t0 = Clock();
  source.Start();
  ASSERT_TRUE(WaitFor([&] { return source.stats().finished; }, 10.0));
  const double t1 = Clock();
  const std::vector<LinkFrame> frames = source.Poll();
  ASSERT_EQ(frames.size(), static_cast<size_t>(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    const LinkFrame& f = frames[i];
    EXPECT_EQ(f.index, static_cast<uint64_t>(i));
    ASSERT_EQ(f.gray.type(), CV_8UC1);
    ASSERT_EQ(f.gray.cols, 320);
    ASSERT_EQ(f.gray.rows, 240);
    EXPECT_NEAR(BodyMean(f.gray), Level(i), 4.0) << "frame " << i;
    EXPECT_LT(cv::mean(f.gray(cv::Rect(5, 5, 30, 30)))[0], 15.0) << "corner of frame " << i;
    // Stamped on the given clock when decoded.
    EXPECT_GE(f.capture_time, t0);
    EXPECT_LE(f.capture_time, t1);
    EXPECT_EQ(f.arrival_time, f.capture_time);
    if (i > 0) {
      EXPECT_GE(f.capture_time, frames[i - 1].capture_time);
    }
  }
  const VideoSourceStats s = source.stats();
  EXPECT_EQ(s.decoded, static_cast<uint64_t>(kFrames));
  EXPECT_EQ(s.dropped, 0u);
  EXPECT_EQ(s.opens, 1u);
  EXPECT_EQ(s.decoded_width, 320);
  EXPECT_EQ(s.decoded_height, 240);
  EXPECT_FALSE(source.running());
  EXPECT_TRUE(source.Poll().empty());
}

// The latency correction: on a clock that stands still at 100 s every frame
// arrives at 100 s, and capture_time is 150 ms earlier (what the flight loop
// reads the dead-reckoned pose at).
TEST_F(VideoSourceFile, LatencyIsTakenOffTheCaptureTime) {
  VideoSourceOptions o = Options();
  o.latency_s = 0.15;
  StreamVideoSource source(o, [] { return 100.0; });
  source.Start();
  ASSERT_TRUE(WaitFor([&] { return source.stats().finished; }, 10.0));
  const auto frames = source.Poll();
  ASSERT_EQ(frames.size(), static_cast<size_t>(kFrames));
  for (const LinkFrame& f : frames) {
    EXPECT_EQ(f.arrival_time, 100.0);
    EXPECT_NEAR(f.capture_time, 99.85, 1e-12);
  }
}

TEST_F(VideoSourceFile, ResizesToTheCameraSize) {
  VideoSourceOptions o = Options();
  o.width = 160;
  o.height = 120;
  StreamVideoSource source(o, Clock);
  source.Start();
  ASSERT_TRUE(WaitFor([&] { return source.stats().finished; }, 10.0));
  const auto frames = source.Poll();
  ASSERT_EQ(frames.size(), static_cast<size_t>(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    ASSERT_EQ(frames[i].gray.cols, 160);
    ASSERT_EQ(frames[i].gray.rows, 120);
    EXPECT_NEAR(BodyMean(frames[i].gray), Level(i), 4.0);
    // The 40x40 corner is 20x20 now.
    EXPECT_LT(cv::mean(frames[i].gray(cv::Rect(3, 3, 14, 14)))[0], 15.0);
  }
  EXPECT_EQ(source.stats().decoded_width, 320);  // before resizing
}

TEST_F(VideoSourceFile, QueueKeepsTheNewestFrames) {
  VideoSourceOptions o = Options();
  o.queue_size = 5;
  StreamVideoSource source(o, Clock);
  source.Start();
  ASSERT_TRUE(WaitFor([&] { return source.stats().finished; }, 10.0));
  const auto frames = source.Poll();
  ASSERT_EQ(frames.size(), 5u);
  for (int k = 0; k < 5; ++k) {
    const int i = kFrames - 5 + k;
    EXPECT_EQ(frames[k].index, static_cast<uint64_t>(i));
    EXPECT_NEAR(BodyMean(frames[k].gray), Level(i), 4.0);
  }
  EXPECT_EQ(source.stats().dropped, static_cast<uint64_t>(kFrames - 5));
}

TEST_F(VideoSourceFile, LoopStartsOverAndTheIndexGoesOn) {
  VideoSourceOptions o = Options();
  o.loop_files = true;
  StreamVideoSource source(o, Clock);
  source.Start();
  std::vector<LinkFrame> frames;
  ASSERT_TRUE(WaitFor(
      [&] {
        for (auto& f : source.Poll()) frames.push_back(std::move(f));
        return frames.size() >= 2 * kFrames + 3;
      },
      15.0));
  source.Stop();
  EXPECT_FALSE(source.running());
  EXPECT_GE(source.stats().opens, 3u);
  for (size_t k = 0; k < frames.size(); ++k) {
    EXPECT_EQ(frames[k].index, k);
    EXPECT_NEAR(BodyMean(frames[k].gray), Level(static_cast<int>(k % kFrames)), 4.0) << k;
  }
}

TEST(VideoSource, MissingFileIsRetriedWithoutBusyLooping) {
  amloc::testing::TempDir dir;
  VideoSourceOptions o;
  o.url = dir.File("not_there.avi");
  o.reopen_delay_s = 0.1;
  StreamVideoSource source(o, Clock);
  source.Start();
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  const VideoSourceStats s = source.stats();
  source.Stop();
  EXPECT_GE(s.open_failures, 2u);   // retried...
  EXPECT_LE(s.open_failures, 12u);  // ... about every 0.1 s, not in a tight loop
  EXPECT_EQ(s.opens, 0u);
  EXPECT_FALSE(s.open);
  EXPECT_TRUE(source.Poll().empty());
}

TEST(VideoSource, SilentUdpStreamGivesNoFramesAndStops) {
  UdpSocket probe;
  std::string error;
  ASSERT_TRUE(probe.Open("127.0.0.1", 0, &error)) << error;
  const int port = probe.local_port();
  probe.Close();
  VideoSourceOptions o;
  o.url = UdpVideoUrl(port);
  o.open_timeout_s = 0.3;
  o.read_timeout_s = 0.3;
  o.reopen_delay_s = 0.1;
  StreamVideoSource source(o, Clock);
  source.Start();
  EXPECT_TRUE(source.running());
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  EXPECT_TRUE(source.Poll().empty());
  EXPECT_EQ(source.stats().decoded, 0u);
  // Stop returns (within an open timeout; the bound is a safety net).
  const auto t0 = std::chrono::steady_clock::now();
  source.Stop();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
  EXPECT_FALSE(source.running());
}

TEST(VideoSource, ClassifiesUrls) {
  EXPECT_EQ(ClassifyVideoUrl("udp://@0.0.0.0:5600"), VideoUrlKind::kUdp);
  EXPECT_EQ(ClassifyVideoUrl("UDP://127.0.0.1:11111"), VideoUrlKind::kUdp);
  EXPECT_EQ(ClassifyVideoUrl("rtsp://10.0.0.2:8554/live"), VideoUrlKind::kRtsp);
  EXPECT_EQ(ClassifyVideoUrl("/tmp/px4.sdp"), VideoUrlKind::kSdp);
  EXPECT_EQ(ClassifyVideoUrl("cam.SDP"), VideoUrlKind::kSdp);
  EXPECT_EQ(ClassifyVideoUrl("/dev/video2"), VideoUrlKind::kDevice);
  EXPECT_EQ(ClassifyVideoUrl("0"), VideoUrlKind::kDevice);
  EXPECT_EQ(ClassifyVideoUrl("http://host/stream.mjpg"), VideoUrlKind::kOtherUrl);
  EXPECT_EQ(ClassifyVideoUrl("flight.mp4"), VideoUrlKind::kFile);
  EXPECT_EQ(UdpVideoUrl(5600), "udp://@0.0.0.0:5600");
  EXPECT_EQ(VideoCaptureUrl("udp://@0.0.0.0:5600"),
            "udp://@0.0.0.0:5600?overrun_nonfatal=1&fifo_size=50000000");
  EXPECT_EQ(VideoCaptureUrl("udp://@0.0.0.0:5600?fifo_size=10"),
            "udp://@0.0.0.0:5600?fifo_size=10");
  EXPECT_EQ(VideoCaptureUrl("rtsp://h/x"), "rtsp://h/x");
}

TEST(VideoSource, OptionsAreChecked) {
  VideoSourceOptions o;
  EXPECT_NE(o.Check(), "");  // no url
  o.url = "x.avi";
  EXPECT_EQ(o.Check(), "");
  o.width = 320;
  EXPECT_NE(o.Check(), "");  // width without height
  o.height = 240;
  EXPECT_EQ(o.Check(), "");
  o.latency_s = 0.15;
  EXPECT_EQ(o.Check(), "");
  o.latency_s = -0.01;  // the frame cannot come before its exposure
  EXPECT_NE(o.Check().find("latency_s"), std::string::npos) << o.Check();
  o.latency_s = 150;  // milliseconds given as seconds
  EXPECT_NE(o.Check().find("not milliseconds"), std::string::npos) << o.Check();
  o.latency_s = std::nan("");
  EXPECT_NE(o.Check(), "");
  o.latency_s = 0.0;
  o.queue_size = 0;
  EXPECT_NE(o.Check(), "");
  StreamVideoSource bad(o, Clock);
  EXPECT_THROW(bad.Start(), std::invalid_argument);
}

}  // namespace
}  // namespace amloc::online
