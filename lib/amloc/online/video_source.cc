#include "amloc/online/video_source.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <stdexcept>

#include "amloc/core/logging.h"

namespace amloc::online {
namespace {

bool StartsWith(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool AllDigits(const std::string& s) {
  return !s.empty() &&
         std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}

std::string Fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

int Millis(double seconds) {
  return static_cast<int>(std::lround(std::max(0.0, seconds) * 1000.0));
}

// FFmpeg options for every capture of the process (OpenCV 4.6 reads them from
// OPENCV_FFMPEG_CAPTURE_OPTIONS at each open: key;value pairs separated by
// '|'). analyzeduration 0.5 s: FFmpeg's default (5 s of stream) makes a live
// raw H.264 stream take about 5 s to open, longer than the open timeout, so a
// stream arriving in real time never opened (measured here, 320x240 at
// 30 fps: 4.7 s, and 0.7 s with 0.5 s). protocol_whitelist: FFmpeg refuses to
// follow an SDP file to its rtp/udp streams without it; the list keeps the
// usual network protocols allowed. rtsp_transport tcp: OpenCV's own default,
// which it applies only when the variable is unset.
constexpr const char* kCaptureOptions =
    "analyzeduration;500000|"
    "protocol_whitelist;file,crypto,data,udp,rtp,srtp,rtsp,rtsps,tcp,tls,http,https|"
    "rtsp_transport;tcp";
std::mutex g_env_mutex;

}  // namespace

std::string VideoSourceOptions::Check() const {
  if (url.empty()) return "video url is empty";
  if ((width > 0) != (height > 0) || width < 0 || height < 0)
    return "video size " + std::to_string(width) + "x" + std::to_string(height) +
           ": give both width and height (> 0) or neither";
  if (queue_size == 0) return "video queue_size must be >= 1";
  if (!(open_timeout_s > 0) || !(read_timeout_s > 0)) return "video open/read timeouts must be > 0";
  if (!(reopen_delay_s >= 0.0)) return "video reopen_delay_s must be >= 0";
  if (!(latency_s >= 0.0 && latency_s < kMaxVideoLatencyS))
    return "video latency_s " + Fmt(latency_s) + " must be >= 0 and < " + Fmt(kMaxVideoLatencyS) +
           " s (seconds, not milliseconds)";
  return "";
}

VideoUrlKind ClassifyVideoUrl(const std::string& url) {
  const std::string l = Lower(url);
  if (StartsWith(l, "udp://")) return VideoUrlKind::kUdp;
  if (StartsWith(l, "rtsp://") || StartsWith(l, "rtsps://")) return VideoUrlKind::kRtsp;
  if (l.size() > 4 && l.compare(l.size() - 4, 4, ".sdp") == 0) return VideoUrlKind::kSdp;
  if (StartsWith(l, "/dev/video") || AllDigits(l)) return VideoUrlKind::kDevice;
  if (l.find("://") != std::string::npos) return VideoUrlKind::kOtherUrl;
  return VideoUrlKind::kFile;
}

std::string VideoCaptureUrl(const std::string& url) {
  if (ClassifyVideoUrl(url) == VideoUrlKind::kUdp && url.find('?') == std::string::npos)
    return url + "?overrun_nonfatal=1&fifo_size=50000000";
  return url;
}

std::string UdpVideoUrl(int port) { return "udp://@0.0.0.0:" + std::to_string(port); }

StreamVideoSource::StreamVideoSource(VideoSourceOptions options, std::function<double()> clock)
    : options_(std::move(options)), clock_(std::move(clock)) {}

StreamVideoSource::~StreamVideoSource() { Stop(); }

void StreamVideoSource::Start() {
  const std::string problem = options_.Check();
  if (!problem.empty()) throw std::invalid_argument(options_.name + ": " + problem);
  Stop();
  if (ClassifyVideoUrl(options_.url) != VideoUrlKind::kDevice) {
    std::lock_guard<std::mutex> lock(g_env_mutex);
    if (std::getenv("OPENCV_FFMPEG_CAPTURE_OPTIONS") == nullptr) {
      setenv("OPENCV_FFMPEG_CAPTURE_OPTIONS", kCaptureOptions, 0);
      LOG(INFO) << options_.name << ": set OPENCV_FFMPEG_CAPTURE_OPTIONS=" << kCaptureOptions;
    }
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = false;
    running_ = true;
    stats_.finished = false;
  }
  thread_ = std::thread([this] { Loop(); });
}

void StreamVideoSource::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  stop_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  running_ = false;
  stats_.open = false;
}

bool StreamVideoSource::running() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return running_;
}

std::vector<LinkFrame> StreamVideoSource::Poll() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<LinkFrame> out(std::make_move_iterator(queue_.begin()),
                             std::make_move_iterator(queue_.end()));
  queue_.clear();
  return out;
}

VideoSourceStats StreamVideoSource::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

bool StreamVideoSource::SleepUnlessStopped(double seconds) {
  std::unique_lock<std::mutex> lock(mutex_);
  stop_cv_.wait_for(lock, std::chrono::duration<double>(std::max(0.0, seconds)),
                    [&] { return stop_; });
  return !stop_;
}

