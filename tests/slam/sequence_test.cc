#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "amloc/core/error.h"
#include "amloc/slam/sequence.h"
#include "common/test_util.h"

namespace amloc::slam {
namespace {

namespace fs = std::filesystem;

void WriteText(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}

void WriteImage(const std::string& path, int w = 64, int h = 48, int value = 100) {
  fs::create_directories(fs::path(path).parent_path());
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(h, w, CV_8UC1, cv::Scalar(value))));
}

const char* kSensorYaml =
    "%YAML:1.0\n"
    "sensor_type: camera\n"
    "T_BS:\n  cols: 4\n  rows: 4\n"
    "  data: [0, -1, 0, 0.1, 1, 0, 0, 0.2, 0, 0, 1, 0.3, 0, 0, 0, 1]\n"
    "rate_hz: 20\nresolution: [64, 48]\ncamera_model: pinhole\n"
    "intrinsics: [50.0, 51.0, 31.0, 23.0]\n"
    "distortion_model: radial-tangential\n"
    "distortion_coefficients: [-0.2, 0.05, 0.001, 0.002]\n";

TEST(Sequence, ReadsEurocLayoutWithDistortionAndBodyFromCam) {
  testing::TempDir dir;
  const std::string cam = dir.File("mav0/cam0");
  WriteText(cam + "/data.csv", "#timestamp [ns],filename\n100,100.png\n250,250.png\n");
  WriteText(cam + "/sensor.yaml", kSensorYaml);
  WriteImage(cam + "/data/100.png");
  WriteImage(cam + "/data/250.png");
  const Sequence s = OpenSequence(dir.path(), {});
  EXPECT_EQ(s.format, SequenceFormat::kEuroc);
  ASSERT_EQ(s.frames.size(), 2u);
  EXPECT_EQ(s.frames[1].timestamp_ns, 250);
  EXPECT_EQ(s.camera.model, CameraModelId::kOpenCV);
  EXPECT_EQ(s.camera.width, 64);
  // cx, cy shifted by +0.5 into amloc's pixel convention.
  const std::vector<double> expected = {50.0, 51.0, 31.5, 23.5, -0.2, 0.05, 0.001, 0.002};
  ASSERT_EQ(s.camera.params.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) EXPECT_DOUBLE_EQ(s.camera.params[i], expected[i]);
  ASSERT_TRUE(s.body_from_cam.has_value());
  // T_BS maps the camera x axis to body y: R * (1,0,0) = (0,1,0).
  EXPECT_NEAR((s.body_from_cam->rotation * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0, 1e-12);
  EXPECT_NEAR((s.body_from_cam->translation - Eigen::Vector3d(0.1, 0.2, 0.3)).norm(), 0, 1e-12);
}

TEST(Sequence, ReadsKittiLayout) {
  testing::TempDir dir;
  WriteText(dir.File("times.txt"), "0.0\n1.0e-01\n");
  WriteText(dir.File("calib.txt"),
            "P0: 700 0 600 0 0 700 180 0 0 0 1 0\nP1: 700 0 600 -386 0 700 180 0 0 0 1 0\n");
  WriteImage(dir.File("image_0/000000.png"), 80, 40);
  WriteImage(dir.File("image_0/000001.png"), 80, 40);
  const Sequence s = OpenSequence(dir.path(), {});
  EXPECT_EQ(s.format, SequenceFormat::kKitti);
  ASSERT_EQ(s.frames.size(), 2u);
  EXPECT_EQ(s.frames[1].timestamp_ns, 100000000);
  EXPECT_EQ(s.camera.model, CameraModelId::kPinhole);
  EXPECT_EQ(s.camera.width, 80);
  EXPECT_EQ(s.camera.height, 40);
  EXPECT_DOUBLE_EQ(s.camera.params[0], 700);
  EXPECT_DOUBLE_EQ(s.camera.params[2], 600.5);
  EXPECT_DOUBLE_EQ(s.camera.params[3], 180.5);
}

TEST(Sequence, TumListWithTextCalibAndSkippedUnreadableFrame) {
  testing::TempDir dir;
  WriteText(dir.File("rgb.txt"), "# t file\n0.0 a.png\n0.5 b.png\n1.0 c.png\n");
  WriteText(dir.File("calib.txt"), "100 100 32 24 -0.1 0.01 0 0 0\n");
  WriteImage(dir.File("a.png"));
  WriteText(dir.File("b.png"), "this is not a png");
  WriteImage(dir.File("c.png"));
  const Sequence s = OpenSequence(dir.path(), {});
  EXPECT_EQ(s.format, SequenceFormat::kTum);
  EXPECT_EQ(s.camera.model, CameraModelId::kOpenCV);
  FrameReader reader(s);
  auto a = reader.Next();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->index, 0);
  auto c = reader.Next();
  ASSERT_TRUE(c);
  EXPECT_EQ(c->index, 2);  // b.png skipped
  EXPECT_EQ(c->timestamp_ns, 1000000000);
  EXPECT_FALSE(reader.Next());
  EXPECT_EQ(reader.num_skipped(), 1);
  ASSERT_EQ(reader.skipped_names().size(), 1u);
  EXPECT_EQ(reader.skipped_names()[0], "b.png");
}

