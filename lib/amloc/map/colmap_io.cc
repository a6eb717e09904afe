// COLMAP sparse model import/export, text (cameras.txt, images.txt,
// points3D.txt) and binary (cameras.bin, images.bin, points3D.bin).
//
// Mapping (docs/snapshot-format.md, "COLMAP"):
//   COLMAP camera   -> Camera (same id, model, size, parameters); models other
//                      than SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL,
//                      OPENCV are rejected by name.
//   COLMAP image    -> Keyframe (id = IMAGE_ID, cam_from_world = (Q, T), name)
//   POINTS2D[i]     -> features[i] (pyramid level 0, no scale/orientation)
//   POINT3D         -> Point3D (id, xyz, colour, error, track)
// Fields COLMAP lacks (pyramid level, scale, orientation, timestamps,
// covariances, metadata) are dropped on export and default on import.
//
// Quaternions: COLMAP text files often carry 6 significant digits, so their
// norm is 1 only to ~1e-6. The importer normalises a quaternion whose norm is
// within 1e-4 of 1 (exactly unit ones, |norm - 1| <= 1e-12, are kept
// bit-for-bit so that our own exports round-trip exactly) and rejects others.
//
// Numbers are written in the shortest form that reads back to the same double
// (std::to_chars), so COLMAP text -> map -> COLMAP text reproduces the numbers
// exactly.
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/map/map_io.h"

namespace amloc {

namespace {

namespace fs = std::filesystem;

std::string JoinPath(const std::string& dir, const char* name) {
  return (fs::path(dir) / name).string();
}

// Reads a whole file. Throws InputError naming the path.
std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw InputError(path, "", "", "cannot open file");
  const std::streamoff size = in.tellg();
  if (size < 0) throw InputError(path, "", "", "cannot determine file size");
  in.seekg(0);
  std::string s(static_cast<size_t>(size), '\0');
  if (size > 0 && !in.read(s.data(), size)) throw InputError(path, "", "", "read failed");
  return s;
}

void WriteTextFile(const std::string& path, const std::string& contents) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
  out.close();
  if (!out) throw InputError(path, "", "", "write failed");
}

void AppendDouble(std::string& s, double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);
  s.append(buf, res.ptr);
}

template <typename T>
void AppendInt(std::string& s, T v) {
  char buf[24];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);
  s.append(buf, res.ptr);
}

// Normalises a COLMAP quaternion (see the file comment). `fail` is called
// with a message when it is not normalisable.
template <typename Fail>
Eigen::Quaterniond NormalizedColmapQuaternion(double qw, double qx, double qy, double qz,
                                              Fail&& fail) {
  Eigen::Quaterniond q(qw, qx, qy, qz);
  const double norm = q.norm();
  if (!(std::abs(norm - 1.0) <= 1e-4)) {
    fail("quaternion (QW, QX, QY, QZ) has norm " + std::to_string(norm) +
         ", expected a unit quaternion");
  }
  if (std::abs(norm - 1.0) > 1e-12) q.coeffs() /= norm;
  return q;
}

// Line-by-line text cursor with 1-based line numbers.
class LineReader {
 public:
  LineReader(std::string_view text, std::string source) : text_(text), source_(std::move(source)) {}
  // Next line (without '\n'); false at the end.
  bool Next(std::string_view* line) {
    if (pos_ >= text_.size()) return false;
    const size_t end = text_.find('\n', pos_);
    const size_t stop = end == std::string_view::npos ? text_.size() : end;
    *line = text_.substr(pos_, stop - pos_);
    pos_ = end == std::string_view::npos ? text_.size() : end + 1;
    ++line_number_;
    return true;
  }
  // Next line that is neither empty nor a comment.
  bool NextData(std::string_view* line) {
    while (Next(line)) {
      const std::string_view t = Trim(*line);
      if (!t.empty() && t[0] != '#') return true;
    }
    return false;
  }
  ParseContext Context() const { return {source_, "line " + std::to_string(line_number_)}; }
  [[noreturn]] void Fail(const std::string& field, const std::string& message) const {
    throw InputError(source_, "line " + std::to_string(line_number_), field, message);
  }
  const std::string& source() const { return source_; }

