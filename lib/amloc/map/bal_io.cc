// Bundle Adjustment in the Large (BAL) import.
//
// File: "num_cameras num_points num_observations", then num_observations
// lines "camera_index point_index x y", then 9 numbers per camera
// (angle-axis r (3), t (3), f, k1, k2), then 3 numbers per point (X).
//
// BAL's camera model: P = R X + t, p = -P / P.z, p' = f (1 + k1 |p|^2 +
// k2 |p|^4) p, observations (x, y) relative to the image centre with y up.
//
// Our model: camera looks along +z, x right, y down, pixel = f (1 + k1 r^2 +
// k2 r^4) (u, v) + (cx, cy) with (u, v) = (x/z, y/z) of the point in the
// camera (RADIAL). With F = diag(1, -1, -1) (a rotation by pi about x):
//   cam_from_world = F [R | t]            (P' = F P)
//   (u, v) = (P'x / P'z, P'y / P'z) = (-Px / Pz, Py / Pz) = (p_x, -p_y)
// so r^2 = |p|^2 and our projection is (p'_x + cx, -p'_y + cy). Storing the
// feature at (x + cx, -y + cy) makes our pixel residual (p'_x - x, -(p'_y - y)),
// i.e. BAL's residual with the y component negated: the same norm, the same
// least-squares cost. "In front" agrees too: P'z = -Pz > 0 iff BAL's Pz < 0.
// cx = W / 2, cy = H / 2 with W = 2 ceil(max |x|) + 2, H = 2 ceil(max |y|) + 2
// over the camera's observations, so every feature lies inside [0, W) x [0, H).
//
// Ids: keyframe i and camera i are BAL camera i; point j is BAL point j.
// Features of keyframe i are its observations in file order; track order is
// file order. Duplicate (camera, point) observations: the first is kept, later
// ones are dropped (logged). Points without observations are dropped (logged).
// Each point's error is its mean reprojection error recomputed from the
// geometry; colour is 0; metadata: source "bal:<path>", not metric, up +z
// (BAL says nothing about gravity).
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/map/map_io.h"

