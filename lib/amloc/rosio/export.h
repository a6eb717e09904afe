// A map, a trajectory and planned poses as ROS 1 messages for rviz.
//
// Frames. ROS uses z-up (REP 103: x forward / east, y left / north, z up);
// amloc maps have an arbitrary up direction u (MapMetadata::up: +z for the
// synthetic scenes, -y for SLAM maps whose world is the first camera's frame).
// The bag's fixed frame `frame_id` ("map") is the map's world frame rotated by
//   R_ros_from_world = the smallest rotation taking u to +z
// (Eigen's FromTwoVectors; the identity for z-up maps), no translation.
// Camera poses are written as the camera's body frame in REP 103 terms,
// x = the viewing direction, y = left, z = up in the image (rviz draws pose
// arrows along x):
//   R_ros_from_body = R_ros_from_world R_world_from_cam R_cam_from_body,
//   R_cam_from_body = [0 -1 0; 0 0 -1; 1 0 0]  (body x = cam z, y = -cam x,
//                                               z = -cam y),
// and positions are R_ros_from_world times the camera centre.
//
// Topics (prefix "/amloc"):
//   /amloc/map/points        sensor_msgs/PointCloud2  x, y, z, rgb
//   /amloc/map/keyframes     geometry_msgs/PoseArray  keyframe poses
//   /amloc/trajectory        nav_msgs/Path            the whole trajectory
//   /amloc/camera_pose       geometry_msgs/PoseStamped one per trajectory pose, at its time
//   /amloc/poses             geometry_msgs/PoseArray  candidate poses
//   /amloc/plan/next         geometry_msgs/PoseStamped the chosen pose
//   /amloc/plan/top          geometry_msgs/PoseArray  the plan's top candidates
//   /amloc/plan/path         nav_msgs/Path            start -> chosen pose
//   /amloc/plan/goal         geometry_msgs/PoseStamped
// The static messages are stamped `stamp_ns` (default: the first trajectory
// time, else 1 s). Trajectory poses without timestamps get stamp + 0.1 s x index.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "amloc/core/types.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"
#include "amloc/rosio/bag_io.h"

namespace amloc::rosio {

Eigen::Quaterniond RosFromWorld(const Eigen::Vector3d& up);
// The REP 103 body pose of a camera (see header).
PoseStampedRecord RosCameraPose(const Eigen::Quaterniond& ros_from_world,
                                const Rigid3d& world_from_cam, timestamp_t t);
// Inverse of RosCameraPose: world_from_cam of a body pose.
Rigid3d WorldFromCamOfRosPose(const Eigen::Quaterniond& ros_from_world,
                              const PoseStampedRecord& pose);

struct RosTrajectoryPose {
  std::optional<timestamp_t> timestamp_ns;
  Rigid3d world_from_cam;
};

struct RosExportData {
  const Map* map = nullptr;  // required
  std::vector<RosTrajectoryPose> trajectory;
  std::vector<Rigid3d> candidates;  // world_from_cam
  std::optional<Rigid3d> plan_next, plan_start, plan_goal;
  std::vector<Rigid3d> plan_top;
};

struct RosExportOptions {
  std::string frame_id = "map";
  std::string prefix = "/amloc";
  std::optional<timestamp_t> stamp_ns;
};

// Writes the bag atomically; returns the messages written per topic.
std::map<std::string, size_t> ExportToBag(const std::string& path, const RosExportData& data,
                                          const RosExportOptions& options = RosExportOptions());

}  // namespace amloc::rosio
