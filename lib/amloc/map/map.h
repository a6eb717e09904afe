// The map model: what a keyframe-based monocular SLAM or SfM system knows.
//
//   cameras    intrinsics (COLMAP models) and image size
//   keyframes  camera id, pose cam_from_world, optional timestamp (int64 ns),
//              name, and the 2D features extracted in the keyframe
//   features   pixel position, pyramid level, optional scale and orientation,
//              and the id of the 3D point they observe (or kInvalidPoint3DId:
//              unmapped features feed the point generation likelihood)
//   points     id, world position, colour, mean reprojection error, track
//              (keyframe id, feature index), optional 3x3 covariance (world
//              frame, m^2; filled by the BA back end)
//   metadata   world up direction, metric scale flag, source description
//
// Invariants (checked by Map::Validate, maintained by the mutators):
//   * every track element names an existing keyframe and a feature index in
//     range, and that feature's point3D_id is the point's id;
//   * every feature with a point3D_id is in that point's track;
//   * every keyframe's camera exists.
//
// Containers are std::map keyed by id, so iteration is in increasing id order
// (deterministic output, canonical files). The map is designed to grow keyframe
// by keyframe (AddKeyframe, AddPoint, AddObservation) while an online system
// publishes snapshots of it (copy the Map, or write it, between updates).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/core/types.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"

namespace amloc {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

struct Feature {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // pixel
  uint8_t level = 0;                             // pyramid level of extraction
  std::optional<float> scale;                    // detector scale (px), if known
  std::optional<float> orientation;              // radians, if known
  point3D_t point3D_id = kInvalidPoint3DId;      // observed point, or none

  bool IsMapped() const { return point3D_id != kInvalidPoint3DId; }
};

struct Keyframe {
  keyframe_t id = kInvalidKeyframeId;
  camera_t camera_id = kInvalidCameraId;
  Rigid3d cam_from_world;
  std::optional<timestamp_t> timestamp_ns;
  std::string name;
  std::vector<Feature> features;
  // Marginal covariance of the pose (BA back end), tangent order
  // [delta_theta (rad, left perturbation of cam_from_world rotation),
  //  delta_t (translation of cam_from_world)]. See ba/covariance.h.
  std::optional<Matrix6d> pose_covariance;

  Eigen::Vector3d Centre() const { return cam_from_world.CentreOfCamFromWorld(); }
  size_t NumMappedFeatures() const;
};

struct TrackElement {
  keyframe_t keyframe_id = kInvalidKeyframeId;
  feature_t feature_idx = kInvalidFeatureIdx;
  bool operator==(const TrackElement& o) const {
    return keyframe_id == o.keyframe_id && feature_idx == o.feature_idx;
  }
};

struct Point3D {
  point3D_t id = kInvalidPoint3DId;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Matrix<uint8_t, 3, 1> color = Eigen::Matrix<uint8_t, 3, 1>::Zero();
  double error = 0.0;  // mean reprojection error, px
  std::vector<TrackElement> track;
  std::optional<Eigen::Matrix3d> covariance;  // world frame, m^2
};

struct MapMetadata {
  // World up direction (opposite of gravity), unit vector. Default +z.
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  // Whether the map's unit is the metre (e.g. metric initialisation).
  bool metric_scale = false;
  // Where the map came from (free text: "colmap-text:/path", "synth seed=1").
  std::string source;
};

class Map {
 public:
  // --- Lookup. Each throws NotFoundError naming the id when it is absent.
  const Camera& camera(camera_t id) const;
  Camera& camera(camera_t id);
  const Keyframe& keyframe(keyframe_t id) const;
  Keyframe& keyframe(keyframe_t id);
  const Point3D& point(point3D_t id) const;
  Point3D& point(point3D_t id);

  bool HasCamera(camera_t id) const { return cameras_.count(id) > 0; }
  bool HasKeyframe(keyframe_t id) const { return keyframes_.count(id) > 0; }
  bool HasPoint(point3D_t id) const { return points_.count(id) > 0; }

  const std::map<camera_t, Camera>& cameras() const { return cameras_; }
  const std::map<keyframe_t, Keyframe>& keyframes() const { return keyframes_; }
  const std::map<point3D_t, Point3D>& points() const { return points_; }
  // Mutable access for bulk edits (readers, BA). The caller keeps the
  // invariants; call Validate() afterwards when in doubt.
  std::map<camera_t, Camera>& mutable_cameras() { return cameras_; }
  std::map<keyframe_t, Keyframe>& mutable_keyframes() { return keyframes_; }
  std::map<point3D_t, Point3D>& mutable_points() { return points_; }

  MapMetadata& metadata() { return metadata_; }
  const MapMetadata& metadata() const { return metadata_; }

  // --- Growth (online SLAM uses these keyframe by keyframe).
  // Each throws InputError on a duplicate id or a dangling reference.
  void AddCamera(Camera camera);
  void AddKeyframe(Keyframe keyframe);
  // Adds a point with an empty track; assigns the next free id if
  // point.id == kInvalidPoint3DId. Returns the id.
  point3D_t AddPoint(Point3D point);
  // Links feature (keyframe_id, feature_idx) to point `point_id`.
  void AddObservation(point3D_t point_id, const TrackElement& element);
  // Unlinks one observation; the point stays even if its track gets short.
  void DeleteObservation(const TrackElement& element);
  // Removes a point and unlinks its features.
  void DeletePoint(point3D_t point_id);
  // Removes a keyframe and its observations from every track.
  void DeleteKeyframe(keyframe_t id);

  // --- Statistics.
  size_t NumObservations() const;
  size_t NumUnmappedFeatures() const;
  size_t NumFeatures() const;
  point3D_t NextPointId() const;
  keyframe_t NextKeyframeId() const;

  // Checks all invariants and value domains (finite numbers, unit
  // quaternions to 1e-6 after normalisation is possible, valid cameras).
  // Throws InputError(source, record, field, ...) naming the first offence;
  // `source` is used as the error's source (usually the file path).
  void Validate(const std::string& source = "") const;

  // Recomputes every point's mean reprojection error from its track.
  void UpdateReprojectionErrors();
  // Reprojection error (px) of one observation; nullopt if the point is
  // behind the camera.
  std::optional<double> ReprojectionError(const Point3D& point,
                                          const TrackElement& element) const;

 private:
  std::map<camera_t, Camera> cameras_;
  std::map<keyframe_t, Keyframe> keyframes_;
  std::map<point3D_t, Point3D> points_;
  MapMetadata metadata_;
};

}  // namespace amloc
