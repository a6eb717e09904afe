// amloc.Map: reading and writing every format, the map as numpy arrays and
// back, the synthetic room, pose files and pose conversions.
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "amloc/core/error.h"
#include "amloc/map/map_io.h"
#include "amloc/map/map_stats.h"
#include "amloc/map/pose_io.h"
#include "amloc/map/synthetic.h"
#include "common.h"

namespace amloc::python {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* const kArrays = "arrays";

template <typename T>
py::array_t<T> Array(std::vector<py::ssize_t> shape) {
  return py::array_t<T>(shape);
}

py::dict CameraDict(const Camera& c) {
  py::dict d;
  d["id"] = c.id;
  d["model"] = CameraModelName(c.model);
  d["width"] = c.width;
  d["height"] = c.height;
  d["params"] = c.params;
  return d;
}

Camera CameraFromDict(const py::handle& obj) {
  if (!py::isinstance<py::dict>(obj)) {
    throw InputError(kArrays, "", "cameras", "each camera must be a dict with id, model, "
                                             "width, height, params");
  }
  const py::dict d = py::reinterpret_borrow<py::dict>(obj);
  for (const char* key : {"id", "model", "width", "height", "params"}) {
    if (!d.contains(key)) {
      throw InputError(kArrays, "", "cameras", std::string("camera without '") + key + "'");
    }
  }
  Camera c;
  c.id = d["id"].cast<camera_t>();
  const std::string model = d["model"].cast<std::string>();
  const auto id = CameraModelFromName(model);
  if (!id) {
    throw InputError(kArrays, "camera " + std::to_string(c.id), "model",
                     "unknown camera model '" + model + "'");
  }
  c.model = *id;
  c.width = d["width"].cast<int>();
  c.height = d["height"].cast<int>();
  c.params = d["params"].cast<std::vector<double>>();
  return c;
}

py::dict MapToArrays(const Map& map) {
  py::dict d;
  py::list cameras;
  for (const auto& [id, c] : map.cameras()) cameras.append(CameraDict(c));
  d["cameras"] = cameras;

  const auto K = static_cast<py::ssize_t>(map.keyframes().size());
  auto kf_ids = Array<uint32_t>({K});
  auto kf_cams = Array<uint32_t>({K});
  auto kf_pose = Array<double>({K, 7});
  auto kf_ts = Array<int64_t>({K});
  auto kf_has_ts = Array<bool>({K});
  auto kf_cov = Array<double>({K, 6, 6});
  py::list kf_names;
  size_t F = 0;
  for (const auto& [id, kf] : map.keyframes()) F += kf.features.size();
  const auto Fs = static_cast<py::ssize_t>(F);
  auto f_kf = Array<uint32_t>({Fs});
  auto f_xy = Array<double>({Fs, 2});
  auto f_level = Array<uint8_t>({Fs});
  auto f_scale = Array<float>({Fs});
  auto f_orient = Array<float>({Fs});
  auto f_point = Array<int64_t>({Fs});
  {
    auto ids = kf_ids.mutable_unchecked<1>();
    auto cams = kf_cams.mutable_unchecked<1>();
    auto pose = kf_pose.mutable_unchecked<2>();
    auto ts = kf_ts.mutable_unchecked<1>();
    auto has_ts = kf_has_ts.mutable_unchecked<1>();
    auto cov = kf_cov.mutable_unchecked<3>();
    auto fk = f_kf.mutable_unchecked<1>();
    auto fxy = f_xy.mutable_unchecked<2>();
    auto fl = f_level.mutable_unchecked<1>();
    auto fs = f_scale.mutable_unchecked<1>();
    auto fo = f_orient.mutable_unchecked<1>();
    auto fp = f_point.mutable_unchecked<1>();
    py::ssize_t i = 0, j = 0;
    for (const auto& [id, kf] : map.keyframes()) {
      ids(i) = kf.id;
      cams(i) = kf.camera_id;
      const Rigid3d& p = kf.cam_from_world;
      const double v[7] = {p.translation.x(), p.translation.y(), p.translation.z(),
                           p.rotation.w(),    p.rotation.x(),    p.rotation.y(),
                           p.rotation.z()};
      for (int k = 0; k < 7; ++k) pose(i, k) = v[k];
      ts(i) = kf.timestamp_ns.value_or(0);
      has_ts(i) = kf.timestamp_ns.has_value();
      for (int r = 0; r < 6; ++r) {
        for (int c = 0; c < 6; ++c) {
          cov(i, r, c) = kf.pose_covariance ? (*kf.pose_covariance)(r, c) : kNaN;
        }
      }
      kf_names.append(kf.name);
      for (const Feature& f : kf.features) {
        fk(j) = kf.id;
        fxy(j, 0) = f.xy.x();
        fxy(j, 1) = f.xy.y();
        fl(j) = f.level;
        fs(j) = f.scale ? *f.scale : std::numeric_limits<float>::quiet_NaN();
        fo(j) = f.orientation ? *f.orientation : std::numeric_limits<float>::quiet_NaN();
        if (!f.IsMapped()) {
          fp(j) = -1;
        } else if (f.point3D_id > static_cast<point3D_t>(std::numeric_limits<int64_t>::max())) {
          throw InputError("map", "keyframe " + std::to_string(kf.id), "point3D_id",
                           "point id " + std::to_string(f.point3D_id) +
                               " does not fit feature_point_ids (int64)");
        } else {
          fp(j) = static_cast<int64_t>(f.point3D_id);
        }
        ++j;
      }
      ++i;
    }
  }
  d["keyframe_ids"] = kf_ids;
  d["keyframe_camera_ids"] = kf_cams;
  d["keyframe_cam_from_world"] = kf_pose;
  d["keyframe_timestamps_ns"] = kf_ts;
  d["keyframe_has_timestamp"] = kf_has_ts;
  d["keyframe_names"] = kf_names;
  d["keyframe_pose_covariances"] = kf_cov;
  d["feature_keyframe_ids"] = f_kf;
  d["feature_xy"] = f_xy;
  d["feature_levels"] = f_level;
  d["feature_scales"] = f_scale;
  d["feature_orientations"] = f_orient;
  d["feature_point_ids"] = f_point;

  const auto P = static_cast<py::ssize_t>(map.points().size());
  auto p_ids = Array<uint64_t>({P});
  auto p_xyz = Array<double>({P, 3});
  auto p_rgb = Array<uint8_t>({P, 3});
  auto p_err = Array<double>({P});
  auto p_cov = Array<double>({P, 3, 3});
  size_t T = 0;
  for (const auto& [id, p] : map.points()) T += p.track.size();
  const auto Ts = static_cast<py::ssize_t>(T);
  auto t_point = Array<uint64_t>({Ts});
  auto t_kf = Array<uint32_t>({Ts});
  auto t_feat = Array<uint32_t>({Ts});
  {
    auto ids = p_ids.mutable_unchecked<1>();
    auto xyz = p_xyz.mutable_unchecked<2>();
    auto rgb = p_rgb.mutable_unchecked<2>();
    auto err = p_err.mutable_unchecked<1>();
    auto cov = p_cov.mutable_unchecked<3>();
    auto tp = t_point.mutable_unchecked<1>();
    auto tk = t_kf.mutable_unchecked<1>();
    auto tf = t_feat.mutable_unchecked<1>();
    py::ssize_t i = 0, j = 0;
    for (const auto& [id, p] : map.points()) {
      ids(i) = p.id;
      for (int k = 0; k < 3; ++k) {
        xyz(i, k) = p.xyz[k];
        rgb(i, k) = p.color[k];
        for (int c = 0; c < 3; ++c) cov(i, k, c) = p.covariance ? (*p.covariance)(k, c) : kNaN;
      }
      err(i) = p.error;
      for (const TrackElement& e : p.track) {
        tp(j) = p.id;
        tk(j) = e.keyframe_id;
        tf(j) = e.feature_idx;
        ++j;
      }
      ++i;
    }
  }
  d["point_ids"] = p_ids;
  d["point_xyz"] = p_xyz;
  d["point_colors"] = p_rgb;
  d["point_errors"] = p_err;
  d["point_covariances"] = p_cov;
  d["track_point_ids"] = t_point;
  d["track_keyframe_ids"] = t_kf;
  d["track_feature_indices"] = t_feat;
  const Eigen::Vector3d& up = map.metadata().up;
  d["up"] = py::array_t<double>(py::ssize_t{3}, up.data());
  d["metric_scale"] = map.metadata().metric_scale;
  d["source"] = map.metadata().source;
  return d;
}

// A typed C-contiguous view of d[key] with the given trailing shape; n
// receives the leading dimension. Missing optional keys give an empty array.
template <typename T>
py::array_t<T, py::array::c_style | py::array::forcecast> Field(
    const py::dict& d, const char* key, std::vector<py::ssize_t> trailing, bool required,
    py::ssize_t* n, bool* present = nullptr) {
  using A = py::array_t<T, py::array::c_style | py::array::forcecast>;
  if (!d.contains(key) || d[key].is_none()) {
    if (required) throw InputError(kArrays, "", key, "missing");
    if (present) *present = false;
    *n = 0;
    return A(std::vector<py::ssize_t>{0});
  }
  if (present) *present = true;
  A a = A::ensure(d[key]);
  if (!a) {
    PyErr_Clear();
    throw InputError(kArrays, "", key, "expected a numeric array");
  }
  bool ok = a.ndim() == static_cast<py::ssize_t>(trailing.size() + 1);
  for (size_t k = 0; ok && k < trailing.size(); ++k) ok = a.shape(k + 1) == trailing[k];
  if (!ok) {
    std::string want = "(N";
    for (auto t : trailing) want += ", " + std::to_string(t);
    want += trailing.empty() ? ",)" : ")";
    throw InputError(kArrays, "", key, "expected shape " + want);
  }
  *n = a.shape(0);
  return a;
}

void CheckLength(const char* key, py::ssize_t n, py::ssize_t expected, const char* of) {
  if (n != expected) {
    throw InputError(kArrays, "", key,
                     "has " + std::to_string(n) + " rows, expected " + std::to_string(expected) +
                         " (one per " + of + ")");
  }
}

Map MapFromArrays(const py::dict& d, bool validate) {
  Map map;
  if (!d.contains("cameras")) throw InputError(kArrays, "", "cameras", "missing");
  for (const py::handle c : d["cameras"]) {
    Camera cam = CameraFromDict(c);
    std::string field;
    const std::string why = cam.Check(&field);
    if (!why.empty()) {
      throw InputError(kArrays, "camera " + std::to_string(cam.id), field, why);
    }
    map.AddCamera(std::move(cam));
  }
  py::ssize_t K = 0, n = 0;
  bool has = false;
  const auto kf_ids = Field<uint32_t>(d, "keyframe_ids", {}, true, &K);
  const auto kf_cams = Field<uint32_t>(d, "keyframe_camera_ids", {}, true, &n);
  CheckLength("keyframe_camera_ids", n, K, "keyframe");
  bool pose_is_world = false;
  bool has_cfw = false;
  auto kf_pose = Field<double>(d, "keyframe_cam_from_world", {7}, false, &n, &has_cfw);
  if (!has_cfw) {
    kf_pose = Field<double>(d, "keyframe_world_from_cam", {7}, false, &n, &pose_is_world);
    if (!pose_is_world) {
      throw InputError(kArrays, "", "keyframe_cam_from_world",
                       "missing (give keyframe_cam_from_world or keyframe_world_from_cam)");
    }
  }
  CheckLength(pose_is_world ? "keyframe_world_from_cam" : "keyframe_cam_from_world", n, K,
              "keyframe");
  const auto kf_ts = Field<int64_t>(d, "keyframe_timestamps_ns", {}, false, &n, &has);
  if (has) CheckLength("keyframe_timestamps_ns", n, K, "keyframe");
  const bool has_ts_values = has;
  const auto kf_has_ts = Field<bool>(d, "keyframe_has_timestamp", {}, false, &n, &has);
  if (has) CheckLength("keyframe_has_timestamp", n, K, "keyframe");
  const bool has_ts_mask = has;
  const auto kf_cov = Field<double>(d, "keyframe_pose_covariances", {6, 6}, false, &n, &has);
  if (has) CheckLength("keyframe_pose_covariances", n, K, "keyframe");
  const bool has_kf_cov = has;
  std::vector<std::string> names;
  if (d.contains("keyframe_names") && !d["keyframe_names"].is_none()) {
    names = d["keyframe_names"].cast<std::vector<std::string>>();
    CheckLength("keyframe_names", static_cast<py::ssize_t>(names.size()), K, "keyframe");
  }
  for (py::ssize_t i = 0; i < K; ++i) {
    Keyframe kf;
    kf.id = kf_ids.at(i);
    kf.camera_id = kf_cams.at(i);
    const std::string record = "keyframe " + std::to_string(kf.id);
    const double* r = kf_pose.data() + 7 * i;
    const Eigen::Quaterniond q = CheckedQuaternion(r[3], r[4], r[5], r[6], kArrays, record);
    Rigid3d pose(q, Eigen::Vector3d(r[0], r[1], r[2]));
    kf.cam_from_world = pose_is_world ? pose.Inverse() : pose;
    if (has_ts_values && (!has_ts_mask || kf_has_ts.at(i))) kf.timestamp_ns = kf_ts.at(i);
    if (!names.empty()) kf.name = names[i];
    if (has_kf_cov) {
      const double* c = kf_cov.data() + 36 * i;
      if (!std::isnan(c[0])) {
        Matrix6d m;
        for (int a = 0; a < 6; ++a) {
          for (int b = 0; b < 6; ++b) m(a, b) = c[6 * a + b];
        }
        kf.pose_covariance = m;
      }
    }
    if (map.HasKeyframe(kf.id)) {
      throw InputError(kArrays, record, "keyframe_ids", "duplicate keyframe id");
    }
    if (!map.HasCamera(kf.camera_id)) {
      throw InputError(kArrays, record, "keyframe_camera_ids",
                       "camera " + std::to_string(kf.camera_id) + " does not exist");
    }
    map.mutable_keyframes().emplace(kf.id, std::move(kf));
  }

  py::ssize_t F = 0;
  const auto f_kf = Field<uint32_t>(d, "feature_keyframe_ids", {}, false, &F);
  const auto f_xy = Field<double>(d, "feature_xy", {2}, F > 0, &n);
  if (F > 0) CheckLength("feature_xy", n, F, "feature");
  const auto f_level = Field<uint8_t>(d, "feature_levels", {}, false, &n, &has);
  if (has) CheckLength("feature_levels", n, F, "feature");
  const bool has_levels = has;
  const auto f_scale = Field<float>(d, "feature_scales", {}, false, &n, &has);
  if (has) CheckLength("feature_scales", n, F, "feature");
  const bool has_scales = has;
  const auto f_orient = Field<float>(d, "feature_orientations", {}, false, &n, &has);
  if (has) CheckLength("feature_orientations", n, F, "feature");
  const bool has_orient = has;
  const auto f_point = Field<int64_t>(d, "feature_point_ids", {}, false, &n, &has);
  if (has) CheckLength("feature_point_ids", n, F, "feature");
  const bool has_fpoint = has;
  for (py::ssize_t j = 0; j < F; ++j) {
    const keyframe_t kid = f_kf.at(j);
    auto it = map.mutable_keyframes().find(kid);
    if (it == map.mutable_keyframes().end()) {
      throw InputError(kArrays, "feature " + std::to_string(j), "feature_keyframe_ids",
                       "keyframe " + std::to_string(kid) + " does not exist");
    }
    Feature f;
    f.xy = Eigen::Vector2d(f_xy.at(j, 0), f_xy.at(j, 1));
    if (has_levels) f.level = f_level.at(j);
    if (has_scales && !std::isnan(f_scale.at(j))) f.scale = f_scale.at(j);
    if (has_orient && !std::isnan(f_orient.at(j))) f.orientation = f_orient.at(j);
    if (has_fpoint && f_point.at(j) >= 0) f.point3D_id = static_cast<point3D_t>(f_point.at(j));
    it->second.features.push_back(f);
  }

  py::ssize_t P = 0;
  const auto p_ids = Field<uint64_t>(d, "point_ids", {}, true, &P);
  const auto p_xyz = Field<double>(d, "point_xyz", {3}, true, &n);
  CheckLength("point_xyz", n, P, "point");
  const auto p_rgb = Field<uint8_t>(d, "point_colors", {3}, false, &n, &has);
  if (has) CheckLength("point_colors", n, P, "point");
  const bool has_rgb = has;
  const auto p_err = Field<double>(d, "point_errors", {}, false, &n, &has);
  if (has) CheckLength("point_errors", n, P, "point");
  const bool has_err = has;
  const auto p_cov = Field<double>(d, "point_covariances", {3, 3}, false, &n, &has);
  if (has) CheckLength("point_covariances", n, P, "point");
  const bool has_pcov = has;
  for (py::ssize_t i = 0; i < P; ++i) {
    Point3D p;
    p.id = p_ids.at(i);
    if (p.id == kInvalidPoint3DId) {
      throw InputError(kArrays, "point " + std::to_string(i), "point_ids",
                       "the id 2^64-1 is reserved for 'no point'");
    }
    p.xyz = Eigen::Vector3d(p_xyz.at(i, 0), p_xyz.at(i, 1), p_xyz.at(i, 2));
    if (has_rgb) {
      for (int k = 0; k < 3; ++k) p.color[k] = p_rgb.at(i, k);
    }
    if (has_err) p.error = p_err.at(i);
    if (has_pcov && !std::isnan(p_cov.at(i, 0, 0))) {
      Eigen::Matrix3d c;
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) c(a, b) = p_cov.at(i, a, b);
      }
      p.covariance = c;
    }
    if (map.HasPoint(p.id)) {
      throw InputError(kArrays, "point " + std::to_string(p.id), "point_ids", "duplicate point id");
    }
    map.mutable_points().emplace(p.id, std::move(p));
  }

  py::ssize_t T = 0;
  bool has_tracks = false;
  const auto t_point = Field<uint64_t>(d, "track_point_ids", {}, false, &T, &has_tracks);
  if (has_tracks) {
    const auto t_kf = Field<uint32_t>(d, "track_keyframe_ids", {}, true, &n);
    CheckLength("track_keyframe_ids", n, T, "track element");
    const auto t_feat = Field<uint32_t>(d, "track_feature_indices", {}, true, &n);
    CheckLength("track_feature_indices", n, T, "track element");
    for (py::ssize_t j = 0; j < T; ++j) {
      auto it = map.mutable_points().find(t_point.at(j));
      if (it == map.mutable_points().end()) {
        throw InputError(kArrays, "track element " + std::to_string(j), "track_point_ids",
                         "point " + std::to_string(t_point.at(j)) + " does not exist");
      }
      it->second.track.push_back(TrackElement{t_kf.at(j), t_feat.at(j)});
    }
  } else {
    // Tracks from the features' point ids (keyframe id order, index order).
    for (const auto& [kid, kf] : map.keyframes()) {
      for (size_t fi = 0; fi < kf.features.size(); ++fi) {
        const point3D_t pid = kf.features[fi].point3D_id;
        if (pid == kInvalidPoint3DId) continue;
        auto it = map.mutable_points().find(pid);
        if (it == map.mutable_points().end()) {
          throw InputError(kArrays, "keyframe " + std::to_string(kid), "feature_point_ids",
                           "feature " + std::to_string(fi) + " observes point " +
                               std::to_string(pid) + ", which does not exist");
        }
        it->second.track.push_back(TrackElement{kid, static_cast<feature_t>(fi)});
      }
    }
  }
  if (d.contains("up") && !d["up"].is_none()) {
    const auto up = d["up"].cast<std::vector<double>>();
    if (up.size() != 3) throw InputError(kArrays, "", "up", "expected 3 values");
    map.metadata().up = Eigen::Vector3d(up[0], up[1], up[2]);
  }
  if (d.contains("metric_scale")) map.metadata().metric_scale = d["metric_scale"].cast<bool>();
  if (d.contains("source")) map.metadata().source = d["source"].cast<std::string>();
  if (validate) map.Validate(kArrays);
  return map;
}

