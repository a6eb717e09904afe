// Helpers of the video link tests (Tello, MAVLink, the fly CLI): a test
// pattern, a raw H.264 stream of it, a free UDP port. Header-only: the test
// binaries that include it link amloc_online and OpenCV's videoio.
#pragma once

#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "amloc/online/udp_socket.h"
#include "common/test_util.h"

namespace amloc::testing {

// 320 x 240: left half bright (200), right half dark (50), a white bar moving
// down by 7 rows per frame.
inline cv::Mat StripeTestFrame(int i) {
  cv::Mat m(240, 320, CV_8UC3, cv::Scalar(50, 50, 50));
  m(cv::Rect(0, 0, 160, 240)).setTo(cv::Scalar(200, 200, 200));
  m(cv::Rect(0, (i * 7) % 200, 320, 10)).setTo(cv::Scalar(255, 255, 255));
  return m;
}

// A raw H.264 (Annex B) stream of `frames` stripe frames at 30 fps, written
// through OpenCV's FFmpeg writer to DIR/stream.h264; empty if this OpenCV
// cannot encode H.264.
inline std::vector<uint8_t> H264TestStream(const TempDir& dir, int frames) {
  const std::string path = dir.File("stream.h264");
  {
    cv::VideoWriter w(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('a', 'v', 'c', '1'), 30,
                      cv::Size(320, 240));
    if (!w.isOpened()) return {};
    for (int i = 0; i < frames; ++i) w.write(StripeTestFrame(i));
  }
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)),
                              std::istreambuf_iterator<char>());
}

// A UDP port on 127.0.0.1 that was free a moment ago (0 if none could be
// bound): the socket closes on return, so the code under test can bind it.
inline int FreeUdpPort() {
  online::UdpSocket s;
  std::string error;
  if (!s.Open("127.0.0.1", 0, &error)) return 0;
  return s.local_port();
}

}  // namespace amloc::testing