void StreamVideoSource::Loop() {
  const VideoUrlKind kind = ClassifyVideoUrl(options_.url);
  const std::string url = VideoCaptureUrl(options_.url);
  const bool is_file = kind == VideoUrlKind::kFile;
  bool aspect_warned = false;
  uint64_t failures_in_a_row = 0;
  auto stopped = [&] {
    std::lock_guard<std::mutex> lock(mutex_);
    return stop_;
  };
  // The wait before a reopen cycles through 1, 1.4, 1.8, 2.2 x reopen_delay_s:
  // with a constant wait, an attempt (open + wait) as long as the sender's
  // key-frame interval joined the stream at the same point each time and
  // never saw a key frame (measured: 2 s attempts, key frames every 2 s).
  uint64_t attempt = 0;
  auto reopen_delay = [&] {
    return options_.reopen_delay_s * (1.0 + 0.4 * static_cast<double>(attempt % 4));
  };
  while (!stopped()) {
    ++attempt;
    cv::VideoCapture capture;
    bool opened = false;
    if (kind == VideoUrlKind::kDevice) {
      opened = AllDigits(url) ? capture.open(std::stoi(url), cv::CAP_V4L2)
                              : capture.open(url, cv::CAP_V4L2);
    } else {
      const std::vector<int> params = {
          cv::CAP_PROP_OPEN_TIMEOUT_MSEC, Millis(options_.open_timeout_s),
          cv::CAP_PROP_READ_TIMEOUT_MSEC, Millis(options_.read_timeout_s)};
      opened = capture.open(url, cv::CAP_FFMPEG, params);
    }
    // FFmpeg "opens" a raw H.264 stream joined after its SPS with no picture
    // size (0x0), and every read then fails at once (measured: joining a
    // stream 0.3 s after its key frame with key frames 2 s apart). Treat
    // that as a failed open: the next attempt joins at another point.
    if (opened && kind != VideoUrlKind::kDevice &&
        (capture.get(cv::CAP_PROP_FRAME_WIDTH) <= 0 ||
         capture.get(cv::CAP_PROP_FRAME_HEIGHT) <= 0)) {
      capture.release();
      opened = false;
    }
    if (!opened) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.open_failures;
      }
      // Say it the first time and then every 20th attempt, not every 0.5 s.
      if (failures_in_a_row++ % 20 == 0)
        LOG(INFO) << options_.name << ": cannot open " << url << " yet; retrying every "
                  << options_.reopen_delay_s << "-" << 2.2 * options_.reopen_delay_s << " s";
      if (!SleepUnlessStopped(reopen_delay())) break;
      continue;
    }
    failures_in_a_row = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++stats_.opens;
      stats_.open = true;
    }
    LOG(INFO) << options_.name << ": opened " << url;
    double fps = is_file ? capture.get(cv::CAP_PROP_FPS) : 0.0;
    if (!(fps > 0 && fps < 1000)) fps = 30.0;
    const auto play_start = std::chrono::steady_clock::now();
    uint64_t played = 0;
    bool file_ended = false;
    cv::Mat frame, gray, sized;
    while (!stopped()) {
      // A failed read ends this capture: FFmpeg does not recover from a read
      // interrupted by the timeout (measured: an RTP stream joined between two
      // key frames never decoded again on the same capture), so reopen.
      if (!capture.read(frame) || frame.empty()) {
        file_ended = is_file;
        break;
      }
      if (frame.channels() == 3) {
        cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
      } else if (frame.channels() == 4) {
        cv::cvtColor(frame, gray, cv::COLOR_BGRA2GRAY);
      } else {
        gray = frame;
      }
      if (gray.depth() != CV_8U) gray.convertTo(gray, CV_8U);
      const int w = gray.cols, h = gray.rows;
      const bool resize = options_.width > 0 && (w != options_.width || h != options_.height);
      if (resize) {
        if (!aspect_warned &&
            std::abs(double(w) * options_.height - double(h) * options_.width) > 0.01 * w * h) {
          LOG(WARNING) << options_.name << ": stream is " << w << "x" << h << ", resized to "
                       << options_.width << "x" << options_.height
                       << " (another aspect ratio: the camera intrinsics do not fit it)";
          aspect_warned = true;
        }
        cv::resize(gray, sized, cv::Size(options_.width, options_.height), 0, 0, cv::INTER_AREA);
      } else {
        sized = gray.clone();
      }
      if (is_file && options_.pace_files) {
        // Play the file as a live camera: frame n at n / fps after the start.
        const auto due = play_start + std::chrono::duration<double>(double(played) / fps);
        const double wait =
            std::chrono::duration<double>(due - std::chrono::steady_clock::now()).count();
        if (wait > 0 && !SleepUnlessStopped(wait)) break;
      }
      ++played;
      const double now = clock_();
      std::lock_guard<std::mutex> lock(mutex_);
      LinkFrame f;
      f.index = next_index_++;
      f.capture_time = now - options_.latency_s;
      f.arrival_time = now;
      f.gray = sized;
      sized = cv::Mat();  // the queued frame owns its pixels
      queue_.push_back(std::move(f));
      ++stats_.decoded;
      stats_.decoded_width = w;
      stats_.decoded_height = h;
      while (queue_.size() > options_.queue_size) {
        queue_.pop_front();
        ++stats_.dropped;
      }
    }
    capture.release();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.open = false;
      if (!stop_) ++stats_.read_failures;
    }
    if (stopped()) break;
    if (file_ended && !options_.loop_files) {
      LOG(INFO) << options_.name << ": end of " << url;
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.finished = true;
      break;
    }
    LOG(INFO) << options_.name << ": " << (file_ended ? "end of " : "stream lost on ") << url
              << "; reopening in " << options_.reopen_delay_s << " s";
    if (!file_ended && !SleepUnlessStopped(reopen_delay())) break;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  running_ = false;
}

}  // namespace amloc::online
