#include "amloc/rosio/export.h"

#include <algorithm>

#include "amloc/core/error.h"

namespace amloc::rosio {
namespace {

Eigen::Matrix3d CamFromBody() {
  Eigen::Matrix3d r;
  r << 0, -1, 0,  //
      0, 0, -1,   //
      1, 0, 0;
  return r;
}

}  // namespace

Eigen::Quaterniond RosFromWorld(const Eigen::Vector3d& up) {
  return Eigen::Quaterniond::FromTwoVectors(up.normalized(), Eigen::Vector3d::UnitZ());
}

PoseStampedRecord RosCameraPose(const Eigen::Quaterniond& ros_from_world,
                                const Rigid3d& world_from_cam, timestamp_t t) {
  PoseStampedRecord p;
  p.timestamp_ns = t;
  p.position = ros_from_world * world_from_cam.translation;
  const Eigen::Matrix3d r =
      ros_from_world.toRotationMatrix() * world_from_cam.rotation.toRotationMatrix() * CamFromBody();
  p.orientation = Eigen::Quaterniond(r).normalized();
  return p;
}

Rigid3d WorldFromCamOfRosPose(const Eigen::Quaterniond& ros_from_world,
                              const PoseStampedRecord& pose) {
  const Eigen::Matrix3d world_from_ros = ros_from_world.conjugate().toRotationMatrix();
  const Eigen::Matrix3d r =
      world_from_ros * pose.orientation.normalized().toRotationMatrix() * CamFromBody().transpose();
  return Rigid3d(Eigen::Quaterniond(r).normalized(), world_from_ros * pose.position);
}

std::map<std::string, size_t> ExportToBag(const std::string& path, const RosExportData& d,
                                          const RosExportOptions& o) {
  if (d.map == nullptr) throw InternalError("ExportToBag: no map");
  const Map& map = *d.map;
  const Eigen::Quaterniond q = RosFromWorld(map.metadata().up);
  timestamp_t stamp = 1000000000;  // 1 s: ROS time 0 is invalid in a bag
  if (o.stamp_ns) {
    stamp = *o.stamp_ns;
  } else if (!d.trajectory.empty() && d.trajectory.front().timestamp_ns) {
    stamp = std::max<timestamp_t>(1, *d.trajectory.front().timestamp_ns);
  }
  if (stamp < 1) throw InputError("--stamp", "", "", "must be > 0");
  std::map<std::string, size_t> counts;
  const std::string& f = o.frame_id;
  const std::string& pre = o.prefix;
  BagWriter bag(path);

  std::vector<Eigen::Vector3d> pts;
  std::vector<std::array<uint8_t, 3>> cols;
  for (const auto& [id, p] : map.points()) {
    pts.push_back(q * p.xyz);
    cols.push_back({p.color[0], p.color[1], p.color[2]});
  }
  bag.WritePointCloud(pre + "/map/points", stamp, f, pts, cols);
  ++counts[pre + "/map/points"];
  std::vector<PoseStampedRecord> kfs;
  for (const auto& [id, kf] : map.keyframes()) {
    kfs.push_back(RosCameraPose(q, kf.cam_from_world.Inverse(),
                                kf.timestamp_ns && *kf.timestamp_ns > 0 ? *kf.timestamp_ns : stamp));
  }
  bag.WritePoseArray(pre + "/map/keyframes", stamp, f, kfs);
  ++counts[pre + "/map/keyframes"];

  if (!d.trajectory.empty()) {
    std::vector<PoseStampedRecord> path_poses;
    for (size_t i = 0; i < d.trajectory.size(); ++i) {
      const auto& tp = d.trajectory[i];
      const timestamp_t t =
          tp.timestamp_ns ? *tp.timestamp_ns : stamp + static_cast<timestamp_t>(i) * 100000000;
      if (t < 1) {
        throw InputError("trajectory", "pose " + std::to_string(i), "timestamp",
                         "ROS bag times must be > 0");
      }
      path_poses.push_back(RosCameraPose(q, tp.world_from_cam, t));
    }
    bag.WritePath(pre + "/trajectory", stamp, f, path_poses);
    ++counts[pre + "/trajectory"];
    for (const auto& p : path_poses) {
      bag.WritePose(pre + "/camera_pose", f, p);
      ++counts[pre + "/camera_pose"];
    }
  }
  auto array_of = [&](const std::vector<Rigid3d>& v) {
    std::vector<PoseStampedRecord> out;
    for (const auto& p : v) out.push_back(RosCameraPose(q, p, stamp));
    return out;
  };
  if (!d.candidates.empty()) {
    bag.WritePoseArray(pre + "/poses", stamp, f, array_of(d.candidates));
    ++counts[pre + "/poses"];
  }
  if (d.plan_next) {
    bag.WritePose(pre + "/plan/next", f, RosCameraPose(q, *d.plan_next, stamp));
    ++counts[pre + "/plan/next"];
    if (!d.plan_top.empty()) {
      bag.WritePoseArray(pre + "/plan/top", stamp, f, array_of(d.plan_top));
      ++counts[pre + "/plan/top"];
    }
    if (d.plan_start) {
      bag.WritePath(pre + "/plan/path", stamp, f, array_of({*d.plan_start, *d.plan_next}));
      ++counts[pre + "/plan/path"];
    }
  }
  if (d.plan_goal) {
    bag.WritePose(pre + "/plan/goal", f, RosCameraPose(q, *d.plan_goal, stamp));
    ++counts[pre + "/plan/goal"];
  }
  bag.Close();
  return counts;
}

}  // namespace amloc::rosio
