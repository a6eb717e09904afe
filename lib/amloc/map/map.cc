#include "amloc/map/map.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "amloc/core/check.h"
#include "amloc/core/error.h"

namespace amloc {

size_t Keyframe::NumMappedFeatures() const {
  size_t n = 0;
  for (const Feature& f : features) n += f.IsMapped() ? 1 : 0;
  return n;
}

namespace {

template <typename M>
auto& Lookup(M& m, typename M::key_type id, const char* what) {
  auto it = m.find(id);
  if (it == m.end()) {
    throw NotFoundError("", "", "", std::string(what) + " " + std::to_string(id) +
                                        " does not exist");
  }
  return it->second;
}

}  // namespace

const Camera& Map::camera(camera_t id) const { return Lookup(cameras_, id, "camera"); }
Camera& Map::camera(camera_t id) { return Lookup(cameras_, id, "camera"); }
const Keyframe& Map::keyframe(keyframe_t id) const { return Lookup(keyframes_, id, "keyframe"); }
Keyframe& Map::keyframe(keyframe_t id) { return Lookup(keyframes_, id, "keyframe"); }
const Point3D& Map::point(point3D_t id) const { return Lookup(points_, id, "point"); }
Point3D& Map::point(point3D_t id) { return Lookup(points_, id, "point"); }

void Map::AddCamera(Camera camera) {
  const camera_t id = camera.id;
  if (id == kInvalidCameraId) throw InputError("", "camera", "id", "invalid camera id");
  if (!cameras_.emplace(id, std::move(camera)).second) {
    throw InputError("", "camera " + std::to_string(id), "id", "duplicate camera id");
  }
}

void Map::AddKeyframe(Keyframe keyframe) {
  const keyframe_t id = keyframe.id;
  if (id == kInvalidKeyframeId) throw InputError("", "keyframe", "id", "invalid keyframe id");
  if (!HasCamera(keyframe.camera_id)) {
    throw InputError("", "keyframe " + std::to_string(id), "camera_id",
                     "camera " + std::to_string(keyframe.camera_id) + " does not exist");
  }
  for (Feature& f : keyframe.features) f.point3D_id = kInvalidPoint3DId;
  if (!keyframes_.emplace(id, std::move(keyframe)).second) {
    throw InputError("", "keyframe " + std::to_string(id), "id", "duplicate keyframe id");
  }
}

point3D_t Map::AddPoint(Point3D point) {
  if (point.id == kInvalidPoint3DId) point.id = NextPointId();
  const point3D_t id = point.id;
  point.track.clear();
  // Points usually arrive in increasing id order: hint at the end.
  const size_t before = points_.size();
  points_.emplace_hint(points_.end(), id, std::move(point));
  if (points_.size() == before) {
    throw InputError("", "point " + std::to_string(id), "id", "duplicate point id");
  }
  return id;
}

void Map::AddObservation(point3D_t point_id, const TrackElement& e) {
  Point3D& p = point(point_id);
  Keyframe& kf = keyframe(e.keyframe_id);
  if (e.feature_idx >= kf.features.size()) {
    throw InputError("", "point " + std::to_string(point_id), "track",
                     "feature index " + std::to_string(e.feature_idx) +
                         " out of range for keyframe " + std::to_string(e.keyframe_id));
  }
  Feature& f = kf.features[e.feature_idx];
  if (f.point3D_id != kInvalidPoint3DId) {
    throw InputError("", "point " + std::to_string(point_id), "track",
                     "feature " + std::to_string(e.feature_idx) + " of keyframe " +
                         std::to_string(e.keyframe_id) + " already observes point " +
                         std::to_string(f.point3D_id));
  }
  f.point3D_id = point_id;
  p.track.push_back(e);
}

void Map::DeleteObservation(const TrackElement& e) {
  Keyframe& kf = keyframe(e.keyframe_id);
  THROW_CHECK_LT(e.feature_idx, kf.features.size());
  Feature& f = kf.features[e.feature_idx];
  if (f.point3D_id == kInvalidPoint3DId) return;
  Point3D& p = point(f.point3D_id);
  p.track.erase(std::remove(p.track.begin(), p.track.end(), e), p.track.end());
  f.point3D_id = kInvalidPoint3DId;
}

void Map::DeletePoint(point3D_t point_id) {
  Point3D& p = point(point_id);
  for (const TrackElement& e : p.track) {
    auto it = keyframes_.find(e.keyframe_id);
    if (it != keyframes_.end() && e.feature_idx < it->second.features.size()) {
      it->second.features[e.feature_idx].point3D_id = kInvalidPoint3DId;
    }
  }
  points_.erase(point_id);
}

void Map::DeleteKeyframe(keyframe_t id) {
  Keyframe& kf = keyframe(id);
  for (size_t i = 0; i < kf.features.size(); ++i) {
    if (kf.features[i].IsMapped()) {
      DeleteObservation({id, static_cast<feature_t>(i)});
    }
  }
  keyframes_.erase(id);
}

size_t Map::NumObservations() const {
  size_t n = 0;
  for (const auto& [id, p] : points_) n += p.track.size();
  return n;
}

size_t Map::NumFeatures() const {
  size_t n = 0;
  for (const auto& [id, kf] : keyframes_) n += kf.features.size();
  return n;
}

size_t Map::NumUnmappedFeatures() const {
  size_t n = 0;
  for (const auto& [id, kf] : keyframes_) n += kf.features.size() - kf.NumMappedFeatures();
  return n;
}

point3D_t Map::NextPointId() const {
  return points_.empty() ? 1 : points_.rbegin()->first + 1;
}

keyframe_t Map::NextKeyframeId() const {
  return keyframes_.empty() ? 1 : keyframes_.rbegin()->first + 1;
}

namespace {

void CheckFinite(const std::string& src, const std::string& rec, const std::string& field,
                 double v) {
  if (!std::isfinite(v)) throw InputError(src, rec, field, "not a finite number");
}

}  // namespace

void Map::Validate(const std::string& src) const {
  for (const auto& [id, cam] : cameras_) {
    const std::string rec = "camera " + std::to_string(id);
    if (cam.id != id) throw InputError(src, rec, "id", "id does not match its key");
    std::string field;
    const std::string why = cam.Check(&field);
    if (!why.empty()) throw InputError(src, rec, field, why);
  }
  for (const auto& [id, kf] : keyframes_) {
    const std::string rec = "keyframe " + std::to_string(id);
    if (kf.id != id) throw InputError(src, rec, "id", "id does not match its key");
    if (!HasCamera(kf.camera_id)) {
      throw InputError(src, rec, "camera_id",
                       "camera " + std::to_string(kf.camera_id) + " does not exist");
    }
    const auto& q = kf.cam_from_world.rotation;
    for (int k = 0; k < 4; ++k) CheckFinite(src, rec, "rotation", q.coeffs()[k]);
    for (int k = 0; k < 3; ++k) CheckFinite(src, rec, "translation", kf.cam_from_world.translation[k]);
    if (std::abs(q.norm() - 1.0) > 1e-6) {
      throw InputError(src, rec, "rotation", "quaternion is not unit length (norm " +
                                                 std::to_string(q.norm()) + ")");
    }
    if (kf.pose_covariance && !kf.pose_covariance->allFinite()) {
      throw InputError(src, rec, "pose_covariance", "not finite");
    }
    for (size_t i = 0; i < kf.features.size(); ++i) {
      const Feature& f = kf.features[i];
      const std::string frec = rec + " feature " + std::to_string(i);
      CheckFinite(src, frec, "x", f.xy.x());
      CheckFinite(src, frec, "y", f.xy.y());
      if (f.scale) CheckFinite(src, frec, "scale", *f.scale);
      if (f.orientation) CheckFinite(src, frec, "orientation", *f.orientation);
      if (f.IsMapped()) {
        auto it = points_.find(f.point3D_id);
        if (it == points_.end()) {
          throw InputError(src, frec, "point3D_id",
                           "point " + std::to_string(f.point3D_id) + " does not exist");
        }
        const auto& track = it->second.track;
        const TrackElement e{id, static_cast<feature_t>(i)};
        if (std::find(track.begin(), track.end(), e) == track.end()) {
          throw InputError(src, frec, "point3D_id",
                           "point " + std::to_string(f.point3D_id) +
                               " does not list this feature in its track");
        }
      }
    }
  }
  for (const auto& [id, p] : points_) {
    const std::string rec = "point " + std::to_string(id);
    if (p.id != id) throw InputError(src, rec, "id", "id does not match its key");
    for (int k = 0; k < 3; ++k) CheckFinite(src, rec, "xyz", p.xyz[k]);
    CheckFinite(src, rec, "error", p.error);
    if (p.covariance && !p.covariance->allFinite()) {
      throw InputError(src, rec, "covariance", "not finite");
    }
    std::set<std::pair<keyframe_t, feature_t>> seen;
    for (const TrackElement& e : p.track) {
      auto it = keyframes_.find(e.keyframe_id);
      if (it == keyframes_.end()) {
        throw InputError(src, rec, "track",
                         "keyframe " + std::to_string(e.keyframe_id) + " does not exist");
      }
      if (e.feature_idx >= it->second.features.size()) {
        throw InputError(src, rec, "track",
                         "feature index " + std::to_string(e.feature_idx) +
                             " out of range for keyframe " + std::to_string(e.keyframe_id) +
                             " (" + std::to_string(it->second.features.size()) + " features)");
      }
      if (it->second.features[e.feature_idx].point3D_id != id) {
        throw InputError(src, rec, "track",
                         "feature " + std::to_string(e.feature_idx) + " of keyframe " +
                             std::to_string(e.keyframe_id) + " does not observe this point");
      }
      if (!seen.insert({e.keyframe_id, e.feature_idx}).second) {
        throw InputError(src, rec, "track", "duplicate track element");
      }
    }
  }
}

std::optional<double> Map::ReprojectionError(const Point3D& p, const TrackElement& e) const {
  const Keyframe& kf = keyframe(e.keyframe_id);
  const Camera& cam = camera(kf.camera_id);
  const auto px = cam.Project(kf.cam_from_world * p.xyz);
  if (!px) return std::nullopt;
  return (*px - kf.features.at(e.feature_idx).xy).norm();
}

void Map::UpdateReprojectionErrors() {
  for (auto& [id, p] : points_) {
    double sum = 0;
    size_t n = 0;
    for (const TrackElement& e : p.track) {
      const auto err = ReprojectionError(p, e);
      if (err) {
        sum += *err;
        ++n;
      }
    }
    p.error = n > 0 ? sum / n : 0.0;
  }
}

}  // namespace amloc
