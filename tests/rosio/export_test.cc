#include "amloc/rosio/export.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc::rosio {
namespace {

using amloc::testing::TempDir;

// world_from_cam of a camera looking along world +x with z up.
const Eigen::Quaterniond kLookX(0.5, -0.5, 0.5, -0.5);

TEST(RosFrames, CameraLookingAlongXIsTheIdentityBodyPose) {
  // z-up map: no rotation of the world; the body frame of a camera looking
  // along +x (image up = +z) is x forward = +x, y left = +y, z up = +z.
  const Eigen::Quaterniond q = RosFromWorld(Eigen::Vector3d::UnitZ());
  EXPECT_TRUE(q.toRotationMatrix().isApprox(Eigen::Matrix3d::Identity()));
  const PoseStampedRecord p =
      RosCameraPose(q, Rigid3d(kLookX, Eigen::Vector3d(1, 2, 3)), 7);
  EXPECT_TRUE(p.orientation.toRotationMatrix().isApprox(Eigen::Matrix3d::Identity(), 1e-12))
      << p.orientation.toRotationMatrix();
  EXPECT_TRUE(p.position.isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_EQ(p.timestamp_ns, 7);
}

TEST(RosFrames, SlamMapWithUpMinusY) {
  // SLAM maps: world = first camera frame, up = -y. The ROS frame puts -y on +z.
  const Eigen::Quaterniond q = RosFromWorld(-Eigen::Vector3d::UnitY());
  EXPECT_TRUE((q * Eigen::Vector3d(0, -1, 0)).isApprox(Eigen::Vector3d(0, 0, 1)));
  // The first camera itself (identity world_from_cam) looks along world +z,
  // which is horizontal: its body x (forward) must be horizontal in ROS and
  // its body z (image up = -y_cam) must be ROS +z.
  const PoseStampedRecord p = RosCameraPose(q, Rigid3d(), 1);
  const Eigen::Matrix3d r = p.orientation.toRotationMatrix();
  EXPECT_NEAR(r.col(0).z(), 0.0, 1e-12);
  EXPECT_TRUE(r.col(2).isApprox(Eigen::Vector3d::UnitZ(), 1e-12)) << r;
  // Round trip.
  const Rigid3d w(Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2).normalized(), Eigen::Vector3d(1, -2, 3));
  const Rigid3d back = WorldFromCamOfRosPose(q, RosCameraPose(q, w, 1));
  EXPECT_TRUE(back.translation.isApprox(w.translation, 1e-12));
  EXPECT_LT(back.rotation.angularDistance(w.rotation), 1e-12);
}

TEST(RosExport, MapRoundTrip) {
  TempDir tmp;
  SynthOptions so;
  so.num_landmarks = 500;
  const Map map = SynthesizeRoom(so).map;
  RosExportData d;
  d.map = &map;
  for (int i = 0; i < 5; ++i) {
    RosTrajectoryPose p;
    p.timestamp_ns = 2000000000LL + i * 100000000LL;
    p.world_from_cam = Rigid3d(kLookX, Eigen::Vector3d(0.1 * i, 0, 1.2));
    d.trajectory.push_back(p);
  }
  d.plan_next = Rigid3d(kLookX, Eigen::Vector3d(0.3, 0.3, 1.2));
  d.plan_start = Rigid3d(kLookX, Eigen::Vector3d(0, 0, 1.2));
  d.plan_top = {*d.plan_next, Rigid3d(kLookX, Eigen::Vector3d(0.3, 0, 1.2))};
  const auto counts = ExportToBag(tmp.File("m.bag"), d);
  EXPECT_EQ(counts.at("/amloc/map/points"), 1u);
  EXPECT_EQ(counts.at("/amloc/camera_pose"), 5u);
  EXPECT_EQ(counts.at("/amloc/plan/path"), 1u);

  const BagPointCloud cloud = ReadPointCloud(tmp.File("m.bag"), "/amloc/map/points");
  EXPECT_EQ(cloud.frame_id, "map");
  EXPECT_EQ(cloud.timestamp_ns, 2000000000LL);  // the first trajectory time
  ASSERT_EQ(cloud.points.size(), map.points().size());
  ASSERT_EQ(cloud.colours.size(), map.points().size());
  size_t i = 0;
  for (const auto& [id, p] : map.points()) {
    // z-up map: ROS coordinates are the map's, in float32.
    EXPECT_TRUE(cloud.points[i].isApprox(p.xyz.cast<float>())) << id;
    EXPECT_EQ(cloud.colours[i], (std::array<uint8_t, 3>{p.color[0], p.color[1], p.color[2]}));
    ++i;
  }
  std::string frame;
  const auto kfs = ReadPoses(tmp.File("m.bag"), "/amloc/map/keyframes", &frame);
  EXPECT_EQ(frame, "map");
  ASSERT_EQ(kfs.size(), map.keyframes().size());
  i = 0;
  for (const auto& [id, kf] : map.keyframes()) {
    const Rigid3d back = WorldFromCamOfRosPose(Eigen::Quaterniond::Identity(), kfs[i++]);
    EXPECT_TRUE(back.translation.isApprox(kf.Centre(), 1e-9));
    EXPECT_LT(back.rotation.angularDistance(kf.cam_from_world.Inverse().rotation), 1e-9);
  }
  const auto traj = ReadPoses(tmp.File("m.bag"), "/amloc/trajectory");
  ASSERT_EQ(traj.size(), 5u);
  EXPECT_EQ(traj[4].timestamp_ns, 2400000000LL);
  EXPECT_TRUE(traj[4].position.isApprox(Eigen::Vector3d(0.4, 0, 1.2)));
  EXPECT_EQ(ReadPoses(tmp.File("m.bag"), "/amloc/camera_pose").size(), 5u);
  const auto path = ReadPoses(tmp.File("m.bag"), "/amloc/plan/path");
  ASSERT_EQ(path.size(), 2u);
  EXPECT_TRUE(path[1].position.isApprox(Eigen::Vector3d(0.3, 0.3, 1.2)));
  EXPECT_EQ(ReadPoses(tmp.File("m.bag"), "/amloc/plan/top").size(), 2u);
  const BagInfo info = ReadBagInfo(tmp.File("m.bag"));
  EXPECT_EQ(info.topics.size(), 7u);  // points, keyframes, trajectory, camera_pose, next, top, path
}

}  // namespace
}  // namespace amloc::rosio