namespace amloc {

namespace {

class Tokenizer {
 public:
  Tokenizer(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  // Next whitespace-separated token; empty at the end of the text.
  std::string_view Next() {
    while (pos_ < text_.size() && IsSpace(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    token_line_ = line_;
    const size_t start = pos_;
    while (pos_ < text_.size() && !IsSpace(text_[pos_])) ++pos_;
    return text_.substr(start, pos_ - start);
  }
  [[noreturn]] void Fail(const std::string& field, const std::string& message) const {
    throw InputError(source_, "line " + std::to_string(token_line_), field, message);
  }
  template <typename Field>
  double Double(const Field& field) {
    const std::string_view t = Next();
    if (t.empty()) Fail(FieldName(field), "unexpected end of file (header counts disagree with the body)");
    double v = 0;
    const char* b = t.data();
    const char* e = t.data() + t.size();
    if (*b == '+') ++b;
    const auto res = std::from_chars(b, e, v);
    if (res.ec != std::errc() || res.ptr != e || !std::isfinite(v)) {
      Fail(FieldName(field), "expected a finite number, got '" + std::string(t) + "'");
    }
    return v;
  }
  template <typename Field>
  uint64_t Uint(const Field& field) {
    const std::string_view t = Next();
    if (t.empty()) Fail(FieldName(field), "unexpected end of file (header counts disagree with the body)");
    uint64_t v = 0;
    const auto res = std::from_chars(t.data(), t.data() + t.size(), v);
    if (res.ec != std::errc() || res.ptr != t.data() + t.size()) {
      Fail(FieldName(field), "expected a non-negative integer, got '" + std::string(t) + "'");
    }
    return v;
  }
  bool AtEnd() {
    const size_t save_pos = pos_, save_line = line_;
    const bool end = Next().empty();
    if (!end) {
      pos_ = save_pos;
      line_ = save_line;
    }
    return end;
  }
  size_t size() const { return text_.size(); }

 private:
  static bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }
  static std::string FieldName(const char* f) { return f; }
  template <typename F>
  static std::string FieldName(const F& f) {
    return f();
  }
  std::string_view text_;
  const std::string& source_;
  size_t pos_ = 0;
  size_t line_ = 1;
  size_t token_line_ = 1;
};

Map ParseBal(std::string_view text, const std::string& source) {
  Tokenizer tok(text, source);
  if (tok.AtEnd()) tok.Fail("num_cameras", "empty file");
  const uint64_t num_cameras = tok.Uint("num_cameras");
  const uint64_t num_points = tok.Uint("num_points");
  const uint64_t num_obs = tok.Uint("num_observations");
  // Every token takes at least 2 bytes (one character and a separator):
  // reject counts the file cannot hold before allocating anything.
  const uint64_t limit = text.size() / 2 + 1;
  if (num_cameras > limit / 9 || num_points > limit / 3 || num_obs > limit / 4 ||
      9 * num_cameras + 3 * num_points + 4 * num_obs > limit) {
    tok.Fail("num_observations", "header counts (" + std::to_string(num_cameras) + " cameras, " +
                                     std::to_string(num_points) + " points, " +
                                     std::to_string(num_obs) +
                                     " observations) exceed what the file can hold");
  }
  if (num_cameras >= kInvalidCameraId) tok.Fail("num_cameras", "too many cameras");

  struct Obs {
    uint32_t camera;
    uint64_t point;
    double x, y;
  };
  std::vector<Obs> obs(num_obs);
  std::vector<double> max_abs_x(num_cameras, 0.0), max_abs_y(num_cameras, 0.0);
  for (uint64_t i = 0; i < num_obs; ++i) {
    const uint64_t c = tok.Uint("camera_index");
    if (c >= num_cameras) {
      tok.Fail("camera_index", "observation " + std::to_string(i) + ": camera " +
                                   std::to_string(c) + " out of range (header says " +
                                   std::to_string(num_cameras) + " cameras)");
    }
    const uint64_t p = tok.Uint("point_index");
    if (p >= num_points) {
      tok.Fail("point_index", "observation " + std::to_string(i) + ": point " +
                                  std::to_string(p) + " out of range (header says " +
                                  std::to_string(num_points) + " points)");
    }
    obs[i] = {static_cast<uint32_t>(c), p, tok.Double("x"), tok.Double("y")};
    max_abs_x[c] = std::max(max_abs_x[c], std::abs(obs[i].x));
    max_abs_y[c] = std::max(max_abs_y[c], std::abs(obs[i].y));
  }

  Map map;
  map.metadata().source = "bal:" + source;
  static const char* kParamNames[9] = {"rx", "ry", "rz", "tx", "ty", "tz", "f", "k1", "k2"};
  for (uint64_t i = 0; i < num_cameras; ++i) {
    double v[9];
    for (int k = 0; k < 9; ++k) {
      v[k] = tok.Double([&] { return "camera " + std::to_string(i) + " " + kParamNames[k]; });
    }
    if (!(v[6] > 0)) {
      tok.Fail("camera " + std::to_string(i) + " f", "focal length must be positive");
    }
    const double wx = 2.0 * std::ceil(max_abs_x[i]) + 2.0;
    const double hy = 2.0 * std::ceil(max_abs_y[i]) + 2.0;
    if (wx > (1 << 30) || hy > (1 << 30)) {
      tok.Fail("camera " + std::to_string(i), "observations too far from the image centre");
    }
    Camera cam;
    cam.id = static_cast<camera_t>(i);
    cam.model = CameraModelId::kRadial;
    cam.width = static_cast<int>(wx);
    cam.height = static_cast<int>(hy);
    cam.params = {v[6], wx / 2.0, hy / 2.0, v[7], v[8]};
    map.AddCamera(cam);

    // R from angle-axis (Rodrigues); cam_from_world = F [R | t], F = diag(1,-1,-1).
    const Eigen::Vector3d aa(v[0], v[1], v[2]);
    const double angle = aa.norm();
    const Eigen::Quaterniond q_r =
        angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, aa / angle))
                  : Eigen::Quaterniond::Identity();
    const Eigen::Quaterniond q_f(0.0, 1.0, 0.0, 0.0);  // rotation by pi about x
    Keyframe kf;
    kf.id = static_cast<keyframe_t>(i);
    kf.camera_id = cam.id;
    kf.cam_from_world.rotation = (q_f * q_r).normalized();
    kf.cam_from_world.translation = Eigen::Vector3d(v[3], -v[4], -v[5]);
    kf.name = "bal-camera-" + std::to_string(i);
    map.AddKeyframe(std::move(kf));
  }