 private:
  std::string_view text_;
  std::string source_;
  size_t pos_ = 0;
  size_t line_number_ = 0;
};

// Features' POINT3D_IDs as declared by images.{txt,bin}, checked against the
// tracks of points3D.{txt,bin} by ClaimTrack / CheckAllClaimed.
using DeclaredIds = std::map<keyframe_t, std::vector<point3D_t>>;

// Links one track element of `point_id` to its feature, checking that the
// feature exists, declares this point and is not claimed twice. Returns an
// error message, or "" on success.
std::string ClaimTrackElement(Map& map, const DeclaredIds& declared, point3D_t point_id,
                              const TrackElement& e, Keyframe** cache) {
  Keyframe* kf = *cache;
  if (kf == nullptr || kf->id != e.keyframe_id) {
    auto it = map.mutable_keyframes().find(e.keyframe_id);
    if (it == map.mutable_keyframes().end()) {
      return "image " + std::to_string(e.keyframe_id) + " does not exist";
    }
    kf = &it->second;
    *cache = kf;
  }
  if (e.feature_idx >= kf->features.size()) {
    return "POINT2D_IDX " + std::to_string(e.feature_idx) + " out of range for image " +
           std::to_string(e.keyframe_id) + " (" + std::to_string(kf->features.size()) +
           " points2D)";
  }
  Feature& f = kf->features[e.feature_idx];
  if (f.point3D_id != kInvalidPoint3DId) {
    return "point2D " + std::to_string(e.feature_idx) + " of image " +
           std::to_string(e.keyframe_id) + " is listed twice (already in the track of point " +
           std::to_string(f.point3D_id) + ")";
  }
  const point3D_t want = declared.at(e.keyframe_id)[e.feature_idx];
  if (want != point_id) {
    return "point2D " + std::to_string(e.feature_idx) + " of image " +
           std::to_string(e.keyframe_id) + " has POINT3D_ID " +
           (want == kInvalidPoint3DId ? std::string("-1") : std::to_string(want)) +
           " in the images file, not " + std::to_string(point_id);
  }
  f.point3D_id = point_id;
  return "";
}

void CheckAllClaimed(const Map& map, const DeclaredIds& declared, const std::string& images_path) {
  for (const auto& [kf_id, ids] : declared) {
    const Keyframe& kf = map.keyframe(kf_id);
    for (size_t i = 0; i < ids.size(); ++i) {
      if (ids[i] != kInvalidPoint3DId && kf.features[i].point3D_id != ids[i]) {
        throw InputError(images_path, "image " + std::to_string(kf_id) + " point2D " +
                                          std::to_string(i),
                         "POINT3D_ID",
                         "point " + std::to_string(ids[i]) +
                             (map.HasPoint(ids[i]) ? " does not list this point2D in its track"
                                                   : " does not exist"));
      }
    }
  }
}

CameraModelId ModelFromColmapName(const std::string& name, const LineReader& r) {
  const auto m = CameraModelFromName(name);
  if (!m) {
    r.Fail("MODEL", "camera model '" + name +
                        "' is not supported (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, "
                        "OPENCV)");
  }
  return *m;
}

// ---------------------------------------------------------------- text