py::dict StatsDict(const MapStats& s) {
  py::dict d;
  d["num_cameras"] = s.num_cameras;
  d["num_keyframes"] = s.num_keyframes;
  d["num_points"] = s.num_points;
  d["num_observations"] = s.num_observations;
  d["num_unmapped_features"] = s.num_unmapped_features;
  d["bbox_min"] = std::vector<double>(s.bbox_min.data(), s.bbox_min.data() + 3);
  d["bbox_max"] = std::vector<double>(s.bbox_max.data(), s.bbox_max.data() + 3);
  d["mean_track_length"] = s.mean_track_length;
  d["reprojection_rmse_px"] = s.reprojection_rmse_px;
  d["reprojection_median_px"] = s.reprojection_median_px;
  d["reprojection_max_px"] = s.reprojection_max_px;
  d["num_behind"] = s.num_behind;
  return d;
}

std::string NativeBytes(const Map& map) {
  std::ostringstream out(std::ios::binary);
  WriteNativeMap(map, out);
  return out.str();
}

Map FromNativeBytes(const py::bytes& data, const std::string& source) {
  std::istringstream in(std::string(data), std::ios::binary);
  return ReadNativeMap(in, source);
}

Eigen::Vector3d RoomFromObject(const py::handle& obj) {
  std::vector<double> v;
  if (py::isinstance<py::str>(obj)) {
    const std::string text = obj.cast<std::string>();
    std::stringstream ss(text);
    std::string item;
    while (std::getline(ss, item, ',')) {
      try {
        size_t used = 0;
        v.push_back(std::stod(item, &used));
        if (used != item.size()) v.clear(), v.push_back(0), v.push_back(0);
      } catch (const std::exception&) {
        v.clear();
        break;
      }
    }
    if (v.size() != 3) {
      throw InputError("--room", "", "",
                       "expected X,Y,Z (three sizes in metres), got '" + text + "'");
    }
  } else {
    v = obj.cast<std::vector<double>>();
    if (v.size() != 3) throw InputError("--room", "", "", "expected X,Y,Z (three sizes in metres)");
  }
  const Eigen::Vector3d r(v[0], v[1], v[2]);
  if (!(r.minCoeff() > 0)) throw InputError("--room", "", "", "sizes must be positive");
  return r;
}

}  // namespace

