// `amloc rosbag info|slam|export` end to end.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "amloc/map/map_io.h"
#include "amloc/rosio/bag_io.h"
#include "amloc/slam/sequence.h"
#include "amloc/slam/synthetic_video.h"
#include "common/test_util.h"

namespace amloc::rosio {
namespace {

using amloc::testing::RunAmloc;
using amloc::testing::TempDir;
namespace fs = std::filesystem;

// The slam module's synthetic sequence (30 frames, 320 x 240, 3 cm per frame)
// as mono8 images and as png CompressedImages, plus a CameraInfo beside the
// raw topic. Rendered once per test process (ray casting is the expensive
// part; ctest runs each test in its own process).
slam::SyntheticVideoOptions SmallVideo() {
  slam::SyntheticVideoOptions vo;
  vo.num_frames = 30;
  vo.width = 320;
  vo.height = 240;
  vo.focal = 210;
  return vo;
}

class RosbagCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    const slam::SyntheticVideoOptions vo = SmallVideo();
    const slam::SyntheticVideo v = slam::MakeSyntheticVideo(vo);
    BagWriter w(Bag());
    w.WriteCameraInfo("/cam/camera_info", 1000000000, "cam", v.camera);
    for (size_t k = 0; k < v.cams_from_world.size(); ++k) {
      const cv::Mat img = slam::RenderSyntheticFrame(vo, v.camera, v.cams_from_world[k], k);
      const timestamp_t t = 1000000000 + v.timestamps_ns[k];
      w.WriteImage("/cam/image_raw", t, "cam", img);
      w.WriteCompressedImage("/cam/image_raw/compressed", t, "cam", img, "png");
    }
    w.Close();
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Bag() { return dir_->File("video.bag"); }
  static TempDir* dir_;
  TempDir tmp_;
};
TempDir* RosbagCli::dir_ = nullptr;

TEST_F(RosbagCli, InfoListsTopics) {
  const auto r = RunAmloc("rosbag info " + Bag() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["messages"], 61);
  ASSERT_EQ(j["topics"].size(), 3u);
  EXPECT_EQ(j["topics"][0]["topic"], "/cam/camera_info");
  EXPECT_EQ(j["topics"][1]["type"], "sensor_msgs/Image");
  EXPECT_EQ(j["topics"][1]["messages"], 30);
  EXPECT_EQ(j["topics"][2]["type"], "sensor_msgs/CompressedImage");
}

TEST_F(RosbagCli, SlamOnImageTopicWritesMapAndTrajectory) {
  const std::string out = tmp_.File("out");
  // The camera comes from /cam/camera_info (beside the topic).
  const auto r = RunAmloc("rosbag slam " + Bag() + " --topic /cam/image_raw -o " + out +
                          " --threads 1 --features 500 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["initialised"].get<bool>()) << j["status"];
  EXPECT_EQ(j["frames_processed"], 30);
  EXPECT_EQ(j["frames_lost"], 0);
  EXPECT_EQ(j["camera"]["source"], Bag() + ":/cam/camera_info");
  const Map map = ReadMap(out + "/map.amap");
  EXPECT_GE(map.keyframes().size(), 3u);
  EXPECT_GT(map.points().size(), 100u);
  // One TUM line per tracked frame, stamped with the bag's times (t >= 1 s).
  std::ifstream traj(out + "/trajectory.txt");
  std::string line;
  int poses = 0;
  double first_t = -1;
  while (std::getline(traj, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (first_t < 0) first_t = std::stod(line);
    ++poses;
  }
  EXPECT_EQ(poses, j["frames_good"].get<int>() + j["frames_poor"].get<int>());
  EXPECT_GE(first_t, 1.0);
  EXPECT_TRUE(fs::exists(out + "/summary.json"));
  // frames.csv: amloc slam's header, one row per processed frame, the states
  // adding up to the summary's counts.
  EXPECT_EQ(j["frames_csv"], out + "/frames.csv");
  std::ifstream frames(out + "/frames.csv");
  ASSERT_TRUE(std::getline(frames, line));
  EXPECT_EQ(line.rfind("index,timestamp_s,name,state,has_pose,", 0), 0u) << line;
  EXPECT_EQ(line.find("quality"), std::string::npos);
  int rows = 0, tracked = 0;
  while (std::getline(frames, line)) {
    if (line.empty()) continue;
    ++rows;
    tracked += (line.find(",good,") != std::string::npos || line.find(",poor,") != std::string::npos);
  }
  EXPECT_EQ(rows, 30);
  EXPECT_EQ(tracked, poses);
}

TEST_F(RosbagCli, SlamOnCompressedTopicWithCameraFile) {
  // PINHOLE 320 x 240, f 210, principal point at the image centre (amloc convention).
  std::ofstream(tmp_.File("cam.yaml"))
      << "model: PINHOLE\nwidth: 320\nheight: 240\nparams: [210, 210, 160, 120]\n";
  const auto r = RunAmloc("rosbag slam " + Bag() + " --topic /cam/image_raw/compressed --camera " +
                          tmp_.File("cam.yaml") + " -o " + tmp_.File("out") +
                          " --threads 1 --max-frames 20 --features 500 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["encoding"], "compressed");
  EXPECT_EQ(j["frames_processed"], 20);
  EXPECT_TRUE(j["initialised"].get<bool>()) << j["status"];
}

TEST_F(RosbagCli, BadInputExitsTwoWithoutOutput) {
  auto r = RunAmloc("rosbag slam " + Bag() + " --topic /nope -o " + tmp_.File("out"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no topic '/nope'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_.File("out")));
  // The compressed topic has no CameraInfo beside it and no --camera was given.
  r = RunAmloc("rosbag slam " + Bag() + " --topic /cam/image_raw/compressed -o " +
               tmp_.File("out"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("CameraInfo"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_.File("out")));
  r = RunAmloc("rosbag info " + tmp_.File("missing.bag"));
  EXPECT_EQ(r.exit_code, 2);
}

// `amloc slam` on an image folder and `amloc rosbag slam` on the same frames
// written to a bag by `amloc rosbag write` give the same trajectory (one
// thread: bit-for-bit deterministic).
TEST(RosbagCliWrite, SameTrajectoryAsTheFolder) {
  TempDir tmp;
  const slam::SyntheticVideoOptions vo = SmallVideo();
  slam::WriteSyntheticSequence(slam::MakeSyntheticVideo(vo), tmp.File("seq"));
  auto r = RunAmloc("rosbag write " + tmp.File("seq") + " -o " + tmp.File("seq.bag") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto w = nlohmann::json::parse(r.out);
  EXPECT_EQ(w["frames"], 30);
  EXPECT_EQ(w["camera_info"], "/cam0/camera_info");
  EXPECT_EQ(w["time_shift_s"], 1.0);  // the sequence starts at t = 0
  r = RunAmloc("slam " + tmp.File("seq") + " -o " + tmp.File("a") + " --threads 1 --features 500");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = RunAmloc("rosbag slam " + tmp.File("seq.bag") + " --topic /cam0/image_raw -o " +
               tmp.File("b") + " --threads 1 --features 500");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto a = slam::ReadTumTrajectory(tmp.File("a/trajectory.txt"));
  const auto b = slam::ReadTumTrajectory(tmp.File("b/trajectory.txt"));
  ASSERT_GT(a.size(), 20u);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(b[i].timestamp_ns, a[i].timestamp_ns + 1000000000) << i;
    EXPECT_LT((a[i].world_from_cam.translation - b[i].world_from_cam.translation).norm(), 1e-12)
        << i;
    EXPECT_LT(a[i].world_from_cam.rotation.angularDistance(b[i].world_from_cam.rotation), 1e-12);
  }
  EXPECT_EQ(ReadMap(tmp.File("a/map.amap")).points().size(),
            ReadMap(tmp.File("b/map.amap")).points().size());
}

TEST(RosbagCliExport, MapAndPlan) {
  TempDir tmp;
  ASSERT_EQ(RunAmloc("map synth --seed 1 -o " + tmp.File("room.amap")).exit_code, 0);
  std::ofstream(tmp.File("plan.json"))
      << R"({"mode": "goal", "pose": [0.3, 0, 1.2, 0.5, -0.5, 0.5, -0.5], "top": []})";
  const auto r = RunAmloc("rosbag export " + tmp.File("room.amap") + " --plan " +
                          tmp.File("plan.json") + " --start 0,0,1.2,0.5,-0.5,0.5,-0.5 -o " +
                          tmp.File("room.bag") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["topics"]["/amloc/plan/path"], 1);
  const Map map = ReadMap(tmp.File("room.amap"));
  const BagPointCloud cloud = ReadPointCloud(tmp.File("room.bag"), "/amloc/map/points");
  EXPECT_EQ(cloud.points.size(), map.points().size());
  const auto next = ReadPoses(tmp.File("room.bag"), "/amloc/plan/next");
  ASSERT_EQ(next.size(), 1u);
  // Looking along +x with z up in a z-up map: the identity body orientation.
  EXPECT_NEAR(std::abs(next[0].orientation.w()), 1.0, 1e-9);
  EXPECT_TRUE(next[0].position.isApprox(Eigen::Vector3d(0.3, 0, 1.2)));
}

}  // namespace
}  // namespace amloc::rosio

namespace amloc::rosio {
namespace {

// The exported bag read by an independent implementation: ROS's Python
// rosbag and sensor_msgs.point_cloud2 (Debian python3-rosbag,
// python3-sensor-msgs). Skips when they are not installed.
TEST(RosbagCliExport, ReadableByPythonRosbag) {
  if (std::system("/usr/bin/python3 -c 'import rosbag, sensor_msgs.point_cloud2' >/dev/null 2>&1") !=
      0) {
    GTEST_SKIP() << "python3-rosbag / python3-sensor-msgs not installed";
  }
  TempDir tmp;
  ASSERT_EQ(RunAmloc("map synth --seed 3 -o " + tmp.File("room.amap")).exit_code, 0);
  ASSERT_EQ(RunAmloc("rosbag export " + tmp.File("room.amap") + " -o " + tmp.File("r.bag"))
                .exit_code,
            0);
  std::ofstream(tmp.File("read.py")) << R"PY(
import struct, sys, rosbag
from sensor_msgs import point_cloud2
bag = rosbag.Bag(sys.argv[1])
with open(sys.argv[2], "w") as out:
    for topic, msg, t in bag.read_messages(topics=["/amloc/map/points"]):
        out.write("%s %d\n" % (msg.header.frame_id, msg.width))
        for x, y, z, rgb in point_cloud2.read_points(msg, field_names=("x", "y", "z", "rgb")):
            c = struct.unpack("I", struct.pack("f", rgb))[0]
            out.write("%.9g %.9g %.9g %d %d %d\n" % (x, y, z, c >> 16 & 255, c >> 8 & 255, c & 255))
    for topic, msg, t in bag.read_messages(topics=["/amloc/map/keyframes"]):
        out.write("keyframes %d %s\n" % (len(msg.poses), msg._type))
)PY";
  ASSERT_EQ(std::system(("/usr/bin/python3 " + tmp.File("read.py") + " " + tmp.File("r.bag") +
                         " " + tmp.File("out.txt"))
                            .c_str()),
            0);
  std::ifstream in(tmp.File("out.txt"));
  std::string frame;
  size_t n = 0;
  in >> frame >> n;
  EXPECT_EQ(frame, "map");
  const Map map = ReadMap(tmp.File("room.amap"));
  ASSERT_EQ(n, map.points().size());
  for (const auto& [id, p] : map.points()) {
    double x, y, z;
    int r, g, b;
    ASSERT_TRUE(in >> x >> y >> z >> r >> g >> b);
    EXPECT_NEAR(x, p.xyz.x(), 1e-6 * (1 + std::abs(p.xyz.x())));
    EXPECT_NEAR(y, p.xyz.y(), 1e-6 * (1 + std::abs(p.xyz.y())));
    EXPECT_NEAR(z, p.xyz.z(), 1e-6 * (1 + std::abs(p.xyz.z())));
    EXPECT_EQ(r, p.color[0]);
    EXPECT_EQ(g, p.color[1]);
    EXPECT_EQ(b, p.color[2]);
  }
  std::string word, type;
  size_t kfs = 0;
  in >> word >> kfs >> type;
  EXPECT_EQ(word, "keyframes");
  EXPECT_EQ(kfs, map.keyframes().size());
  EXPECT_EQ(type, "geometry_msgs/PoseArray");
}

}  // namespace
}  // namespace amloc::rosio
