#include "amloc/rosio/bag_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>

#include <geometry_msgs/PoseArray.h>
#include <geometry_msgs/PoseStamped.h>
#include <nav_msgs/Path.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <rosbag/bag.h>
#include <rosbag/exceptions.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <unistd.h>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"

namespace amloc::rosio {
namespace {

namespace fs = std::filesystem;

constexpr const char* kImageType = "sensor_msgs/Image";
constexpr const char* kCompressedType = "sensor_msgs/CompressedImage";

void OpenForRead(rosbag::Bag* bag, const std::string& path) {
  if (!fs::exists(path)) throw InputError(path, "", "", "no such file");
  try {
    bag->open(path, rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw InputError(path, "", "", std::string("not a readable ROS 1 bag: ") + e.what());
  }
}

ros::Time ToRosTime(timestamp_t ns) {
  ros::Time t;
  t.fromNSec(static_cast<uint64_t>(ns));
  return t;
}

timestamp_t FromRosTime(const ros::Time& t) { return static_cast<timestamp_t>(t.toNSec()); }

std::string TopicType(rosbag::Bag& bag, const std::string& path, const std::string& topic) {
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  std::string type;
  for (const rosbag::ConnectionInfo* c : view.getConnections()) {
    if (!type.empty() && c->datatype != type) {
      throw InputError(path, "topic " + topic, "type",
                       "several message types on the topic: " + type + ", " + c->datatype);
    }
    type = c->datatype;
  }
  return type;
}

std::string KnownTopics(rosbag::Bag& bag) {
  rosbag::View view(bag);
  std::map<std::string, std::string> topics;
  for (const rosbag::ConnectionInfo* c : view.getConnections()) topics[c->topic] = c->datatype;
  std::string s;
  for (const auto& [t, ty] : topics) s += (s.empty() ? "" : ", ") + t + " (" + ty + ")";
  return s.empty() ? "none" : s;
}

std_msgs::Header Header(timestamp_t t, const std::string& frame_id, uint32_t seq = 0) {
  std_msgs::Header h;
  h.seq = seq;
  h.stamp = ToRosTime(t);
  h.frame_id = frame_id;
  return h;
}

geometry_msgs::Pose PoseMsg(const PoseStampedRecord& p) {
  geometry_msgs::Pose m;
  m.position.x = p.position.x();
  m.position.y = p.position.y();
  m.position.z = p.position.z();
  const Eigen::Quaterniond q = p.orientation.normalized();
  m.orientation.x = q.x();
  m.orientation.y = q.y();
  m.orientation.z = q.z();
  m.orientation.w = q.w();
  return m;
}

PoseStampedRecord PoseRecord(const geometry_msgs::Pose& m, const ros::Time& t) {
  PoseStampedRecord p;
  p.timestamp_ns = FromRosTime(t);
  p.position = Eigen::Vector3d(m.position.x, m.position.y, m.position.z);
  p.orientation = Eigen::Quaterniond(m.orientation.w, m.orientation.x, m.orientation.y,
                                     m.orientation.z);
  return p;
}

void CheckStamp(timestamp_t t, const std::string& topic) {
  if (t < 1) {
    throw InputError(topic, "", "stamp", "ROS bag times must be >= 1 ns (got " +
                                             std::to_string(t) + ")");
  }
}

}  // namespace

BagInfo ReadBagInfo(const std::string& path) {
  rosbag::Bag bag;
  OpenForRead(&bag, path);
  BagInfo info;
  info.path = path;
  rosbag::View all(bag);
  info.messages = all.size();
  if (info.messages > 0) {
    info.start_s = all.getBeginTime().toSec();
    info.end_s = all.getEndTime().toSec();
  }
  std::map<std::string, BagTopicInfo> topics;
  for (const rosbag::ConnectionInfo* c : all.getConnections()) {
    auto& t = topics[c->topic];
    t.topic = c->topic;
    t.type = c->datatype;
  }
  for (auto& [name, t] : topics) {
    rosbag::View v(bag, rosbag::TopicQuery(name));
    t.messages = v.size();
    if (t.messages > 0) {
      t.start_s = v.getBeginTime().toSec();
      t.end_s = v.getEndTime().toSec();
    }
    info.topics.push_back(t);
  }
  return info;
}

cv::Mat RawImageToGray(const std::string& encoding, uint32_t width, uint32_t height,
                       uint32_t step, bool big_endian, const std::vector<uint8_t>& data,
                       const std::string& source, const std::string& record) {
  int channels = 0, depth_bytes = 1;
  if (encoding == "mono8" || encoding == "8UC1") {
    channels = 1;
  } else if (encoding == "mono16" || encoding == "16UC1") {
    channels = 1;
    depth_bytes = 2;
  } else if (encoding == "bgr8" || encoding == "rgb8" || encoding == "8UC3") {
    channels = 3;
  } else if (encoding == "bgra8" || encoding == "rgba8" || encoding == "8UC4") {
    channels = 4;
  } else {
    throw InputError(source, record, "encoding",
                     "unsupported image encoding '" + encoding +
                         "' (mono8, mono16, bgr8, rgb8, bgra8, rgba8, 8UC1, 8UC3, 16UC1)");
  }
  if (width == 0 || height == 0) throw InputError(source, record, "width", "empty image");
  const uint64_t row_bytes = static_cast<uint64_t>(width) * channels * depth_bytes;
  if (step < row_bytes) {
    throw InputError(source, record, "step",
                     "step " + std::to_string(step) + " < width x bytes per pixel " +
                         std::to_string(row_bytes));
  }
  if (data.size() < static_cast<uint64_t>(step) * height) {
    throw InputError(source, record, "data",
                     "has " + std::to_string(data.size()) + " bytes, step x height is " +
                         std::to_string(static_cast<uint64_t>(step) * height));
  }
  const int type = depth_bytes == 2 ? CV_16UC1 : CV_8UC(channels);
  const cv::Mat view(static_cast<int>(height), static_cast<int>(width), type,
                     const_cast<uint8_t*>(data.data()), step);
  cv::Mat gray;
  if (depth_bytes == 2) {
    cv::Mat v16 = view.clone();
    const bool host_big = false;  // x86-64, aarch64 Linux: little endian
    if (big_endian != host_big) {
      for (int r = 0; r < v16.rows; ++r) {
        auto* p = v16.ptr<uint16_t>(r);
        for (int c = 0; c < v16.cols; ++c) p[c] = static_cast<uint16_t>((p[c] >> 8) | (p[c] << 8));
      }
    }
    v16.convertTo(gray, CV_8U, 1.0 / 256.0);
  } else if (channels == 1) {
    gray = view.clone();
  } else if (channels == 3) {
    cv::cvtColor(view, gray, encoding == "rgb8" ? cv::COLOR_RGB2GRAY : cv::COLOR_BGR2GRAY);
  } else {
    cv::cvtColor(view, gray, encoding == "rgba8" ? cv::COLOR_RGBA2GRAY : cv::COLOR_BGRA2GRAY);
  }
  return gray;
}

struct BagImageReader::Impl {
  std::string path, topic;
  rosbag::Bag bag;
  std::unique_ptr<rosbag::View> view;
  rosbag::View::iterator it;
  bool compressed = false;
  size_t size = 0;
  int64_t index = 0;
};

BagImageReader::BagImageReader(const std::string& path, const std::string& topic)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->topic = topic;
  OpenForRead(&impl_->bag, path);
  const std::string type = TopicType(impl_->bag, path, topic);
  if (type.empty()) {
    throw InputError(path, "", "topic",
                     "no topic '" + topic + "' in the bag; topics: " + KnownTopics(impl_->bag));
  }
  if (type != kImageType && type != kCompressedType) {
    throw InputError(path, "topic " + topic, "type",
                     "is " + type + ", expected sensor_msgs/Image or sensor_msgs/CompressedImage");
  }
  impl_->compressed = type == kCompressedType;
  impl_->view = std::make_unique<rosbag::View>(impl_->bag, rosbag::TopicQuery(topic));
  impl_->size = impl_->view->size();
  impl_->it = impl_->view->begin();
}

BagImageReader::~BagImageReader() = default;
size_t BagImageReader::size() const { return impl_->size; }
bool BagImageReader::compressed() const { return impl_->compressed; }

std::optional<BagImage> BagImageReader::Next() {
  Impl& s = *impl_;
  if (s.it == s.view->end()) return std::nullopt;
  const rosbag::MessageInstance& m = *s.it;
  BagImage out;
  out.index = s.index;
  const std::string record = "topic " + s.topic + " message " + std::to_string(s.index);
  try {
    if (s.compressed) {
      auto msg = m.instantiate<sensor_msgs::CompressedImage>();
      if (!msg) throw InputError(s.path, record, "type", "not a sensor_msgs/CompressedImage");
      const cv::Mat raw = cv::imdecode(msg->data, cv::IMREAD_UNCHANGED);
      if (raw.empty()) {
        throw InputError(s.path, record, "data",
                         "cannot decode the '" + msg->format + "' image");
      }
      if (raw.depth() == CV_16U) {
        cv::Mat g16 = raw;
        if (raw.channels() != 1) cv::cvtColor(raw, g16, cv::COLOR_BGR2GRAY);
        g16.convertTo(out.gray, CV_8U, 1.0 / 256.0);
      } else if (raw.channels() == 1) {
        out.gray = raw;
      } else if (raw.channels() == 3) {
        cv::cvtColor(raw, out.gray, cv::COLOR_BGR2GRAY);
      } else {
        cv::cvtColor(raw, out.gray, cv::COLOR_BGRA2GRAY);
      }
      out.encoding = "compressed:" + msg->format;
      out.timestamp_ns = FromRosTime(msg->header.stamp.isZero() ? m.getTime() : msg->header.stamp);
    } else {
      auto msg = m.instantiate<sensor_msgs::Image>();
      if (!msg) throw InputError(s.path, record, "type", "not a sensor_msgs/Image");
      out.gray = RawImageToGray(msg->encoding, msg->width, msg->height, msg->step,
                                msg->is_bigendian != 0, msg->data, s.path, record);
      out.encoding = msg->encoding;
      out.timestamp_ns = FromRosTime(msg->header.stamp.isZero() ? m.getTime() : msg->header.stamp);
    }
  } catch (const rosbag::BagException& e) {
    throw InputError(s.path, record, "", std::string("corrupt message: ") + e.what());
  } catch (const ros::Exception& e) {
    throw InputError(s.path, record, "", std::string("cannot deserialise: ") + e.what());
  }
  ++s.it;
  ++s.index;
  return out;
}

std::optional<Camera> ReadCameraInfo(const std::string& path, const std::string& topic) {
  rosbag::Bag bag;
  OpenForRead(&bag, path);
  const std::string type = TopicType(bag, path, topic);
  if (type.empty()) return std::nullopt;
  if (type != "sensor_msgs/CameraInfo") {
    throw InputError(path, "topic " + topic, "type", "is " + type + ", expected sensor_msgs/CameraInfo");
  }
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  for (const rosbag::MessageInstance& m : view) {
    auto msg = m.instantiate<sensor_msgs::CameraInfo>();
    if (!msg) continue;
    const std::string record = "topic " + topic + " message 0";
    const double fx = msg->K[0], fy = msg->K[4], cx = msg->K[2] + 0.5, cy = msg->K[5] + 0.5;
    if (!(fx > 0) || !(fy > 0) || msg->width == 0 || msg->height == 0) {
      throw InputError(path, record, "K", "needs fx, fy > 0 and a non-zero image size");
    }
    std::vector<double> d(msg->D.begin(), msg->D.end());
    const bool zero = std::all_of(d.begin(), d.end(), [](double v) { return v == 0.0; });
    Camera cam = Camera::Pinhole(1, static_cast<int>(msg->width), static_cast<int>(msg->height),
                                 fx, fy, cx, cy);
    if (!zero) {
      if (msg->distortion_model != "plumb_bob" && msg->distortion_model != "rational_polynomial") {
        throw InputError(path, record, "distortion_model",
                         "unsupported '" + msg->distortion_model + "' (plumb_bob)");
      }
      if (d.size() < 4 || std::any_of(d.begin() + std::min<size_t>(4, d.size()), d.end(),
                                       [](double v) { return v != 0.0; })) {
        throw InputError(path, record, "D",
                         "only k1, k2, p1, p2 are supported (k3 and higher must be 0)");
      }
      cam.model = CameraModelId::kOpenCV;
      cam.params = {fx, fy, cx, cy, d[0], d[1], d[2], d[3]};
    }
    return cam;
  }
  return std::nullopt;
}

// --- Writing -------------------------------------------------------------------

struct BagWriter::Impl {
  rosbag::Bag bag;
  std::map<std::string, uint32_t> seq;
};

BagWriter::BagWriter(const std::string& path) : impl_(std::make_unique<Impl>()), path_(path) {
  temp_path_ = path + ".tmp." + std::to_string(::getpid()) + ".bag";
  try {
    impl_->bag.open(temp_path_, rosbag::bagmode::Write);
  } catch (const rosbag::BagException& e) {
    throw InputError(path, "", "", std::string("cannot write a bag: ") + e.what());
  }
}

BagWriter::~BagWriter() {
  if (!closed_) {
    try {
      impl_->bag.close();
    } catch (...) {
    }
    std::error_code ec;
    fs::remove(temp_path_, ec);
  }
}

void BagWriter::WriteImage(const std::string& topic, timestamp_t t, const std::string& frame_id,
                           const cv::Mat& image, const std::string& colour_encoding) {
  CheckStamp(t, topic);
  sensor_msgs::Image msg;
  msg.header = Header(t, frame_id, impl_->seq[topic]++);
  msg.width = static_cast<uint32_t>(image.cols);
  msg.height = static_cast<uint32_t>(image.rows);
  msg.is_bigendian = 0;
  cv::Mat img = image;
  if (image.type() == CV_8UC1) {
    msg.encoding = "mono8";
  } else if (image.type() == CV_8UC3) {
    if (colour_encoding == "rgb8") {
      cv::cvtColor(image, img, cv::COLOR_BGR2RGB);
    } else if (colour_encoding != "bgr8") {
      throw InternalError("WriteImage: colour encoding must be bgr8 or rgb8");
    }
    msg.encoding = colour_encoding;
  } else {
    throw InternalError("WriteImage: image must be CV_8UC1 or CV_8UC3");
  }
  if (!img.isContinuous()) img = img.clone();
  msg.step = static_cast<uint32_t>(img.cols * img.elemSize());
  msg.data.assign(img.data, img.data + img.total() * img.elemSize());
  impl_->bag.write(topic, ToRosTime(t), msg);
}

void BagWriter::WriteCompressedImage(const std::string& topic, timestamp_t t,
                                     const std::string& frame_id, const cv::Mat& image,
                                     const std::string& format) {
  CheckStamp(t, topic);
  sensor_msgs::CompressedImage msg;
  msg.header = Header(t, frame_id, impl_->seq[topic]++);
  msg.format = format;
  std::vector<uchar> buf;
  const std::string ext = format == "jpeg" ? ".jpg" : "." + format;
  if (!cv::imencode(ext, image, buf)) throw InputError(topic, "", "format", "cannot encode " + format);
  msg.data.assign(buf.begin(), buf.end());
  impl_->bag.write(topic, ToRosTime(t), msg);
}

void BagWriter::WriteCameraInfo(const std::string& topic, timestamp_t t,
                                const std::string& frame_id, const Camera& camera) {
  CheckStamp(t, topic);
  sensor_msgs::CameraInfo msg;
  msg.header = Header(t, frame_id, impl_->seq[topic]++);
  msg.width = static_cast<uint32_t>(camera.width);
  msg.height = static_cast<uint32_t>(camera.height);
  const double fx = camera.FocalX(), fy = camera.FocalY();
  const double cx = camera.PrincipalX() - 0.5, cy = camera.PrincipalY() - 0.5;
  msg.K = {fx, 0, cx, 0, fy, cy, 0, 0, 1};
  msg.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  msg.P = {fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0};
  msg.distortion_model = "plumb_bob";
  if (camera.model == CameraModelId::kOpenCV) {
    msg.D = {camera.params[4], camera.params[5], camera.params[6], camera.params[7], 0.0};
  } else if (camera.model == CameraModelId::kPinhole ||
             camera.model == CameraModelId::kSimplePinhole) {
    msg.D = {0, 0, 0, 0, 0};
  } else {
    throw InputError(topic, "", "camera", "only PINHOLE and OPENCV cameras map to CameraInfo");
  }
  impl_->bag.write(topic, ToRosTime(t), msg);
}

void BagWriter::WritePointCloud(const std::string& topic, timestamp_t t,
                                const std::string& frame_id,
                                const std::vector<Eigen::Vector3d>& points,
                                const std::vector<std::array<uint8_t, 3>>& colours) {
  CheckStamp(t, topic);
  THROW_CHECK_MSG(colours.empty() || colours.size() == points.size(),
                  "colours " << colours.size() << " vs points " << points.size());
  sensor_msgs::PointCloud2 msg;
  msg.header = Header(t, frame_id, impl_->seq[topic]++);
  msg.height = 1;
  msg.width = static_cast<uint32_t>(points.size());
  const char* names[4] = {"x", "y", "z", "rgb"};
  for (uint32_t i = 0; i < 4; ++i) {
    sensor_msgs::PointField f;
    f.name = names[i];
    f.offset = 4 * i;
    f.datatype = sensor_msgs::PointField::FLOAT32;
    f.count = 1;
    msg.fields.push_back(f);
  }
  msg.is_bigendian = false;
  msg.point_step = 16;
  msg.row_step = msg.point_step * msg.width;
  msg.is_dense = true;
  msg.data.resize(static_cast<size_t>(msg.row_step));
  for (size_t i = 0; i < points.size(); ++i) {
    float xyz[3] = {static_cast<float>(points[i].x()), static_cast<float>(points[i].y()),
                    static_cast<float>(points[i].z())};
    uint32_t rgb = 0;
    if (!colours.empty()) {
      rgb = (uint32_t(colours[i][0]) << 16) | (uint32_t(colours[i][1]) << 8) | colours[i][2];
    }
    std::memcpy(&msg.data[16 * i], xyz, 12);
    std::memcpy(&msg.data[16 * i + 12], &rgb, 4);
  }
  impl_->bag.write(topic, ToRosTime(t), msg);
}

void BagWriter::WritePath(const std::string& topic, timestamp_t t, const std::string& frame_id,
                          const std::vector<PoseStampedRecord>& poses) {
  CheckStamp(t, topic);
  nav_msgs::Path msg;
  msg.header = Header(t, frame_id, impl_->seq[topic]++);
  uint32_t seq = 0;
  for (const auto& p : poses) {
    geometry_msgs::PoseStamped ps;
    ps.header = Header(p.timestamp_ns, frame_id, seq++);
    ps.pose = PoseMsg(p);
    msg.poses.push_back(ps);
  }
  impl_->bag.write(topic, ToRosTime(t), msg);
}

void BagWriter::WritePoseArray(const std::string& topic, timestamp_t t,
                               const std::string& frame_id,
                               const std::vector<PoseStampedRecord>& poses) {
  CheckStamp(t, topic);
  geometry_msgs::PoseArray msg;
  msg.header = Header(t, frame_id, impl_->seq[topic]++);
  for (const auto& p : poses) msg.poses.push_back(PoseMsg(p));
  impl_->bag.write(topic, ToRosTime(t), msg);
}

void BagWriter::WritePose(const std::string& topic, const std::string& frame_id,
                          const PoseStampedRecord& pose) {
  CheckStamp(pose.timestamp_ns, topic);
  geometry_msgs::PoseStamped msg;
  msg.header = Header(pose.timestamp_ns, frame_id, impl_->seq[topic]++);
  msg.pose = PoseMsg(pose);
  impl_->bag.write(topic, ToRosTime(pose.timestamp_ns), msg);
}

void BagWriter::Close() {
  if (closed_) return;
  try {
    impl_->bag.close();
  } catch (const rosbag::BagException& e) {
    throw InputError(path_, "", "", std::string("cannot finish the bag: ") + e.what());
  }
  std::error_code ec;
  fs::rename(temp_path_, path_, ec);
  if (ec) {
    fs::remove(temp_path_, ec);
    throw InputError(path_, "", "", "cannot rename the finished bag into place");
  }
  closed_ = true;
}

// --- Reading back ------------------------------------------------------------------

BagPointCloud ReadPointCloud(const std::string& path, const std::string& topic) {
  rosbag::Bag bag;
  OpenForRead(&bag, path);
  const std::string type = TopicType(bag, path, topic);
  if (type != "sensor_msgs/PointCloud2") {
    throw InputError(path, "topic " + topic, "type",
                     type.empty() ? "no such topic" : "is " + type + ", expected PointCloud2");
  }
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  for (const rosbag::MessageInstance& m : view) {
    auto msg = m.instantiate<sensor_msgs::PointCloud2>();
    if (!msg) continue;
    const std::string record = "topic " + topic + " message 0";
    int off[4] = {-1, -1, -1, -1};
    const char* names[4] = {"x", "y", "z", "rgb"};
    for (const auto& f : msg->fields) {
      for (int k = 0; k < 4; ++k) {
        if (f.name == names[k]) {
          if (f.datatype != sensor_msgs::PointField::FLOAT32) {
            throw InputError(path, record, f.name, "expected FLOAT32");
          }
          off[k] = static_cast<int>(f.offset);
        }
      }
    }
    if (off[0] < 0 || off[1] < 0 || off[2] < 0) {
      throw InputError(path, record, "fields", "needs x, y, z");
    }
    if (msg->is_bigendian) throw InputError(path, record, "is_bigendian", "big endian unsupported");
    const size_t n = static_cast<size_t>(msg->width) * msg->height;
    if (msg->data.size() < n * msg->point_step || msg->point_step < 12) {
      throw InputError(path, record, "data", "shorter than width x height x point_step");
    }
    BagPointCloud out;
    out.timestamp_ns = FromRosTime(msg->header.stamp);
    out.frame_id = msg->header.frame_id;
    for (size_t i = 0; i < n; ++i) {
      const uint8_t* p = &msg->data[i * msg->point_step];
      float v[3];
      for (int k = 0; k < 3; ++k) std::memcpy(&v[k], p + off[k], 4);
      out.points.emplace_back(v[0], v[1], v[2]);
      if (off[3] >= 0) {
        uint32_t rgb;
        std::memcpy(&rgb, p + off[3], 4);
        out.colours.push_back({static_cast<uint8_t>(rgb >> 16), static_cast<uint8_t>(rgb >> 8),
                               static_cast<uint8_t>(rgb)});
      }
    }
    return out;
  }
  throw InputError(path, "topic " + topic, "", "no PointCloud2 message");
}

std::vector<PoseStampedRecord> ReadPoses(const std::string& path, const std::string& topic,
                                         std::string* frame_id) {
  rosbag::Bag bag;
  OpenForRead(&bag, path);
  const std::string type = TopicType(bag, path, topic);
  if (type.empty()) throw InputError(path, "", "topic", "no topic '" + topic + "'");
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  std::vector<PoseStampedRecord> out;
  for (const rosbag::MessageInstance& m : view) {
    if (type == "nav_msgs/Path") {
      auto msg = m.instantiate<nav_msgs::Path>();
      if (frame_id) *frame_id = msg->header.frame_id;
      for (const auto& p : msg->poses) out.push_back(PoseRecord(p.pose, p.header.stamp));
      return out;
    }
    if (type == "geometry_msgs/PoseArray") {
      auto msg = m.instantiate<geometry_msgs::PoseArray>();
      if (frame_id) *frame_id = msg->header.frame_id;
      for (const auto& p : msg->poses) out.push_back(PoseRecord(p, msg->header.stamp));
      return out;
    }
    if (type == "geometry_msgs/PoseStamped") {
      auto msg = m.instantiate<geometry_msgs::PoseStamped>();
      if (frame_id) *frame_id = msg->header.frame_id;
      out.push_back(PoseRecord(msg->pose, msg->header.stamp));
      continue;
    }
    throw InputError(path, "topic " + topic, "type",
                     "is " + type + ", expected Path, PoseArray or PoseStamped");
  }
  return out;
}

}  // namespace amloc::rosio