void ParseCamerasText(std::string_view text, const std::string& source, Map& map) {
  LineReader r(text, source);
  std::string_view line;
  while (r.NextData(&line)) {
    const auto f = SplitWhitespace(line);
    const ParseContext ctx = r.Context();
    const char* names[] = {"CAMERA_ID", "MODEL", "WIDTH", "HEIGHT"};
    if (f.size() < 4) r.Fail(names[f.size()], "too few fields (expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[])");
    Camera cam;
    const uint64_t id = ParseUint(f[0], ctx, "CAMERA_ID");
    if (id >= kInvalidCameraId) r.Fail("CAMERA_ID", "id out of range");
    cam.id = static_cast<camera_t>(id);
    cam.model = ModelFromColmapName(std::string(f[1]), r);
    const int64_t w = ParseInt(f[2], ctx, "WIDTH");
    const int64_t h = ParseInt(f[3], ctx, "HEIGHT");
    if (w <= 0 || w > (1 << 30)) r.Fail("WIDTH", "image width must be positive");
    if (h <= 0 || h > (1 << 30)) r.Fail("HEIGHT", "image height must be positive");
    cam.width = static_cast<int>(w);
    cam.height = static_cast<int>(h);
    const size_t n = CameraModelNumParams(cam.model);
    if (f.size() != 4 + n) {
      r.Fail("PARAMS",
             CameraModelName(cam.model) + " takes " + std::to_string(n) + " parameters, got " +
                 std::to_string(f.size() - 4) + (f.size() < 4 + n ? " (too few fields)" : ""));
    }
    for (size_t k = 0; k < n; ++k) cam.params.push_back(ParseDouble(f[4 + k], ctx, "PARAMS"));
    std::string field;
    const std::string why = cam.Check(&field);
    if (!why.empty()) r.Fail(field == "params" ? "PARAMS" : field == "width" ? "WIDTH" : "HEIGHT", why);
    if (map.HasCamera(cam.id)) r.Fail("CAMERA_ID", "duplicate camera id " + std::to_string(cam.id));
    map.AddCamera(std::move(cam));
  }
}

void ParseImagesText(std::string_view text, const std::string& source, Map& map,
                     DeclaredIds& declared) {
  LineReader r(text, source);
  std::string_view line;
  while (r.NextData(&line)) {
    const auto f = SplitWhitespace(line);
    const ParseContext ctx = r.Context();
    static const char* names[] = {"IMAGE_ID", "QW", "QX", "QY", "QZ", "TX", "TY", "TZ", "CAMERA_ID"};
    if (f.size() < 9) {
      r.Fail(names[f.size()], "too few fields (expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME)");
    }
    Keyframe kf;
    const uint64_t id = ParseUint(f[0], ctx, "IMAGE_ID");
    if (id >= kInvalidKeyframeId) r.Fail("IMAGE_ID", "id out of range");
    kf.id = static_cast<keyframe_t>(id);
    double v[7];
    for (int k = 0; k < 7; ++k) v[k] = ParseDouble(f[1 + k], ctx, names[1 + k]);
    kf.cam_from_world.rotation = NormalizedColmapQuaternion(
        v[0], v[1], v[2], v[3], [&](const std::string& m) { r.Fail("QW QX QY QZ", m); });
    kf.cam_from_world.translation = Eigen::Vector3d(v[4], v[5], v[6]);
    const uint64_t cam_id = ParseUint(f[8], ctx, "CAMERA_ID");
    if (cam_id >= kInvalidCameraId || !map.HasCamera(static_cast<camera_t>(cam_id))) {
      r.Fail("CAMERA_ID", "camera " + std::to_string(cam_id) + " does not exist");
    }
    kf.camera_id = static_cast<camera_t>(cam_id);
    if (f.size() > 9) {
      // NAME is the rest of the line (may contain spaces).
      const size_t start = static_cast<size_t>(f[9].data() - line.data());
      kf.name = std::string(Trim(line.substr(start)));
    }
    if (map.HasKeyframe(kf.id)) r.Fail("IMAGE_ID", "duplicate image id " + std::to_string(kf.id));
    // The POINTS2D line follows directly (it may be empty).
    std::string_view pts;
    if (!r.Next(&pts)) r.Fail("POINTS2D", "missing POINTS2D line after the image line");
    const auto p = SplitWhitespace(pts);
    const ParseContext pctx = r.Context();
    if (p.size() % 3 != 0) {
      r.Fail("POINTS2D", std::to_string(p.size()) +
                             " values is not a whole number of (X, Y, POINT3D_ID) triples");
    }
    const size_t n = p.size() / 3;
    std::vector<point3D_t>& ids = declared[kf.id];
    ids.resize(n);
    kf.features.resize(n);
    for (size_t i = 0; i < n; ++i) {
      Feature& feat = kf.features[i];
      feat.xy.x() = ParseDouble(p[3 * i], pctx, "X");
      feat.xy.y() = ParseDouble(p[3 * i + 1], pctx, "Y");
      const int64_t pid = ParseInt(p[3 * i + 2], pctx, "POINT3D_ID");
      if (pid < -1) r.Fail("POINT3D_ID", "must be -1 or a point id");
      ids[i] = pid == -1 ? kInvalidPoint3DId : static_cast<point3D_t>(pid);
    }
    map.AddKeyframe(std::move(kf));
  }
}

