// A live camera from any stream OpenCV can open, for the real drone links:
// one thread decodes frames through cv::VideoCapture and keeps the newest
// ones in a bounded queue that the link's PollFrames() drains. The Tello link
// uses it for its H.264 stream on port 11111, the MAVLink link for the
// vehicle's separate video stream (docs/links.md).
//
// URLs (VideoSourceOptions::url):
//   udp://@0.0.0.0:PORT      raw H.264 (Annex B) datagrams, as the Tello and
//                            many companion computers send; FFmpeg backend.
//                            Without a '?' in the URL the source appends
//                            "?overrun_nonfatal=1&fifo_size=50000000" (FFmpeg's
//                            udp options: a large receive FIFO whose overrun
//                            drops data instead of failing the stream).
//   rtsp://HOST:PORT/PATH    RTSP (FFmpeg backend).
//   FILE.sdp                 an SDP file describing an RTP stream (PX4 SITL's
//                            gazebo camera sends RTP/H.264 to UDP 5600).
//   /dev/videoN, N           a V4L2 device (path or index; V4L2 backend).
//   any other path           a video file (FFmpeg backend): played at the
//                            file's frame rate (CAP_PROP_FPS, 30 if unknown) as
//                            if live; at its end the source stops, or starts
//                            over with loop_files.
//
// FFmpeg options: before its first open, a source sets the process-wide
// OPENCV_FFMPEG_CAPTURE_OPTIONS (which OpenCV 4.6 reads at every FFmpeg open)
// when it is unset, to
//   analyzeduration;500000|protocol_whitelist;file,crypto,data,udp,rtp,srtp,
//   rtsp,rtsps,tcp,tls,http,https|rtsp_transport;tcp
// analyzeduration 0.5 s: with FFmpeg's 5 s a live raw H.264 stream took about
// 5 s to open, more than the open timeout, so it never opened; the whitelist
// lets FFmpeg follow an SDP file to its rtp/udp streams (refused otherwise);
// RTSP over TCP is OpenCV's default, which it drops when the variable is set.
// Set the variable yourself to use other options (the source leaves it alone).
//
// Behaviour:
//   * Open failures (also an open that reports a 0x0 picture: FFmpeg's probe
//     joined a raw H.264 stream between key frames) and read failures of a
//     stream (read_timeout_s without a decoded frame: the sender gone or no
//     key frame yet) close the capture and reopen it after 1, 1.4, 1.8 or
//     2.2 x reopen_delay_s (varied so that attempts do not lock onto the
//     sender's key-frame period), forever, without busy looping;
//     Stop() interrupts the wait at once and otherwise returns within one
//     open or read timeout.
//   * Frames are converted to 8-bit grey (BGR -> grey with cv::cvtColor) and,
//     when width and height are set and differ from the decoded size, resized
//     to them (cv::INTER_AREA; a change of aspect ratio is warned about once:
//     the intrinsics then no longer match the optics).
//   * index counts decoded frames from 0 and keeps counting across reopens,
//     so it is strictly increasing; a gap means a frame was dropped from the
//     queue. arrival_time = the clock's time when the decoder returned the
//     frame; capture_time = arrival_time - latency_s. Raw H.264 and most of
//     these streams carry no clock we could relate to the link's (an RTP
//     timestamp's origin is unknown), so the decode time is the best
//     pose-free timestamp there is, and it lags the exposure by the camera,
//     encoder, network and decoder latency. latency_s (measured for the
//     vehicle, e.g. by filming a clock) takes that lag out: the flight loop
//     reads the dead-reckoned pose at capture_time, and a frame stamped L
//     late while the vehicle moves at v puts its pose v L too far along (at
//     0.5 m/s and 150 ms, 7.5 cm of a 0.4 m initialisation baseline).
//   * The queue keeps the newest queue_size frames; older ones are dropped and
//     counted (VideoSourceStats::dropped).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "amloc/online/drone_link.h"

