// Input sequences for the SLAM front end, and TUM-format trajectories.
//
// Supported layouts (detected by OpenSequence):
//   euroc   an EuRoC/ASL folder: <dir>/mav0/cam0/{data.csv, data/, sensor.yaml}
//           (or the cam0 folder itself). data.csv is "#timestamp [ns],filename";
//           sensor.yaml gives `intrinsics: [fu, fv, cu, cv]`, `resolution: [w, h]`,
//           `distortion_model: radial-tangential`, `distortion_coefficients:
//           [k1, k2, p1, p2]` and `T_BS` (body_from_sensor, 4x4 row-major).
//   kitti   the KITTI odometry layout: <dir>/{image_0/, times.txt, calib.txt};
//           the camera is P0 of calib.txt (rectified, no distortion).
//   tum     a folder with a TUM-style image list `rgb.txt` (or `images.txt`):
//           "timestamp[s] relative/path.png" per line, '#' comments. The camera
//           comes from --camera or, if absent, <dir>/calib.txt
//           (`fx fy cx cy [k1 k2 p1 p2 [k3]]`, the ECD / TUM-RGBD style) or
//           <dir>/camera.yaml.
//   folder  a folder of images (.png, .jpg, .jpeg, .pgm, .bmp, .tif), sorted by
//           name, timestamps index / fps; needs a camera file.
//   video   a video file OpenCV's VideoCapture opens; timestamps from the
//           stream position (or index / fps); needs a camera file.
//
// Camera files (ReadCameraFile): a YAML file with either amloc's keys
//   model: PINHOLE | OPENCV | ...  (COLMAP names)  width: W  height: H
//   params: [...]                  (COLMAP parameter order)
// or the EuRoC sensor.yaml keys above (a leading "%YAML:1.0" line is accepted),
// or a text calib file "fx fy cx cy [k1 k2 p1 p2 [k3]]" (k3 must be 0: the
// OPENCV model has no k3), or a KITTI calib.txt ("P0: 12 numbers").
//
// Pixel convention: OpenCV and the datasets put the centre of the top-left
// pixel at (0, 0); amloc (COLMAP) puts it at (0.5, 0.5). The readers add 0.5
// to cx and cy so that the stored cameras follow amloc's convention, and the
// feature extractor adds 0.5 to OpenCV keypoint coordinates.
//
// Bad input throws InputError naming the file, line and field: a missing list
// or camera file, a camera file without intrinsics, timestamps not strictly
// increasing, an empty sequence. A listed image that is missing or unreadable
// is not an error at open time: FrameReader skips it, logs a warning and
// counts it (the run goes on).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "amloc/core/types.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"

namespace amloc::slam {

enum class SequenceFormat { kEuroc, kKitti, kTum, kFolder, kVideo };
std::string SequenceFormatName(SequenceFormat format);

struct SequenceOptions {
  // Camera file overriding the one the layout provides ("" = the layout's).
  std::string camera_file;
  // Frame rate used for timestamps of image folders and of videos whose
  // stream has no position information (Hz, > 0).
  double fps = 30.0;
  std::string Check() const;
};

struct FrameRef {
  int64_t index = 0;          // position in the sequence (0-based)
  timestamp_t timestamp_ns = 0;
  std::string path;           // image file; empty for video frames
};

struct Sequence {
  SequenceFormat format = SequenceFormat::kTum;
  std::string source;          // the input path
  Camera camera;               // amloc pixel convention
  std::string camera_source;   // file the camera came from
  // body_from_cam (EuRoC T_BS), if the layout gives it.
  std::optional<Rigid3d> body_from_cam;
  std::vector<FrameRef> frames;  // empty for video (streamed)
  std::string video_path;        // kVideo only
};

// Detects the layout of `input` and reads its frame list and camera.
Sequence OpenSequence(const std::string& input, const SequenceOptions& options);

// Reads a camera file (see above). `image_size` fills width/height when the
// file has none (text calib files); nullopt means "must be in the file".
Camera ReadCameraFile(const std::string& path,
                      std::optional<cv::Size> image_size = std::nullopt);

// A frame delivered to the front end.
struct SequenceFrame {
  int64_t index = 0;
  timestamp_t timestamp_ns = 0;
  std::string name;  // file name or "frame_<index>"
  cv::Mat gray;      // CV_8UC1
};

// Streams the frames of a Sequence as 8-bit grey images. Unreadable or
// missing images and frames whose size differs from the camera's are skipped
// with a warning (counted in num_skipped()); a video that ends before its
// announced length just ends.
class FrameReader {
 public:
  explicit FrameReader(const Sequence& sequence);
  ~FrameReader();
  FrameReader(const FrameReader&) = delete;
  FrameReader& operator=(const FrameReader&) = delete;

  // The next readable frame, or nullopt at the end.
  std::optional<SequenceFrame> Next();
  int64_t num_skipped() const { return num_skipped_; }
  const std::vector<std::string>& skipped_names() const { return skipped_names_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int64_t num_skipped_ = 0;
  std::vector<std::string> skipped_names_;
};

// --- TUM trajectories: "timestamp[s] tx ty tz qx qy qz qw" per line
// (world_from_cam), '#' comments.
struct TimedPose {
  timestamp_t timestamp_ns = 0;
  Rigid3d world_from_cam;
};

// Reads a TUM trajectory / ground-truth file. Throws InputError on a
// malformed line, a non-unit quaternion, or timestamps not strictly increasing.
// `metric_scale` (if given) receives whether the header carries the comment
// "# metric_scale: true" that amloc's writer puts there.
std::vector<TimedPose> ReadTumTrajectory(const std::string& path,
                                         bool* metric_scale = nullptr);
// Writes atomically; `header` lines are written as '#' comments.
void WriteTumTrajectory(const std::string& path, const std::vector<TimedPose>& poses,
                        const std::vector<std::string>& header = {});

// --- Trajectory files of any kind the CLI reads (amloc quality --trajectory).
//   kTum:     'timestamp[s] tx ty tz qx qy qz qw' (ReadTumTrajectory's rules);
//             id = 0-based pose index in the file.
//   kKitti:   KITTI odometry poses, 12 numbers per line: the row-major 3x4
//             world_from_cam [R | t]; id = 0-based line index (the frame
//             index); R must be a rotation to 1e-4 (KITTI prints 7 digits)
//             and is rounded to the nearest unit quaternion; no timestamps.
//   kPoseCsv: amloc pose CSV (header id,tx,ty,tz,qw,qx,qy,qz; map/pose_io.h);
//             no timestamps.
// Detected from the first line that is not empty and not a '#' comment: a
// line starting with "id," is a pose CSV, 12 fields KITTI, 8 fields TUM.
enum class TrajectoryFormat { kTum, kKitti, kPoseCsv };
std::string TrajectoryFormatName(TrajectoryFormat format);

struct TrajectoryRecord {
  int64_t id = 0;
  bool has_timestamp = false;
  timestamp_t timestamp_ns = 0;
  Rigid3d world_from_cam;
};

// Throws InputError on an empty or unrecognised file and on any bad record.
std::vector<TrajectoryRecord> ReadTrajectoryFile(const std::string& path,
                                                 TrajectoryFormat* format = nullptr,
                                                 bool* metric_scale = nullptr);

// Seconds (text) -> int64 ns, rounding to the nearest ns.
timestamp_t SecondsToNs(double seconds);
double NsToSeconds(timestamp_t ns);

}  // namespace amloc::slam