TEST(Sequence, BadInputNamesFileAndField) {
  testing::TempDir dir;
  WriteText(dir.File("rgb.txt"), "0.0 a.png\n0.5 b.png\n0.4 c.png\n");
  WriteText(dir.File("camera.yaml"), "model: PINHOLE\nwidth: 64\nheight: 48\nparams: [50, 50, 32, 24]\n");
  WriteImage(dir.File("a.png"));
  try {
    OpenSequence(dir.path(), {});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "timestamp");
    EXPECT_EQ(e.record(), "line 3");
    EXPECT_NE(std::string(e.what()).find("out of order"), std::string::npos);
  }
  // A camera file without intrinsics.
  WriteText(dir.File("bad.yaml"), "rate_hz: 20\nresolution: [64, 48]\n");
  try {
    ReadCameraFile(dir.File("bad.yaml"));
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "intrinsics");
    EXPECT_EQ(e.source(), dir.File("bad.yaml"));
  }
  EXPECT_THROW(ReadCameraFile(dir.File("missing.yaml")), InputError);
  // An image folder without a camera file.
  testing::TempDir folder;
  WriteImage(folder.File("0001.png"));
  try {
    OpenSequence(folder.path(), {});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "camera");
  }
  EXPECT_THROW(OpenSequence(dir.File("nothing-here"), {}), InputError);
}

TEST(Sequence, ImageFolderWithCameraYamlAndFps) {
  testing::TempDir dir;
  for (const char* n : {"b.png", "a.png", "c.jpg"}) WriteImage(dir.File(n));
  WriteText(dir.File("cam/camera.yaml"),
            "model: PINHOLE\nwidth: 64\nheight: 48\nparams: [50, 50, 32, 24]\n");
  SequenceOptions o;
  o.camera_file = dir.File("cam/camera.yaml");
  o.fps = 10;
  const Sequence s = OpenSequence(dir.path(), o);
  EXPECT_EQ(s.format, SequenceFormat::kFolder);
  ASSERT_EQ(s.frames.size(), 3u);
  EXPECT_EQ(fs::path(s.frames[0].path).filename(), "a.png");
  EXPECT_EQ(s.frames[2].timestamp_ns, 200000000);
  // amloc camera files are already in amloc's convention: no shift.
  EXPECT_DOUBLE_EQ(s.camera.params[2], 32.0);
}

TEST(Sequence, TumTrajectoryRoundTripAndErrors) {
  testing::TempDir dir;
  std::vector<TimedPose> poses(2);
  poses[0].timestamp_ns = 1000000000;
  poses[1].timestamp_ns = 1500000000;
  poses[1].world_from_cam.translation = Eigen::Vector3d(1, 2, 3);
  poses[1].world_from_cam.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  WriteTumTrajectory(dir.File("t.txt"), poses, {"metric_scale: true"});
  bool metric = false;
  const auto back = ReadTumTrajectory(dir.File("t.txt"), &metric);
  EXPECT_TRUE(metric);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[1].timestamp_ns, 1500000000);
  EXPECT_NEAR((back[1].world_from_cam.translation - Eigen::Vector3d(1, 2, 3)).norm(), 0, 1e-12);
  EXPECT_NEAR(back[1].world_from_cam.rotation.angularDistance(poses[1].world_from_cam.rotation), 0, 1e-12);
  WriteText(dir.File("bad.txt"), "1.0 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n");
  EXPECT_THROW(ReadTumTrajectory(dir.File("bad.txt")), InputError);
  WriteText(dir.File("bad2.txt"), "1.0 0 0 0 0 0 0\n");
  EXPECT_THROW(ReadTumTrajectory(dir.File("bad2.txt")), InputError);
}

TEST(SequenceRealData, OpensTheThreeSharedSequences) {
  AMLOC_REQUIRE_DATASET(euroc, "euroc-v1-01-micro");
  AMLOC_REQUIRE_DATASET(kitti, "kitti-00-first200");
  AMLOC_REQUIRE_DATASET(ecd, "ecd-slider-depth");
  const Sequence e = OpenSequence(euroc, {});
  EXPECT_EQ(e.format, SequenceFormat::kEuroc);
  EXPECT_EQ(e.frames.size(), 95u);  // README: 95 frames
  EXPECT_EQ(e.camera.width, 752);
  EXPECT_EQ(e.camera.model, CameraModelId::kOpenCV);
  EXPECT_DOUBLE_EQ(e.camera.params[0], 458.654);  // sensor.yaml fu
  EXPECT_TRUE(e.body_from_cam.has_value());
  const Sequence k = OpenSequence(kitti, {});
  EXPECT_EQ(k.format, SequenceFormat::kKitti);
  EXPECT_EQ(k.frames.size(), 200u);
  EXPECT_EQ(k.camera.width, 1241);
  EXPECT_DOUBLE_EQ(k.camera.params[0], 718.856);
  const Sequence c = OpenSequence(ecd, {});
  EXPECT_EQ(c.format, SequenceFormat::kTum);
  EXPECT_EQ(c.frames.size(), 87u);
  EXPECT_EQ(c.camera.width, 240);
  EXPECT_EQ(c.camera.model, CameraModelId::kOpenCV);
}

}  // namespace
}  // namespace amloc::slam
