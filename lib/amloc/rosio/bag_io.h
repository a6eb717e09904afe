// ROS 1 bags (rosbag format 2.0) without a ROS installation at run time:
// Debian's rosbag_storage library reads and writes the files, the message
// types come from the sensor_msgs / geometry_msgs / nav_msgs headers. ROS
// types stay inside this module (no ROS header is included here).
//
// Images: sensor_msgs/Image with encoding mono8, 8UC1, mono16 / 16UC1 (the
// high byte: v / 256), bgr8, rgb8, bgra8, rgba8, 8UC3 (taken as bgr8) and
// sensor_msgs/CompressedImage (any format OpenCV's imdecode reads: jpeg,
// png, ...) are converted to 8-bit grey with OpenCV's cvtColor
// (0.299 R + 0.587 G + 0.114 B). A frame's time is the message header stamp,
// or the bag's receive time when the stamp is zero.
//
// Errors (a missing or corrupt bag, a topic that is absent or has another
// type, an unsupported encoding, a data size that does not match
// step * height) throw InputError naming the bag, the message index and the
// field.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "amloc/core/types.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"

namespace amloc::rosio {

struct BagTopicInfo {
  std::string topic;
  std::string type;  // e.g. "sensor_msgs/Image"
  size_t messages = 0;
  double start_s = 0, end_s = 0;  // bag receive times of the first / last
};

struct BagInfo {
  std::string path;
  double start_s = 0, end_s = 0;
  size_t messages = 0;
  std::vector<BagTopicInfo> topics;  // by topic name
};

BagInfo ReadBagInfo(const std::string& path);

// Converts one raw image (sensor_msgs/Image fields) to 8-bit grey. Throws
// InputError(source, record, field) on an unsupported encoding or sizes that
// do not match.
cv::Mat RawImageToGray(const std::string& encoding, uint32_t width, uint32_t height,
                       uint32_t step, bool big_endian, const std::vector<uint8_t>& data,
                       const std::string& source, const std::string& record);

struct BagImage {
  int64_t index = 0;          // 0-based message index on the topic
  timestamp_t timestamp_ns = 0;
  std::string encoding;       // Image encoding, or "compressed:<format>"
  cv::Mat gray;               // CV_8UC1
};

// Reads the images of one topic in bag time order.
class BagImageReader {
 public:
  BagImageReader(const std::string& path, const std::string& topic);
  ~BagImageReader();
  BagImageReader(const BagImageReader&) = delete;
  BagImageReader& operator=(const BagImageReader&) = delete;

  size_t size() const;              // messages on the topic
  bool compressed() const;          // CompressedImage (else Image)
  std::optional<BagImage> Next();   // nullopt at the end

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The camera of a sensor_msgs/CameraInfo message on `topic` (the first one):
// K = [fx 0 cx; 0 fy cy], distortion "plumb_bob" / "rational_polynomial"
// with D = [k1 k2 p1 p2 (k3 = 0)] -> OPENCV, all-zero or empty D -> PINHOLE.
// cx and cy get +0.5 (ROS: the first pixel's centre is (0, 0); amloc: (0.5,
// 0.5)). nullopt when the topic is absent.
std::optional<Camera> ReadCameraInfo(const std::string& path, const std::string& topic);

// --- Writing.

struct PoseStampedRecord {
  timestamp_t timestamp_ns = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

// Writes a bag atomically: messages go to a temporary file, Close() renames it
// over `path` (the destructor without Close() removes it). Time stamps must
// be >= 1 ns (ROS time 0 is invalid in a bag).
class BagWriter {
 public:
  explicit BagWriter(const std::string& path);
  ~BagWriter();
  BagWriter(const BagWriter&) = delete;
  BagWriter& operator=(const BagWriter&) = delete;

  // sensor_msgs/Image: CV_8UC1 -> mono8, CV_8UC3 -> `colour_encoding`
  // (bgr8 takes the Mat as is; rgb8 swaps the channels into RGB order).
  void WriteImage(const std::string& topic, timestamp_t t, const std::string& frame_id,
                  const cv::Mat& image, const std::string& colour_encoding = "bgr8");
  // sensor_msgs/CompressedImage, format "png" or "jpeg".
  void WriteCompressedImage(const std::string& topic, timestamp_t t, const std::string& frame_id,
                            const cv::Mat& image, const std::string& format = "png");
  // sensor_msgs/CameraInfo of a PINHOLE or OPENCV camera (cx, cy - 0.5).
  void WriteCameraInfo(const std::string& topic, timestamp_t t, const std::string& frame_id,
                       const Camera& camera);
  // sensor_msgs/PointCloud2: fields x, y, z (float32, offsets 0, 4, 8) and
  // rgb (float32 holding 0x00RRGGBB, PCL's convention, offset 12),
  // point_step 16, height 1, little endian, dense.
  void WritePointCloud(const std::string& topic, timestamp_t t, const std::string& frame_id,
                       const std::vector<Eigen::Vector3d>& points,
                       const std::vector<std::array<uint8_t, 3>>& colours);
  // nav_msgs/Path (header stamp t, each pose with its own stamp).
  void WritePath(const std::string& topic, timestamp_t t, const std::string& frame_id,
                 const std::vector<PoseStampedRecord>& poses);
  // geometry_msgs/PoseArray.
  void WritePoseArray(const std::string& topic, timestamp_t t, const std::string& frame_id,
                      const std::vector<PoseStampedRecord>& poses);
  // geometry_msgs/PoseStamped.
  void WritePose(const std::string& topic, const std::string& frame_id,
                 const PoseStampedRecord& pose);

  void Close();
  const std::string& path() const { return path_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_, temp_path_;
  bool closed_ = false;
};

// Reading back what BagWriter writes (tests, round trips).
struct BagPointCloud {
  timestamp_t timestamp_ns = 0;
  std::string frame_id;
  std::vector<Eigen::Vector3f> points;
  std::vector<std::array<uint8_t, 3>> colours;  // empty without an rgb field
};
// The first PointCloud2 on `topic` (fields x, y, z float32, optional rgb).
BagPointCloud ReadPointCloud(const std::string& path, const std::string& topic);
// The poses of the first nav_msgs/Path or geometry_msgs/PoseArray on `topic`,
// or of every geometry_msgs/PoseStamped on it; `frame_id` receives the frame.
std::vector<PoseStampedRecord> ReadPoses(const std::string& path, const std::string& topic,
                                         std::string* frame_id = nullptr);

}  // namespace amloc::rosio