namespace amloc::online {

// Upper bound of VideoSourceOptions::latency_s: a larger value is taken for
// a unit mistake (milliseconds given as seconds), not a latency.
constexpr double kMaxVideoLatencyS = 5.0;

struct VideoSourceOptions {
  // What to open (see above). Required.
  std::string url;
  // Output size; 0 x 0: as decoded. Both or neither.
  int width = 0, height = 0;
  // Newest frames kept between two Poll() calls.
  size_t queue_size = 30;
  // FFmpeg open / read timeouts (CAP_PROP_OPEN_TIMEOUT_MSEC, _READ_TIMEOUT_).
  double open_timeout_s = 2.0;
  //
  // The read timeout bounds how long a live stream may give nothing
  // decodable: a decoder that joins a stream between two key frames decodes
  // nothing until the next one, and a read that times out ends the capture
  // (FFmpeg does not recover from it: the source reopens). So it must exceed
  // the sender's key-frame interval (x264's default is 250 frames, 8 s at
  // 30 fps: configure the sender for a key frame every second or two, e.g.
  // gstreamer x264enc key-int-max=30). Stop() waits at most this long.
  double read_timeout_s = 5.0;
  // Wait between a failure and the next open attempt.
  double reopen_delay_s = 0.5;
  // Files: start over at the end instead of stopping.
  bool loop_files = false;
  // Files: pace to the file's frame rate (false: as fast as it decodes).
  bool pace_files = true;
  // Capture-to-decode latency (s, >= 0, < kMaxVideoLatencyS): subtracted
  // from the decode time to give capture_time (see above). 0: frames are
  // stamped on decode.
  double latency_s = 0.0;
  // Name in the log lines ("tello video", "mavlink video", ...).
  std::string name = "video";

  // Empty if valid, else what is wrong.
  std::string Check() const;
};

struct VideoSourceStats {
  uint64_t decoded = 0;        // frames decoded (and queued)
  uint64_t dropped = 0;        // queued frames dropped before a Poll() took them
  uint64_t opens = 0;          // successful opens
  uint64_t open_failures = 0;  // failed open attempts
  uint64_t read_failures = 0;  // opened streams that ended or timed out (then reopened)
  bool open = false;           // a capture is open now
  bool finished = false;       // a file ended (without loop_files)
  int decoded_width = 0, decoded_height = 0;  // last decoded size (before resizing)
};

// The kind of source a URL names (how it is opened).
enum class VideoUrlKind { kUdp, kRtsp, kSdp, kDevice, kFile, kOtherUrl };
VideoUrlKind ClassifyVideoUrl(const std::string& url);
// The URL handed to OpenCV: udp:// gets the FIFO options above when it has no
// query; everything else unchanged.
std::string VideoCaptureUrl(const std::string& url);
// "udp://@0.0.0.0:PORT" (raw H.264 datagrams to PORT on any interface).
std::string UdpVideoUrl(int port);

class StreamVideoSource {
 public:
  // clock: the link's clock (seconds), called from the decoding thread.
  StreamVideoSource(VideoSourceOptions options, std::function<double()> clock);
  ~StreamVideoSource();
  StreamVideoSource(const StreamVideoSource&) = delete;
  StreamVideoSource& operator=(const StreamVideoSource&) = delete;

  // Starts the decoding thread (throws std::invalid_argument when
  // options.Check() fails). Returns at once: opening happens in the thread.
  void Start();
  // Stops and joins the thread; idempotent. Queued frames stay pollable.
  void Stop();
  bool running() const;

  // The frames decoded since the last call, oldest first.
  std::vector<LinkFrame> Poll();
  VideoSourceStats stats() const;
  const VideoSourceOptions& options() const { return options_; }

 private:
  void Loop();
  // Sleeps up to seconds; false if Stop() was called meanwhile.
  bool SleepUnlessStopped(double seconds);

  VideoSourceOptions options_;
  std::function<double()> clock_;
  std::thread thread_;
  mutable std::mutex mutex_;  // everything below
  std::condition_variable stop_cv_;
  bool stop_ = false;
  bool running_ = false;
  std::deque<LinkFrame> queue_;
  uint64_t next_index_ = 0;
  VideoSourceStats stats_;
};

}  // namespace amloc::online