void ParsePointsText(std::string_view text, const std::string& source, Map& map,
                     const DeclaredIds& declared) {
  LineReader r(text, source);
  std::string_view line;
  Keyframe* cache = nullptr;
  auto& points = map.mutable_points();
  while (r.NextData(&line)) {
    const auto f = SplitWhitespace(line);
    const ParseContext ctx = r.Context();
    static const char* names[] = {"POINT3D_ID", "X", "Y", "Z", "R", "G", "B", "ERROR"};
    if (f.size() < 8) {
      r.Fail(names[f.size()], "too few fields (expected POINT3D_ID X Y Z R G B ERROR TRACK[])");
    }
    Point3D p;
    p.id = ParseUint(f[0], ctx, "POINT3D_ID");
    if (p.id == kInvalidPoint3DId) r.Fail("POINT3D_ID", "reserved invalid id");
    for (int k = 0; k < 3; ++k) p.xyz[k] = ParseDouble(f[1 + k], ctx, names[1 + k]);
    for (int k = 0; k < 3; ++k) {
      const uint64_t c = ParseUint(f[4 + k], ctx, names[4 + k]);
      if (c > 255) r.Fail(names[4 + k], "colour component must be 0..255");
      p.color[k] = static_cast<uint8_t>(c);
    }
    p.error = ParseDouble(f[7], ctx, "ERROR");
    if ((f.size() - 8) % 2 != 0) {
      r.Fail("TRACK", "odd number of values (expected IMAGE_ID POINT2D_IDX pairs)");
    }
    const size_t n = (f.size() - 8) / 2;
    p.track.resize(n);
    for (size_t i = 0; i < n; ++i) {
      const uint64_t img = ParseUint(f[8 + 2 * i], ctx, "TRACK IMAGE_ID");
      const uint64_t idx = ParseUint(f[9 + 2 * i], ctx, "TRACK POINT2D_IDX");
      if (img >= kInvalidKeyframeId) r.Fail("TRACK IMAGE_ID", "image " + std::to_string(img) + " does not exist");
      if (idx >= kInvalidFeatureIdx) r.Fail("TRACK POINT2D_IDX", "index out of range");
      p.track[i] = {static_cast<keyframe_t>(img), static_cast<feature_t>(idx)};
      const std::string why = ClaimTrackElement(map, declared, p.id, p.track[i], &cache);
      if (!why.empty()) r.Fail("TRACK", why);
    }
    const point3D_t id = p.id;
    const size_t before = points.size();
    auto hint = points.empty() || points.rbegin()->first < id ? points.end() : points.lower_bound(id);
    points.emplace_hint(hint, id, std::move(p));
    if (points.size() == before) r.Fail("POINT3D_ID", "duplicate point id " + std::to_string(id));
  }
}

// ---------------------------------------------------------------- binary

