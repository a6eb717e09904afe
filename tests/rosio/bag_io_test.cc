#include "amloc/rosio/bag_io.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <rosbag/bag.h>
#include <sensor_msgs/Image.h>

#include "amloc/core/error.h"
#include "amloc/slam/synthetic_video.h"
#include "common/test_util.h"

namespace amloc::rosio {
namespace {

using amloc::testing::TempDir;

TEST(RawImageToGray, ChannelOrderAndDepth) {
  // One pixel, blue only in BGR order: 0.114 * 255 = 29.07 -> 29. The same
  // bytes read as RGB are red only: 0.299 * 255 = 76.2 -> 76.
  const std::vector<uint8_t> px = {255, 0, 0};
  EXPECT_EQ(RawImageToGray("bgr8", 1, 1, 3, false, px, "t", "m").at<uint8_t>(0, 0), 29);
  EXPECT_EQ(RawImageToGray("rgb8", 1, 1, 3, false, px, "t", "m").at<uint8_t>(0, 0), 76);
  // mono16 0x1234 = 4660 (little endian bytes 34 12): 4660 / 256 = 18.2 -> 18;
  // the same bytes big endian are 0x3412 = 13330 -> 52.07 -> 52.
  const std::vector<uint8_t> m16 = {0x34, 0x12};
  EXPECT_EQ(RawImageToGray("mono16", 1, 1, 2, false, m16, "t", "m").at<uint8_t>(0, 0), 18);
  EXPECT_EQ(RawImageToGray("mono16", 1, 1, 2, true, m16, "t", "m").at<uint8_t>(0, 0), 52);
  // Row padding: step 4 for a 2-pixel mono8 row.
  const std::vector<uint8_t> padded = {1, 2, 99, 99, 3, 4, 99, 99};
  const cv::Mat g = RawImageToGray("mono8", 2, 2, 4, false, padded, "t", "m");
  EXPECT_EQ(g.at<uint8_t>(1, 0), 3);
  EXPECT_EQ(g.at<uint8_t>(1, 1), 4);
}

TEST(RawImageToGray, BadInput) {
  const std::vector<uint8_t> px = {1, 2, 3};
  EXPECT_THROW(RawImageToGray("yuv422", 1, 1, 2, false, px, "t", "m"), InputError);
  EXPECT_THROW(RawImageToGray("mono8", 2, 2, 2, false, px, "t", "m"), InputError);  // 3 < 4
  EXPECT_THROW(RawImageToGray("bgr8", 1, 1, 2, false, px, "t", "m"), InputError);   // step
}

// Frames written with the rosbag API itself (not BagWriter): bgr8 with a zero
// header stamp, so the reader takes the bag time.
TEST(BagImageReader, ReadsFramesWrittenWithTheRosbagApi) {
  TempDir tmp;
  const std::string path = tmp.File("raw.bag");
  {
    rosbag::Bag bag;
    bag.open(path, rosbag::bagmode::Write);
    for (int k = 0; k < 3; ++k) {
      sensor_msgs::Image msg;
      msg.encoding = "bgr8";
      msg.width = 2;
      msg.height = 1;
      msg.step = 6;
      // Pixel 0: grey (k, k, k); pixel 1: green only (0.587 * 200 = 117.4).
      msg.data = {uint8_t(k), uint8_t(k), uint8_t(k), 0, 200, 0};
      bag.write("/cam/image_raw", ros::Time(10 + k, 500), msg);
    }
    bag.close();
  }
  BagImageReader reader(path, "/cam/image_raw");
  EXPECT_EQ(reader.size(), 3u);
  EXPECT_FALSE(reader.compressed());
  for (int k = 0; k < 3; ++k) {
    auto f = reader.Next();
    ASSERT_TRUE(f.has_value());
    EXPECT_EQ(f->index, k);
    EXPECT_EQ(f->timestamp_ns, (10 + k) * 1000000000LL + 500);
    EXPECT_EQ(f->encoding, "bgr8");
    EXPECT_EQ(f->gray.at<uint8_t>(0, 0), k);
    EXPECT_EQ(f->gray.at<uint8_t>(0, 1), 117);
  }
  EXPECT_FALSE(reader.Next().has_value());
  const BagInfo info = ReadBagInfo(path);
  ASSERT_EQ(info.topics.size(), 1u);
  EXPECT_EQ(info.topics[0].type, "sensor_msgs/Image");
  EXPECT_EQ(info.topics[0].messages, 3u);
  EXPECT_DOUBLE_EQ(info.start_s, 10.0000005);
}

// A synthetic video written raw (mono8) and compressed (png) reads back
// pixel for pixel with its time stamps.
TEST(BagImageReader, SyntheticVideoRoundTrip) {
  TempDir tmp;
  slam::SyntheticVideoOptions vo;
  vo.num_frames = 6;
  vo.width = 160;
  vo.height = 120;
  vo.focal = 105;
  const slam::SyntheticVideo v = slam::MakeSyntheticVideo(vo);
  std::vector<cv::Mat> frames;
  {
    BagWriter w(tmp.File("v.bag"));
    for (size_t k = 0; k < v.cams_from_world.size(); ++k) {
      frames.push_back(slam::RenderSyntheticFrame(vo, v.camera, v.cams_from_world[k], k));
      const timestamp_t t = v.timestamps_ns[k] + 1000000000;
      w.WriteImage("/cam/image_raw", t, "cam", frames.back());
      w.WriteCompressedImage("/cam/image_raw/compressed", t, "cam", frames.back(), "png");
    }
    w.WriteCameraInfo("/cam/camera_info", 1000000000, "cam", v.camera);
    w.Close();
  }
  for (const std::string topic : {"/cam/image_raw", "/cam/image_raw/compressed"}) {
    BagImageReader r(tmp.File("v.bag"), topic);
    ASSERT_EQ(r.size(), frames.size());
    for (size_t k = 0; k < frames.size(); ++k) {
      auto f = r.Next();
      ASSERT_TRUE(f.has_value());
      EXPECT_EQ(f->timestamp_ns, v.timestamps_ns[k] + 1000000000);
      ASSERT_EQ(f->gray.size(), frames[k].size());
      EXPECT_EQ(cv::norm(f->gray, frames[k], cv::NORM_INF), 0.0) << topic << " frame " << k;
    }
  }
  const auto cam = ReadCameraInfo(tmp.File("v.bag"), "/cam/camera_info");
  ASSERT_TRUE(cam.has_value());
  EXPECT_EQ(cam->model, CameraModelId::kPinhole);
  EXPECT_EQ(cam->width, 160);
  EXPECT_DOUBLE_EQ(cam->FocalX(), v.camera.FocalX());
  EXPECT_DOUBLE_EQ(cam->PrincipalX(), v.camera.PrincipalX());  // -0.5 then +0.5
  EXPECT_DOUBLE_EQ(cam->PrincipalY(), v.camera.PrincipalY());
  EXPECT_FALSE(ReadCameraInfo(tmp.File("v.bag"), "/nope").has_value());
}

TEST(BagImageReader, EurocFramesRoundTrip) {
  AMLOC_REQUIRE_DATASET(dir, "euroc-v1-01-micro/mav0/cam0/data");
  TempDir tmp;
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  files.resize(std::min<size_t>(files.size(), 4));
  std::vector<cv::Mat> grey;
  {
    BagWriter w(tmp.File("e.bag"));
    for (size_t k = 0; k < files.size(); ++k) {
      grey.push_back(cv::imread(files[k], cv::IMREAD_GRAYSCALE));
      ASSERT_FALSE(grey.back().empty());
      w.WriteImage("/cam0/image_raw", 1000000000 + k * 50000000, "cam0", grey.back());
    }
    w.Close();
  }
  BagImageReader r(tmp.File("e.bag"), "/cam0/image_raw");
  for (size_t k = 0; k < grey.size(); ++k) {
    auto f = r.Next();
    ASSERT_TRUE(f.has_value());
    EXPECT_EQ(f->encoding, "mono8");
    EXPECT_EQ(f->gray.cols, 752);
    EXPECT_EQ(cv::norm(f->gray, grey[k], cv::NORM_INF), 0.0);
  }
}

TEST(BagImageReader, Errors) {
  TempDir tmp;
  EXPECT_THROW(BagImageReader(tmp.File("missing.bag"), "/x"), InputError);
  std::ofstream(tmp.File("junk.bag")) << "this is not a bag";
  EXPECT_THROW(BagImageReader(tmp.File("junk.bag"), "/x"), InputError);
  {
    BagWriter w(tmp.File("p.bag"));
    w.WritePoseArray("/poses", 5, "map", {PoseStampedRecord()});
    w.Close();
  }
  try {
    BagImageReader r(tmp.File("p.bag"), "/image");
    FAIL() << "no error for a missing topic";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/poses (geometry_msgs/PoseArray)"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(BagImageReader(tmp.File("p.bag"), "/poses"), InputError);  // wrong type
  // Time 0 is not a valid bag time; an unclosed writer leaves no file.
  {
    BagWriter w(tmp.File("z.bag"));
    EXPECT_THROW(w.WritePoseArray("/poses", 0, "map", {}), InputError);
  }
  EXPECT_FALSE(std::filesystem::exists(tmp.File("z.bag")));
  size_t left = 0;
  for (const auto& e : std::filesystem::directory_iterator(tmp.path())) {
    left += e.path().string().find(".tmp.") != std::string::npos;
  }
  EXPECT_EQ(left, 0u);
}

}  // namespace
}  // namespace amloc::rosio