  std::vector<Eigen::Vector3d> xyz(num_points);
  for (uint64_t j = 0; j < num_points; ++j) {
    for (int k = 0; k < 3; ++k) {
      xyz[j][k] = tok.Double([&] { return "point " + std::to_string(j) + " " + "XYZ"[k]; });
    }
  }
  if (!tok.AtEnd()) {
    tok.Next();
    tok.Fail("", "unexpected data after the last point (header counts disagree with the body)");
  }

  // Points that have at least one observation, in increasing id order.
  std::vector<uint32_t> num_point_obs(num_points, 0);
  for (const Obs& o : obs) ++num_point_obs[o.point];
  auto& points = map.mutable_points();
  size_t dropped_points = 0;
  for (uint64_t j = 0; j < num_points; ++j) {
    if (num_point_obs[j] == 0) {
      ++dropped_points;
      continue;
    }
    Point3D p;
    p.id = j;
    p.xyz = xyz[j];
    p.track.reserve(num_point_obs[j]);
    points.emplace_hint(points.end(), j, std::move(p));
  }
  // Features and tracks, in file order; duplicates (same camera and point)
  // keep the first observation.
  size_t dropped_obs = 0;
  auto& keyframes = map.mutable_keyframes();
  std::vector<Keyframe*> kf_by_index(num_cameras);
  for (uint64_t i = 0; i < num_cameras; ++i) kf_by_index[i] = &keyframes.at(static_cast<keyframe_t>(i));
  for (const Obs& o : obs) {
    Point3D& p = points.at(o.point);
    Keyframe& kf = *kf_by_index[o.camera];
    bool duplicate = false;
    for (const TrackElement& e : p.track) {
      if (e.keyframe_id == kf.id) {
        duplicate = true;
        break;
      }
    }
    if (duplicate) {
      ++dropped_obs;
      continue;
    }
    const Camera& cam = map.camera(kf.camera_id);
    Feature f;
    f.xy = Eigen::Vector2d(o.x + cam.params[1], -o.y + cam.params[2]);
    f.point3D_id = p.id;
    p.track.push_back({kf.id, static_cast<feature_t>(kf.features.size())});
    kf.features.push_back(f);
  }
  if (dropped_points > 0) {
    LOG(WARNING) << source << ": dropped " << dropped_points << " points without observations";
  }
  if (dropped_obs > 0) {
    LOG(WARNING) << source << ": dropped " << dropped_obs
                 << " duplicate (camera, point) observations (kept the first of each)";
  }
  map.UpdateReprojectionErrors();
  return map;
}

}  // namespace

Map ReadBal(std::istream& in, const std::string& source) {
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  return ParseBal(text, source);
}

Map ReadBal(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw InputError(path, "", "", "cannot open file");
  const std::streamoff size = in.tellg();
  if (size < 0) throw InputError(path, "", "", "cannot determine file size");
  in.seekg(0);
  std::string text(static_cast<size_t>(size), '\0');
  if (size > 0 && !in.read(text.data(), size)) throw InputError(path, "", "", "read failed");
  return ParseBal(text, path);
}

}  // namespace amloc