class BinReader {
 public:
  BinReader(const std::string& data, std::string source) : data_(data), source_(std::move(source)) {}
  size_t remaining() const { return data_.size() - pos_; }
  void Begin(const char* kind, uint64_t index) {
    start_ = pos_;
    kind_ = kind;
    index_ = index;
  }
  void SetId(uint64_t id) { id_ = id, has_id_ = true; }
  [[noreturn]] void Fail(const std::string& field, const std::string& message) const {
    std::string rec = "byte " + std::to_string(start_) + ": " + kind_ + " record " +
                      std::to_string(index_);
    if (has_id_) rec += " (id " + std::to_string(id_) + ")";
    throw InputError(source_, rec, field, message);
  }
  template <typename T>
  T Get(const char* field) {
    if (sizeof(T) > remaining()) {
      Fail(field, "truncated: needs " + std::to_string(sizeof(T)) + " bytes, " +
                      std::to_string(remaining()) + " left");
    }
    T v;
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  double GetFinite(const char* field) {
    const double v = Get<double>(field);
    if (!std::isfinite(v)) Fail(field, "not a finite number");
    return v;
  }
  uint64_t GetCount(const char* field, size_t min_record) {
    const uint64_t n = Get<uint64_t>(field);
    if (n > remaining() / min_record) {
      Fail(field, "count " + std::to_string(n) + " exceeds what the remaining " +
                      std::to_string(remaining()) + " bytes can hold");
    }
    return n;
  }
  std::string GetCString(const char* field) {
    const void* nul = std::memchr(data_.data() + pos_, '\0', remaining());
    if (nul == nullptr) Fail(field, "truncated: unterminated string");
    const size_t len = static_cast<const char*>(nul) - (data_.data() + pos_);
    std::string s(data_.data() + pos_, len);
    pos_ += len + 1;
    return s;
  }
  void ExpectEnd() {
    if (remaining() != 0) {
      start_ = pos_;
      kind_ = "end";
      has_id_ = false;
      throw InputError(source_, "byte " + std::to_string(pos_), "",
                       std::to_string(remaining()) + " unexpected bytes after the last record");
    }
  }

 private:
  const std::string& data_;
  std::string source_;
  size_t pos_ = 0;
  size_t start_ = 0;
  const char* kind_ = "";
  uint64_t index_ = 0;
  uint64_t id_ = 0;
  bool has_id_ = false;
};

void ParseCamerasBinary(const std::string& data, const std::string& source, Map& map) {
  BinReader r(data, source);
  r.Begin("header", 0);
  const uint64_t n = r.GetCount("num_cameras", 24 + 3 * 8);
  for (uint64_t i = 0; i < n; ++i) {
    r.Begin("camera", i);
    Camera cam;
    cam.id = r.Get<uint32_t>("camera_id");
    r.SetId(cam.id);
    if (cam.id == kInvalidCameraId) r.Fail("camera_id", "reserved invalid id");
    const int32_t model = r.Get<int32_t>("model_id");
    const auto m = CameraModelFromColmapId(model);
    if (!m) {
      static const char* other[] = {"OPENCV_FISHEYE", "FULL_OPENCV", "FOV",
                                    "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE", "THIN_PRISM_FISHEYE"};
      const std::string name = model >= 5 && model <= 10 ? other[model - 5] : "unknown";
      r.Fail("model_id", "camera model " + std::to_string(model) + " (" + name +
                             ") is not supported (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, "
                             "RADIAL, OPENCV)");
    }
    cam.model = *m;
    const uint64_t w = r.Get<uint64_t>("width");
    const uint64_t h = r.Get<uint64_t>("height");
    if (w == 0 || w > (1u << 30)) r.Fail("width", "image width must be positive");
    if (h == 0 || h > (1u << 30)) r.Fail("height", "image height must be positive");
    cam.width = static_cast<int>(w);
    cam.height = static_cast<int>(h);
    cam.params.resize(CameraModelNumParams(cam.model));
    for (double& p : cam.params) p = r.GetFinite("params");
    std::string field;
    const std::string why = cam.Check(&field);
    if (!why.empty()) r.Fail(field, why);
    if (map.HasCamera(cam.id)) r.Fail("camera_id", "duplicate camera id");
    map.AddCamera(std::move(cam));
  }
  r.ExpectEnd();
}

void ParseImagesBinary(const std::string& data, const std::string& source, Map& map,
                       DeclaredIds& declared) {
  BinReader r(data, source);
  r.Begin("header", 0);
  const uint64_t n = r.GetCount("num_reg_images", 64 + 1 + 8);
  for (uint64_t i = 0; i < n; ++i) {
    r.Begin("image", i);
    Keyframe kf;
    kf.id = r.Get<uint32_t>("image_id");
    r.SetId(kf.id);
    if (kf.id == kInvalidKeyframeId) r.Fail("image_id", "reserved invalid id");
    double v[7];
    static const char* names[] = {"qw", "qx", "qy", "qz", "tx", "ty", "tz"};
    for (int k = 0; k < 7; ++k) v[k] = r.GetFinite(names[k]);
    kf.cam_from_world.rotation = NormalizedColmapQuaternion(
        v[0], v[1], v[2], v[3], [&](const std::string& m) { r.Fail("qvec", m); });
    kf.cam_from_world.translation = Eigen::Vector3d(v[4], v[5], v[6]);
    kf.camera_id = r.Get<uint32_t>("camera_id");
    if (!map.HasCamera(kf.camera_id)) {
      r.Fail("camera_id", "camera " + std::to_string(kf.camera_id) + " does not exist");
    }
    kf.name = r.GetCString("name");
    const uint64_t np = r.GetCount("num_points2D", 24);
    std::vector<point3D_t>& ids = declared[kf.id];
    ids.resize(np);
    kf.features.resize(np);
    for (uint64_t j = 0; j < np; ++j) {
      kf.features[j].xy.x() = r.GetFinite("x");
      kf.features[j].xy.y() = r.GetFinite("y");
      ids[j] = r.Get<uint64_t>("point3D_id");
    }
    if (map.HasKeyframe(kf.id)) r.Fail("image_id", "duplicate image id");
    map.AddKeyframe(std::move(kf));
  }
  r.ExpectEnd();
}

void ParsePointsBinary(const std::string& data, const std::string& source, Map& map,
                       const DeclaredIds& declared) {
  BinReader r(data, source);
  r.Begin("header", 0);
  const uint64_t n = r.GetCount("num_points", 8 + 24 + 3 + 8 + 8);
  Keyframe* cache = nullptr;
  auto& points = map.mutable_points();
  for (uint64_t i = 0; i < n; ++i) {
    r.Begin("point", i);
    Point3D p;
    p.id = r.Get<uint64_t>("point3D_id");
    r.SetId(p.id);
    if (p.id == kInvalidPoint3DId) r.Fail("point3D_id", "reserved invalid id");
    for (int k = 0; k < 3; ++k) p.xyz[k] = r.GetFinite("xyz");
    for (int k = 0; k < 3; ++k) p.color[k] = r.Get<uint8_t>("rgb");
    p.error = r.GetFinite("error");
    const uint64_t len = r.GetCount("track_length", 8);
    p.track.resize(len);
    for (uint64_t j = 0; j < len; ++j) {
      p.track[j].keyframe_id = r.Get<uint32_t>("track image_id");
      p.track[j].feature_idx = r.Get<uint32_t>("track point2D_idx");
      const std::string why = ClaimTrackElement(map, declared, p.id, p.track[j], &cache);
      if (!why.empty()) r.Fail("track", why);
    }
    const point3D_t id = p.id;
    const size_t before = points.size();
    auto hint = points.empty() || points.rbegin()->first < id ? points.end() : points.lower_bound(id);
    points.emplace_hint(hint, id, std::move(p));
    if (points.size() == before) r.Fail("point3D_id", "duplicate point id");
  }
  r.ExpectEnd();
}

template <typename T>
void PutBin(std::string& s, T v) {
  char buf[sizeof(T)];
  std::memcpy(buf, &v, sizeof(T));
  s.append(buf, sizeof(T));
}

void CheckNamesWritable(const Map& map, const std::string& dir) {
  // Image names are one line of text (text format) or a NUL-terminated
  // string (binary format).
  for (const auto& [id, kf] : map.keyframes()) {
    if (kf.name.find('\n') != std::string::npos || kf.name.find('\0') != std::string::npos) {
      throw InputError(dir, "keyframe " + std::to_string(id), "name",
                       "a COLMAP image name cannot contain a newline or NUL");
    }
  }
}

}  // namespace