void BindMap(py::module_& m) {
  py::class_<Map> map(m, "Map",
                      "A sparse SLAM/SfM map: cameras, keyframes (cam_from_world poses, 2D "
                      "features with pyramid levels), 3D points with tracks. Read one with "
                      "amloc.read_map, build one with Map.from_arrays or amloc.synth_room.");
  map.def(py::init<>(), "An empty map.")
      .def_property_readonly("num_cameras", [](const Map& m) { return m.cameras().size(); })
      .def_property_readonly("num_keyframes", [](const Map& m) { return m.keyframes().size(); })
      .def_property_readonly("num_points", [](const Map& m) { return m.points().size(); })
      .def_property_readonly("num_observations", &Map::NumObservations)
      .def_property_readonly("num_features", &Map::NumFeatures)
      .def_property_readonly("num_unmapped_features", &Map::NumUnmappedFeatures)
      .def_property(
          "up",
          [](const Map& m) {
            const Eigen::Vector3d& u = m.metadata().up;
            return py::array_t<double>(py::ssize_t{3}, u.data());
          },
          [](Map& m, const std::vector<double>& u) {
            if (u.size() != 3) throw InputError("up", "", "", "expected 3 values");
            m.metadata().up = Eigen::Vector3d(u[0], u[1], u[2]);
          },
          "World up direction (unit vector, opposite of gravity).")
      .def_property(
          "metric_scale", [](const Map& m) { return m.metadata().metric_scale; },
          [](Map& m, bool v) { m.metadata().metric_scale = v; },
          "Whether the map's unit is the metre.")
      .def_property(
          "source", [](const Map& m) { return m.metadata().source; },
          [](Map& m, const std::string& v) { m.metadata().source = v; },
          "Where the map came from (free text).")
      .def_property_readonly(
          "cameras",
          [](const Map& m) {
            py::list out;
            for (const auto& [id, c] : m.cameras()) out.append(CameraDict(c));
            return out;
          },
          "The cameras as dicts {id, model, width, height, params} (COLMAP parameter order).")
      .def_property_readonly(
          "point_ids",
          [](const Map& m) {
            py::array_t<uint64_t> a(static_cast<py::ssize_t>(m.points().size()));
            auto r = a.mutable_unchecked<1>();
            py::ssize_t i = 0;
            for (const auto& [id, p] : m.points()) r(i++) = id;
            return a;
          },
          "Point ids in increasing order (uint64, (P,)).")
      .def_property_readonly(
          "point_xyz",
          [](const Map& m) {
            py::array_t<double> a({static_cast<py::ssize_t>(m.points().size()), py::ssize_t{3}});
            auto r = a.mutable_unchecked<2>();
            py::ssize_t i = 0;
            for (const auto& [id, p] : m.points()) {
              for (int k = 0; k < 3; ++k) r(i, k) = p.xyz[k];
              ++i;
            }
            return a;
          },
          "Point positions in the world, (P, 3), in point id order (a copy: the map is "
          "stored by id).")
      .def_property_readonly(
          "keyframe_ids",
          [](const Map& m) {
            py::array_t<uint32_t> a(static_cast<py::ssize_t>(m.keyframes().size()));
            auto r = a.mutable_unchecked<1>();
            py::ssize_t i = 0;
            for (const auto& [id, k] : m.keyframes()) r(i++) = id;
            return a;
          },
          "Keyframe ids in increasing order (uint32, (K,)).")
      .def(
          "keyframe_poses",
          [](const Map& m, bool world_from_cam) {
            std::vector<Rigid3d> poses;
            for (const auto& [id, k] : m.keyframes()) {
              poses.push_back(world_from_cam ? k.cam_from_world.Inverse() : k.cam_from_world);
            }
            return PosesToArray(poses);
          },
          py::arg("world_from_cam") = true,
          "Keyframe poses (K, 7) [tx, ty, tz, qw, qx, qy, qz], in keyframe id order: "
          "world_from_cam (the CLI's and the measures' input convention: camera centre and "
          "camera-to-world rotation) by default, or cam_from_world as stored in the map.")
      .def("to_arrays", &MapToArrays,
           "The whole map as a dict of numpy arrays (copies; the map is stored by id):\n"
           "  cameras                    list of {id, model, width, height, params}\n"
           "  keyframe_ids (K,) uint32, keyframe_camera_ids (K,) uint32,\n"
           "  keyframe_cam_from_world (K, 7) [tx,ty,tz,qw,qx,qy,qz] as stored,\n"
           "  keyframe_timestamps_ns (K,) int64 with keyframe_has_timestamp (K,) bool,\n"
           "  keyframe_names list, keyframe_pose_covariances (K, 6, 6) (NaN = none),\n"
           "  feature_keyframe_ids (F,) uint32 (features grouped by keyframe in index order),\n"
           "  feature_xy (F, 2) px, feature_levels (F,) uint8, feature_scales (F,) float32 and\n"
           "  feature_orientations (F,) float32 (NaN = unknown), feature_point_ids (F,) int64\n"
           "  (-1 = unmapped), point_ids (P,) uint64, point_xyz (P, 3), point_colors (P, 3)\n"
           "  uint8, point_errors (P,) px, point_covariances (P, 3, 3) (NaN = none),\n"
           "  track_point_ids / track_keyframe_ids / track_feature_indices (T,),\n"
           "  up (3,), metric_scale bool, source str.")
      .def_static("from_arrays", &MapFromArrays, py::arg("arrays"), py::arg("validate") = true,
                  "Builds a map from a dict laid out as to_arrays() returns it. Required: "
                  "cameras, keyframe_ids, keyframe_camera_ids, keyframe_cam_from_world (or "
                  "keyframe_world_from_cam), point_ids, point_xyz; without track_* arrays the "
                  "tracks come from feature_point_ids. Validated like a map file "
                  "(amloc.InputError naming 'arrays', the record and the field).")
      .def("validate", &Map::Validate, py::arg("source") = "",
           "Checks every invariant; raises amloc.InputError naming the first offence.")
      .def("stats",
           [](const Map& m) {
             MapStats s;
             {
               py::gil_scoped_release release;
               s = ComputeMapStats(m);
             }
             return StatsDict(s);
           },
           "Counts, bounding box, track length and reprojection statistics (amloc map info).")
      .def("copy", [](const Map& m) { return Map(m); }, "A deep copy.")
      .def("to_native_bytes", [](const Map& m) { return py::bytes(NativeBytes(m)); },
           "The map as a native .amap snapshot in memory.")
      .def_static("from_native_bytes", &FromNativeBytes, py::arg("data"),
                  py::arg("source") = "<bytes>", "Reads a native snapshot from bytes.")
      .def(py::pickle([](const Map& m) { return py::bytes(NativeBytes(m)); },
                      [](const py::bytes& b) { return FromNativeBytes(b, "<pickle>"); }))
      .def("__repr__", [](const Map& m) {
        return "<amloc.Map: " + std::to_string(m.cameras().size()) + " cameras, " +
               std::to_string(m.keyframes().size()) + " keyframes, " +
               std::to_string(m.points().size()) + " points, " +
               std::to_string(m.NumObservations()) + " observations>";
      });

  m.def("map_format_names", [] {
    return std::vector<std::string>{"native", "colmap-text", "colmap-bin", "bal"};
  });
  m.def(
      "detect_map_format",
      [](const py::object& path) { return MapFormatName(DetectMapFormat(PathString(path))); },
      py::arg("path"),
      "The format of an existing map path: native, colmap-text, colmap-bin or bal.");
  m.def(
      "read_map",
      [](const py::object& path) {
        const std::string p = PathString(path);
        py::gil_scoped_release release;
        return ReadMap(p);
      },
      py::arg("path"),
      "Reads a map in any format (detected as `amloc map info` does): a native .amap "
      "snapshot, a COLMAP text or binary model folder, or a BAL file. Raises "
      "amloc.InputError with the CLI's message on bad input.");
  m.def(
      "write_map",
      [](const Map& map, const py::object& path, const std::optional<std::string>& format) {
        const std::string p = PathString(path);
        py::gil_scoped_release release;
        WriteMap(map, p, OutputMapFormat(p, format));
      },
      py::arg("map"), py::arg("path"), py::arg("format") = py::none(),
      "Writes atomically. format: native, colmap-text or colmap-bin; None chooses as "
      "`amloc map convert` does (*.amap: native, no extension: COLMAP text folder).");

  m.def(
      "synth_room",
      [](uint64_t seed, const std::string& texture, const py::object& room, int keyframes,
         int64_t points, double pixel_noise, double point_noise, double pose_noise_t,
         double pose_noise_r, bool full_turn, bool truth, double sparse_density,
         double rich_density, double height, double baseline, double yaw_span,
         double yaw_offset) -> py::object {
        SynthOptions so;
        so.seed = seed;
        if (texture != "rich" && texture != "sparse") {
          throw InputError("--texture", "", "", "expected sparse or rich, got '" + texture + "'");
        }
        so.texture = texture == "sparse" ? TextureDensity::kSparse : TextureDensity::kRich;
        if (!room.is_none()) so.room_size = RoomFromObject(room);
        so.num_keyframes = keyframes;
        so.num_landmarks = points;
        so.pixel_noise = pixel_noise;
        so.point_noise = point_noise;
        so.pose_noise_translation = pose_noise_t;
        so.pose_noise_rotation = pose_noise_r;
        so.full_turn = full_turn;
        so.keep_truth = truth;
        so.sparse_density = sparse_density;
        so.rich_density = rich_density;
        so.height = height;
        so.baseline = baseline;
        so.yaw_span = yaw_span;
        so.yaw_offset = yaw_offset;
        const std::string why = so.Check();
        if (!why.empty()) throw InputError("amloc map synth", "", "", why);
        SynthScene scene;
        {
          py::gil_scoped_release release;
          scene = SynthesizeRoom(so);
        }
        if (truth) return py::make_tuple(std::move(scene.map), std::move(scene.truth));
        return py::cast(std::move(scene.map));
      },
      py::kw_only(), py::arg("seed") = 1, py::arg("texture") = "rich",
      py::arg("room") = py::none(), py::arg("keyframes") = 6, py::arg("points") = 0,
      py::arg("pixel_noise") = 0.0, py::arg("point_noise") = 0.0, py::arg("pose_noise_t") = 0.0,
      py::arg("pose_noise_r") = 0.0, py::arg("full_turn") = false, py::arg("truth") = false,
      py::arg("sparse_density") = 4.0, py::arg("rich_density") = 40.0, py::arg("height") = 1.2,
      py::arg("baseline") = 1.5, py::arg("yaw_span") = 1.0, py::arg("yaw_offset") = 0.0,
      "The seeded synthetic room of `amloc map synth` (same options, same map bit for bit). "
      "room: (X, Y, Z) metres or 'X,Y,Z' (default 8,6,3). With truth=True returns "
      "(map, truth), truth holding the exact geometry. sparse_density, rich_density "
      "(landmarks / m^2), height, baseline (m), yaw_span, yaw_offset (rad) are SynthOptions "
      "fields the CLI does not expose (the ablation's scene files set them).");

  m.def(
      "read_poses",
      [](const py::object& path) {
        const std::string p = PathString(path);
        const std::vector<PoseRecord> records = ReadPosesCsv(p);
        py::array_t<int64_t> ids(static_cast<py::ssize_t>(records.size()));
        std::vector<Rigid3d> poses;
        auto r = ids.mutable_unchecked<1>();
        for (size_t i = 0; i < records.size(); ++i) {
          r(i) = records[i].id;
          poses.push_back(records[i].world_from_cam);
        }
        return py::make_tuple(ids, PosesToArray(poses));
      },
      py::arg("path"),
      "Reads a pose CSV (header id,tx,ty,tz,qw,qx,qy,qz, world_from_cam) as (ids (N,) int64, "
      "poses (N, 7)).");
  m.def(
      "write_poses",
      [](const py::object& path, const py::object& poses, const py::object& ids) {
        const std::string p = PathString(path);
        const std::vector<Rigid3d> v = PosesFromObject(poses, "poses");
        const std::vector<int64_t> id = IdsFromObject(ids, v.size());
        std::vector<PoseRecord> records(v.size());
        for (size_t i = 0; i < v.size(); ++i) records[i] = PoseRecord{id[i], v[i]};
        WritePosesCsv(p, records);
      },
      py::arg("path"), py::arg("poses"), py::arg("ids") = py::none(),
      "Writes a pose CSV atomically (ids default to 0..N-1).");
  m.def(
      "parse_pose", [](const std::string& text) { return PoseToArray(ParsePoseString(text, "pose")); },
      py::arg("text"), "'tx,ty,tz,qw,qx,qy,qz' as a (7,) array.");
  m.def(
      "format_pose", [](const py::object& pose) { return FormatPoseString(PoseFromObject(pose, "pose")); },
      py::arg("pose"), "A pose as 'tx,ty,tz,qw,qx,qy,qz' (17 significant digits, the CLI's form).");
  m.def(
      "poses_to_matrices",
      [](const py::object& poses) {
        const std::vector<Rigid3d> v = PosesFromObject(poses, "poses");
        py::array_t<double> out({static_cast<py::ssize_t>(v.size()), py::ssize_t{4}, py::ssize_t{4}});
        auto r = out.mutable_unchecked<3>();
        for (size_t i = 0; i < v.size(); ++i) {
          const Eigen::Matrix<double, 3, 4> M = v[i].ToMatrix();
          for (int a = 0; a < 4; ++a) {
            for (int b = 0; b < 4; ++b) r(i, a, b) = a < 3 ? M(a, b) : (b == 3 ? 1.0 : 0.0);
          }
        }
        return out;
      },
      py::arg("poses"), "(N, 7) poses as (N, 4, 4) homogeneous matrices.");
  m.def(
      "matrices_to_poses",
      [](const py::object& poses) { return PosesToArray(PosesFromObject(poses, "poses")); },
      py::arg("matrices"), "(N, 4, 4) rigid matrices (or (N, 7) rows) as (N, 7) rows.");
  m.def(
      "invert_poses",
      [](const py::object& poses) {
        std::vector<Rigid3d> v = PosesFromObject(poses, "poses");
        for (Rigid3d& p : v) p = p.Inverse();
        return PosesToArray(v);
      },
      py::arg("poses"), "world_from_cam <-> cam_from_world, (N, 7) rows.");
  m.def(
      "look_at",
      [](const std::vector<double>& eye, const std::vector<double>& target,
         const std::vector<double>& up) {
        if (eye.size() != 3 || target.size() != 3 || up.size() != 3) {
          throw InputError("look_at", "", "", "eye, target and up take 3 values each");
        }
        const Rigid3d cam_from_world =
            LookAt(Eigen::Vector3d(eye[0], eye[1], eye[2]),
                   Eigen::Vector3d(target[0], target[1], target[2]),
                   Eigen::Vector3d(up[0], up[1], up[2]));
        return PoseToArray(cam_from_world.Inverse());
      },
      py::arg("eye"), py::arg("target"), py::arg("up") = std::vector<double>{0, 0, 1},
      "world_from_cam (7,) of a camera at `eye` looking at `target` with the image's up as "
      "close as possible to `up`.");
}

}  // namespace amloc::python