Map ParseColmapText(std::string_view cameras, std::string_view images, std::string_view points,
                    const std::string& dir) {
  Map map;
  DeclaredIds declared;
  ParseCamerasText(cameras, JoinPath(dir, "cameras.txt"), map);
  ParseImagesText(images, JoinPath(dir, "images.txt"), map, declared);
  ParsePointsText(points, JoinPath(dir, "points3D.txt"), map, declared);
  CheckAllClaimed(map, declared, JoinPath(dir, "images.txt"));
  map.metadata().source = "colmap-text:" + dir;
  return map;
}

Map ParseColmapBinary(const std::string& cameras, const std::string& images,
                      const std::string& points, const std::string& dir) {
  Map map;
  DeclaredIds declared;
  ParseCamerasBinary(cameras, JoinPath(dir, "cameras.bin"), map);
  ParseImagesBinary(images, JoinPath(dir, "images.bin"), map, declared);
  ParsePointsBinary(points, JoinPath(dir, "points3D.bin"), map, declared);
  CheckAllClaimed(map, declared, JoinPath(dir, "images.bin"));
  map.metadata().source = "colmap-bin:" + dir;
  return map;
}

Map ReadColmapText(const std::string& dir) {
  const std::string cameras = ReadWholeFile(JoinPath(dir, "cameras.txt"));
  const std::string images = ReadWholeFile(JoinPath(dir, "images.txt"));
  const std::string points = ReadWholeFile(JoinPath(dir, "points3D.txt"));
  return ParseColmapText(cameras, images, points, dir);
}

Map ReadColmapBinary(const std::string& dir) {
  const std::string cameras = ReadWholeFile(JoinPath(dir, "cameras.bin"));
  const std::string images = ReadWholeFile(JoinPath(dir, "images.bin"));
  const std::string points = ReadWholeFile(JoinPath(dir, "points3D.bin"));
  return ParseColmapBinary(cameras, images, points, dir);
}

void FormatColmapText(const Map& map, std::string* cameras, std::string* images,
                      std::string* points) {
  cameras->clear();
  images->clear();
  points->clear();
  std::string& c = *cameras;
  c += "# Camera list with one line of data per camera:\n";
  c += "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n";
  c += "# Number of cameras: " + std::to_string(map.cameras().size()) + "\n";
  for (const auto& [id, cam] : map.cameras()) {
    AppendInt(c, id);
    c += ' ';
    c += CameraModelName(cam.model);
    c += ' ';
    AppendInt(c, cam.width);
    c += ' ';
    AppendInt(c, cam.height);
    for (double p : cam.params) {
      c += ' ';
      AppendDouble(c, p);
    }
    c += '\n';
  }

  std::string& s = *images;
  const size_t num_obs = map.NumObservations();
  s += "# Image list with two lines of data per image:\n";
  s += "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n";
  s += "#   POINTS2D[] as (X, Y, POINT3D_ID)\n";
  s += "# Number of images: " + std::to_string(map.keyframes().size()) +
       ", mean observations per image: ";
  AppendDouble(s, map.keyframes().empty() ? 0.0
                                          : static_cast<double>(num_obs) / map.keyframes().size());
  s += '\n';
  s.reserve(s.size() + map.NumFeatures() * 40);
  for (const auto& [id, kf] : map.keyframes()) {
    AppendInt(s, id);
    const auto& q = kf.cam_from_world.rotation;
    for (double v : {q.w(), q.x(), q.y(), q.z()}) {
      s += ' ';
      AppendDouble(s, v);
    }
    for (int k = 0; k < 3; ++k) {
      s += ' ';
      AppendDouble(s, kf.cam_from_world.translation[k]);
    }
    s += ' ';
    AppendInt(s, kf.camera_id);
    s += ' ';
    s += kf.name;
    s += '\n';
    bool first = true;
    for (const Feature& f : kf.features) {
      if (!first) s += ' ';
      first = false;
      AppendDouble(s, f.xy.x());
      s += ' ';
      AppendDouble(s, f.xy.y());
      s += ' ';
      if (f.IsMapped()) {
        AppendInt(s, f.point3D_id);
      } else {
        s += "-1";
      }
    }
    s += '\n';
  }

  std::string& p = *points;
  p += "# 3D point list with one line of data per point:\n";
  p += "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n";
  p += "# Number of points: " + std::to_string(map.points().size()) + ", mean track length: ";
  AppendDouble(p, map.points().empty() ? 0.0
                                       : static_cast<double>(num_obs) / map.points().size());
  p += '\n';
  p.reserve(p.size() + map.points().size() * 80 + num_obs * 12);
  for (const auto& [id, pt] : map.points()) {
    AppendInt(p, id);
    for (int k = 0; k < 3; ++k) {
      p += ' ';
      AppendDouble(p, pt.xyz[k]);
    }
    for (int k = 0; k < 3; ++k) {
      p += ' ';
      AppendInt(p, static_cast<int>(pt.color[k]));
    }
    p += ' ';
    AppendDouble(p, pt.error);
    for (const TrackElement& e : pt.track) {
      p += ' ';
      AppendInt(p, e.keyframe_id);
      p += ' ';
      AppendInt(p, e.feature_idx);
    }
    p += '\n';
  }
}

void WriteColmapText(const Map& map, const std::string& dir) {
  CheckNamesWritable(map, dir);
  std::string cameras, images, points;
  FormatColmapText(map, &cameras, &images, &points);
  AtomicDirWriter writer(dir);
  WriteTextFile(JoinPath(writer.temp_dir(), "cameras.txt"), cameras);
  WriteTextFile(JoinPath(writer.temp_dir(), "images.txt"), images);
  WriteTextFile(JoinPath(writer.temp_dir(), "points3D.txt"), points);
  writer.Commit();
}

void FormatColmapBinary(const Map& map, std::string* cameras, std::string* images,
                        std::string* points) {
  std::string& c = *cameras;
  c.clear();
  PutBin<uint64_t>(c, map.cameras().size());
  for (const auto& [id, cam] : map.cameras()) {
    PutBin<uint32_t>(c, id);
    PutBin<int32_t>(c, CameraModelColmapId(cam.model));
    PutBin<uint64_t>(c, static_cast<uint64_t>(cam.width));
    PutBin<uint64_t>(c, static_cast<uint64_t>(cam.height));
    for (double p : cam.params) PutBin<double>(c, p);
  }
  std::string& s = *images;
  s.clear();
  s.reserve(map.NumFeatures() * 24 + map.keyframes().size() * 128);
  PutBin<uint64_t>(s, map.keyframes().size());
  for (const auto& [id, kf] : map.keyframes()) {
    PutBin<uint32_t>(s, id);
    const auto& q = kf.cam_from_world.rotation;
    for (double v : {q.w(), q.x(), q.y(), q.z()}) PutBin<double>(s, v);
    for (int k = 0; k < 3; ++k) PutBin<double>(s, kf.cam_from_world.translation[k]);
    PutBin<uint32_t>(s, kf.camera_id);
    s += kf.name;
    s += '\0';
    PutBin<uint64_t>(s, kf.features.size());
    for (const Feature& f : kf.features) {
      PutBin<double>(s, f.xy.x());
      PutBin<double>(s, f.xy.y());
      PutBin<uint64_t>(s, f.point3D_id);  // kInvalidPoint3DId = COLMAP's invalid id
    }
  }
  std::string& p = *points;
  p.clear();
  p.reserve(map.points().size() * 51 + map.NumObservations() * 8);
  PutBin<uint64_t>(p, map.points().size());
  for (const auto& [id, pt] : map.points()) {
    PutBin<uint64_t>(p, id);
    for (int k = 0; k < 3; ++k) PutBin<double>(p, pt.xyz[k]);
    for (int k = 0; k < 3; ++k) PutBin<uint8_t>(p, pt.color[k]);
    PutBin<double>(p, pt.error);
    PutBin<uint64_t>(p, pt.track.size());
    for (const TrackElement& e : pt.track) {
      PutBin<uint32_t>(p, e.keyframe_id);
      PutBin<uint32_t>(p, e.feature_idx);
    }
  }
}

void WriteColmapBinary(const Map& map, const std::string& dir) {
  CheckNamesWritable(map, dir);
  std::string cameras, images, points;
  FormatColmapBinary(map, &cameras, &images, &points);
  AtomicDirWriter writer(dir);
  WriteTextFile(JoinPath(writer.temp_dir(), "cameras.bin"), cameras);
  WriteTextFile(JoinPath(writer.temp_dir(), "images.bin"), images);
  WriteTextFile(JoinPath(writer.temp_dir(), "points3D.bin"), points);
  writer.Commit();
}

}  // namespace amloc
