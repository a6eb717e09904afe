// Native snapshot format ".amap", version 1. The layout, field by field, is
// documented in docs/snapshot-format.md; this file is its only implementation.
//
// Summary (all little-endian, no padding, no alignment):
//
//   header (32 bytes)
//     char[8]  magic "AMLOCMAP"
//     u32      format version (1)
//     u32      header flags (0; any other value is rejected)
//     u64      payload size in bytes
//     u64      payload checksum (NativeChecksum below)
//   payload
//     metadata   f64 up[3], u8 metric_scale (0|1), u32 n, char source[n]
//     u32 num_cameras, then per camera (strictly increasing id):
//                u32 id, u32 COLMAP model id, i32 width, i32 height,
//                u32 num_params, f64 params[num_params]
//     u32 num_keyframes, then per keyframe (strictly increasing id):
//                u32 id, u32 camera_id, f64 qx, qy, qz, qw, f64 tx, ty, tz
//                (cam_from_world), u8 flags (bit 0 timestamp, bit 1 pose
//                covariance), [i64 timestamp_ns], [f64 pose_cov[36] row-major],
//                u32 n, char name[n], u32 num_features, then per feature
//                (26 bytes): f64 x, f64 y, f32 scale, f32 orientation,
//                u8 level, u8 flags (bit 0 scale, bit 1 orientation)
//     u64 num_points, then per point (strictly increasing id):
//                u64 id, f64 x, y, z, u8 r, g, b, u8 flags (bit 0 covariance),
//                f64 error, [f64 cov[9] row-major], u32 track_length,
//                track_length x (u32 keyframe_id, u32 feature_idx)
//
// A feature's point3D_id is not stored: it is implied by the tracks (the map
// invariant says the two agree), which makes "a feature observes a point that
// does not list it" unrepresentable.
//
// The writer streams through a fixed 1 MiB buffer and patches the checksum
// into the header at the end. The reader maps (or reads) the whole file,
// checks size and checksum, then
// parses with a bounds-checked cursor. Every count is checked against the
// bytes that remain before anything is allocated, so a corrupt count can never
// cause a huge allocation; every double is checked to be finite; references
// (camera of a keyframe, track elements) are resolved and checked while
// parsing, in O(1) per observation.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>

#include <fcntl.h>
#include <cerrno>
#include <sys/stat.h>
#include <unistd.h>

#include "amloc/core/atomic_file.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/map/map_io.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the native snapshot code assumes a little-endian host"
#endif

namespace amloc {

namespace {
inline constexpr char kMagic[8] = {'A', 'M', 'L', 'O', 'C', 'M', 'A', 'P'};
inline constexpr uint32_t kVersion = 1;
inline constexpr size_t kHeaderSize = 32;
inline constexpr size_t kFeatureRecordSize = 26;
inline constexpr size_t kTrackElementSize = 8;
}  // namespace

// Checksum of the payload: a word-wise FNV-1a-64 variant with an xorshift,
//   h_0 = 0xcbf29ce484222325
//   for each full 8-byte little-endian word w:  h = (h ^ w) * 0x100000001b3;
//                                               h ^= h >> 29
//   for each remaining byte b:                  h = (h ^ b) * 0x100000001b3
// Every step is a bijection of h, so any single corrupted word changes the
// checksum; it runs at several GB/s (one multiply per 8 bytes).
uint64_t NativeChecksum(const char* data, size_t size) {
  constexpr uint64_t kPrime = 0x100000001b3ULL;
  uint64_t h = 0xcbf29ce484222325ULL;
  size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    uint64_t w;
    std::memcpy(&w, data + i, 8);
    h = (h ^ w) * kPrime;
    h ^= h >> 29;
  }
  for (; i < size; ++i) {
    h = (h ^ static_cast<uint8_t>(data[i])) * kPrime;
  }
  return h;
}

namespace {

// ---------------------------------------------------------------- writing

// Encodes into a fixed 1 MiB buffer that is flushed to the stream whenever it
// fills, hashing the payload on the way (whole 8-byte words only, so the
// word-wise checksum sees the same words as a one-shot pass). Memory use is
// independent of the map size, and the buffer's pages are touched once.
class StreamWriter {
 public:
  static constexpr size_t kCapacity = size_t{1} << 20;
  explicit StreamWriter(std::ostream& out) : out_(out), buffer_(new char[kCapacity]) {}
  template <typename T>
  void Put(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (used_ + sizeof(T) > kCapacity) Flush();
    std::memcpy(buffer_.get() + used_, &v, sizeof(T));
    used_ += sizeof(T);
  }
  void PutBytes(const void* p, size_t n) {
    const char* src = static_cast<const char*>(p);
    while (n > 0) {
      if (used_ == kCapacity) Flush();
      const size_t k = std::min(n, kCapacity - used_);
      std::memcpy(buffer_.get() + used_, src, k);
      used_ += k;
      src += k;
      n -= k;
    }
  }
  // Writes the remaining bytes; returns the payload checksum and the number
  // of payload bytes written.
  std::pair<uint64_t, uint64_t> Finish() {
    Flush();
    for (size_t i = 0; i < used_; ++i) {
      hash_ = (hash_ ^ static_cast<uint8_t>(buffer_[i])) * kFnvPrime;
    }
    out_.write(buffer_.get(), static_cast<std::streamsize>(used_));
    written_ += used_;
    used_ = 0;
    return {hash_, written_};
  }

 private:
  static constexpr uint64_t kFnvPrime = 0x100000001b3ULL;
  // Writes and hashes the whole 8-byte words of the buffer, keeps the rest.
  void Flush() {
    const size_t words = used_ & ~size_t{7};
    const char* b = buffer_.get();
    for (size_t i = 0; i < words; i += 8) {
      uint64_t w;
      std::memcpy(&w, b + i, 8);
      hash_ = (hash_ ^ w) * kFnvPrime;
      hash_ ^= hash_ >> 29;
    }
    out_.write(b, static_cast<std::streamsize>(words));
    written_ += words;
    std::memmove(buffer_.get(), b + words, used_ - words);
    used_ -= words;
  }
  std::ostream& out_;
  std::unique_ptr<char[]> buffer_;
  size_t used_ = 0;
  uint64_t hash_ = 0xcbf29ce484222325ULL;
  uint64_t written_ = 0;
};

size_t NativeSize(const Map& map) {
  size_t n = kHeaderSize;
  n += 3 * 8 + 1 + 4 + map.metadata().source.size();
  n += 4;
  for (const auto& [id, cam] : map.cameras()) n += 4 * 5 + 8 * cam.params.size();
  n += 4;
  for (const auto& [id, kf] : map.keyframes()) {
    n += 4 + 4 + 7 * 8 + 1;
    if (kf.timestamp_ns) n += 8;
    if (kf.pose_covariance) n += 36 * 8;
    n += 4 + kf.name.size() + 4 + kFeatureRecordSize * kf.features.size();
  }
  n += 8;
  for (const auto& [id, p] : map.points()) {
    n += 8 + 3 * 8 + 4 + 8 + 4 + kTrackElementSize * p.track.size();
    if (p.covariance) n += 9 * 8;
  }
  return n;
}

// The in-memory map must satisfy the invariants the format relies on (tracks
// and feature point ids agree); a violation is a programmer error.
void CheckWritable(const Map& map) {
  size_t num_track_elements = 0;
  for (const auto& [id, p] : map.points()) {
    for (const TrackElement& e : p.track) {
      const auto it = map.keyframes().find(e.keyframe_id);
      THROW_CHECK_MSG(it != map.keyframes().end(),
                      "point " << id << " track names missing keyframe " << e.keyframe_id);
      THROW_CHECK_MSG(e.feature_idx < it->second.features.size(),
                      "point " << id << " track feature index out of range");
      THROW_CHECK_MSG(it->second.features[e.feature_idx].point3D_id == id,
                      "point " << id << " track element does not point back");
    }
    num_track_elements += p.track.size();
  }
  THROW_CHECK_EQ(num_track_elements, map.NumObservations());
  size_t num_mapped = 0;
  for (const auto& [id, kf] : map.keyframes()) num_mapped += kf.NumMappedFeatures();
  THROW_CHECK_MSG(num_mapped == num_track_elements,
                  "mapped features (" << num_mapped << ") and track elements ("
                                      << num_track_elements << ") disagree");
  THROW_CHECK_LE(map.cameras().size(), std::numeric_limits<uint32_t>::max());
  THROW_CHECK_LE(map.keyframes().size(), std::numeric_limits<uint32_t>::max());
}

// Writes the snapshot to `out`, which must be seekable (the checksum in the
// header is patched after the payload has been streamed).
void EncodeNative(const Map& map, std::ostream& out) {
  CheckWritable(map);
  const uint64_t payload_size = NativeSize(map) - kHeaderSize;
  const std::streampos header_pos = out.tellp();
  if (header_pos == std::streampos(-1)) {
    throw InputError("", "", "", "output stream is not seekable");
  }
  char header[kHeaderSize] = {};
  std::memcpy(header, kMagic, 8);
  std::memcpy(header + 8, &kVersion, 4);
  std::memcpy(header + 16, &payload_size, 8);
  out.write(header, kHeaderSize);  // checksum (bytes 24..31) patched below
  StreamWriter w(out);

  const MapMetadata& meta = map.metadata();
  for (int k = 0; k < 3; ++k) w.Put<double>(meta.up[k]);
  w.Put<uint8_t>(meta.metric_scale ? 1 : 0);
  w.Put<uint32_t>(static_cast<uint32_t>(meta.source.size()));
  w.PutBytes(meta.source.data(), meta.source.size());

  w.Put<uint32_t>(static_cast<uint32_t>(map.cameras().size()));
  for (const auto& [id, cam] : map.cameras()) {
    w.Put<uint32_t>(id);
    w.Put<uint32_t>(static_cast<uint32_t>(CameraModelColmapId(cam.model)));
    w.Put<int32_t>(cam.width);
    w.Put<int32_t>(cam.height);
    w.Put<uint32_t>(static_cast<uint32_t>(cam.params.size()));
    w.PutBytes(cam.params.data(), 8 * cam.params.size());
  }

  w.Put<uint32_t>(static_cast<uint32_t>(map.keyframes().size()));
  for (const auto& [id, kf] : map.keyframes()) {
    w.Put<uint32_t>(id);
    w.Put<uint32_t>(kf.camera_id);
    const auto& q = kf.cam_from_world.rotation;
    w.Put<double>(q.x());
    w.Put<double>(q.y());
    w.Put<double>(q.z());
    w.Put<double>(q.w());
    for (int k = 0; k < 3; ++k) w.Put<double>(kf.cam_from_world.translation[k]);
    const uint8_t flags = (kf.timestamp_ns ? 1 : 0) | (kf.pose_covariance ? 2 : 0);
    w.Put<uint8_t>(flags);
    if (kf.timestamp_ns) w.Put<int64_t>(*kf.timestamp_ns);
    if (kf.pose_covariance) {
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c < 6; ++c) w.Put<double>((*kf.pose_covariance)(r, c));
    }
    w.Put<uint32_t>(static_cast<uint32_t>(kf.name.size()));
    w.PutBytes(kf.name.data(), kf.name.size());
    w.Put<uint32_t>(static_cast<uint32_t>(kf.features.size()));
    for (const Feature& f : kf.features) {
      w.Put<double>(f.xy.x());
      w.Put<double>(f.xy.y());
      w.Put<float>(f.scale ? *f.scale : 0.0f);
      w.Put<float>(f.orientation ? *f.orientation : 0.0f);
      w.Put<uint8_t>(f.level);
      w.Put<uint8_t>((f.scale ? 1 : 0) | (f.orientation ? 2 : 0));
    }
  }

  w.Put<uint64_t>(map.points().size());
  for (const auto& [id, p] : map.points()) {
    w.Put<uint64_t>(id);
    for (int k = 0; k < 3; ++k) w.Put<double>(p.xyz[k]);
    for (int k = 0; k < 3; ++k) w.Put<uint8_t>(p.color[k]);
    w.Put<uint8_t>(p.covariance ? 1 : 0);
    w.Put<double>(p.error);
    if (p.covariance) {
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) w.Put<double>((*p.covariance)(r, c));
    }
    w.Put<uint32_t>(static_cast<uint32_t>(p.track.size()));
    for (const TrackElement& e : p.track) {
      w.Put<uint32_t>(e.keyframe_id);
      w.Put<uint32_t>(e.feature_idx);
    }
  }
  const auto [checksum, written] = w.Finish();
  THROW_CHECK_EQ(written, payload_size);
  const std::streampos end = out.tellp();
  out.seekp(header_pos + std::streamoff(24));
  out.write(reinterpret_cast<const char*>(&checksum), 8);
  out.seekp(end);
}

// ---------------------------------------------------------------- reading

class Reader {
 public:
  Reader(const char* data, size_t size, const std::string& source)
      : data_(data), size_(size), source_(source) {}

  size_t pos() const { return pos_; }
  size_t remaining() const { return size_ - pos_; }

  // Starts a record: errors name "byte <offset>: <kind> [<id>]". Cheap (no
  // string is built unless an error is raised).
  void Begin(const char* kind) {
    record_start_ = pos_;
    kind_ = kind;
    has_id_ = false;
  }
  void Begin(const char* kind, uint64_t id, size_t start) {
    record_start_ = start;
    kind_ = kind;
    id_ = id;
    has_id_ = true;
  }
  [[noreturn]] void Fail(const std::string& field, const std::string& message) const {
    std::string record = "byte " + std::to_string(record_start_) + ": " + kind_;
    if (has_id_) record += " " + std::to_string(id_);
    throw InputError(source_, record, field, message);
  }
  void Need(size_t n, const std::string& field) const {
    if (n > remaining()) {
      Fail(field, "truncated: needs " + std::to_string(n) + " more bytes, " +
                      std::to_string(remaining()) + " left");
    }
  }
  template <typename T>
  T Get(const char* field) {
    Need(sizeof(T), field);
    T v;
    std::memcpy(&v, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  double GetFinite(const char* field) {
    const double v = Get<double>(field);
    if (!std::isfinite(v)) Fail(field, "not a finite number");
    return v;
  }
  // A count of records of at least `min_record_size` bytes each: checked
  // against the remaining bytes before the caller allocates anything.
  template <typename T>
  T GetCount(const char* field, size_t min_record_size) {
    const T n = Get<T>(field);
    if (min_record_size > 0 && static_cast<uint64_t>(n) > remaining() / min_record_size) {
      Fail(field, "count " + std::to_string(n) + " exceeds what the remaining " +
                      std::to_string(remaining()) + " bytes can hold");
    }
    return n;
  }
  std::string GetString(const char* field) {
    const uint32_t n = GetCount<uint32_t>(field, 1);
    std::string s(data_ + pos_, n);
    pos_ += n;
    return s;
  }
  const char* Raw(size_t n, const char* field) {
    Need(n, field);
    const char* p = data_ + pos_;
    pos_ += n;
    return p;
  }

 private:
  const char* data_;
  size_t size_;
  size_t pos_ = 0;
  const std::string& source_;
  size_t record_start_ = 0;
  const char* kind_ = "";
  uint64_t id_ = 0;
  bool has_id_ = false;
};

template <typename T>
T Load(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

Map DecodeNative(const char* data, size_t size, const std::string& source) {
  Reader r(data, size, source);
  r.Begin("header");
  if (size == 0) r.Fail("magic", "empty file");
  if (size < 8 || std::memcmp(data, kMagic, 8) != 0) {
    r.Fail("magic", "not a native amloc snapshot (magic \"AMLOCMAP\" expected)");
  }
  r.Raw(8, "magic");
  const uint32_t version = r.Get<uint32_t>("version");
  if (version != kVersion) {
    r.Fail("version", "format version " + std::to_string(version) +
                          " is not supported (this build reads version " +
                          std::to_string(kVersion) + ")");
  }
  const uint32_t header_flags = r.Get<uint32_t>("header_flags");
  if (header_flags != 0) r.Fail("header_flags", "unknown header flags " + std::to_string(header_flags));
  const uint64_t payload_size = r.Get<uint64_t>("payload_size");
  const uint64_t checksum = r.Get<uint64_t>("checksum");
  if (payload_size != r.remaining()) {
    r.Fail("payload_size", "header says " + std::to_string(payload_size) +
                               " payload bytes, the file has " + std::to_string(r.remaining()) +
                               (payload_size > r.remaining() ? " (truncated)" : " (trailing data)"));
  }
  const uint64_t actual = NativeChecksum(data + kHeaderSize, size - kHeaderSize);
  if (actual != checksum) {
    r.Fail("checksum", "payload checksum mismatch (file corrupted)");
  }

  Map map;
  // --- metadata
  r.Begin("metadata");
  MapMetadata& meta = map.metadata();
  for (int k = 0; k < 3; ++k) meta.up[k] = r.GetFinite("up");
  const uint8_t metric = r.Get<uint8_t>("metric_scale");
  if (metric > 1) r.Fail("metric_scale", "must be 0 or 1");
  meta.metric_scale = metric == 1;
  meta.source = r.GetString("source");

  // --- cameras
  r.Begin("cameras");
  const uint32_t num_cameras = r.GetCount<uint32_t>("num_cameras", 20);
  auto& cameras = map.mutable_cameras();
  for (uint32_t i = 0; i < num_cameras; ++i) {
    r.Begin("camera record", i, r.pos());
    const size_t start = r.pos();
    Camera cam;
    cam.id = r.Get<uint32_t>("id");
    r.Begin("camera", cam.id, start);
    if (cam.id == kInvalidCameraId) r.Fail("id", "reserved invalid id");
    if (!cameras.empty() && cam.id <= cameras.rbegin()->first) {
      r.Fail("id", cam.id == cameras.rbegin()->first ? "duplicate camera id"
                                                     : "camera ids not in increasing order");
    }
    const uint32_t model = r.Get<uint32_t>("model");
    const auto model_id = CameraModelFromColmapId(
        model > 1000 ? -1 : static_cast<int>(model));
    if (!model_id) r.Fail("model", "unknown camera model id " + std::to_string(model));
    cam.model = *model_id;
    cam.width = r.Get<int32_t>("width");
    cam.height = r.Get<int32_t>("height");
    const uint32_t num_params = r.GetCount<uint32_t>("num_params", 8);
    if (num_params != CameraModelNumParams(cam.model)) {
      r.Fail("num_params", CameraModelName(cam.model) + " takes " +
                               std::to_string(CameraModelNumParams(cam.model)) +
                               " parameters, got " + std::to_string(num_params));
    }
    cam.params.resize(num_params);
    for (uint32_t k = 0; k < num_params; ++k) cam.params[k] = r.GetFinite("params");
    std::string field;
    const std::string why = cam.Check(&field);
    if (!why.empty()) r.Fail(field, why);
    cameras.emplace_hint(cameras.end(), cam.id, std::move(cam));
  }

  // --- keyframes
  r.Begin("keyframes");
  const uint32_t num_keyframes = r.GetCount<uint32_t>("num_keyframes", 73);
  auto& keyframes = map.mutable_keyframes();
  for (uint32_t i = 0; i < num_keyframes; ++i) {
    r.Begin("keyframe record", i, r.pos());
    const size_t start = r.pos();
    Keyframe kf;
    kf.id = r.Get<uint32_t>("id");
    const std::string rec = "keyframe " + std::to_string(kf.id);
    r.Begin("keyframe", kf.id, start);
    if (kf.id == kInvalidKeyframeId) r.Fail("id", "reserved invalid id");
    if (!keyframes.empty() && kf.id <= keyframes.rbegin()->first) {
      r.Fail("id", kf.id == keyframes.rbegin()->first ? "duplicate keyframe id"
                                                     : "keyframe ids not in increasing order");
    }
    kf.camera_id = r.Get<uint32_t>("camera_id");
    if (cameras.count(kf.camera_id) == 0) {
      r.Fail("camera_id", "camera " + std::to_string(kf.camera_id) + " does not exist");
    }
    double q[4];
    for (int k = 0; k < 4; ++k) q[k] = r.GetFinite("rotation");
    kf.cam_from_world.rotation = Eigen::Quaterniond(q[3], q[0], q[1], q[2]);
    const double norm = kf.cam_from_world.rotation.norm();
    if (!(std::abs(norm - 1.0) <= 1e-6)) {
      r.Fail("rotation", "quaternion is not unit length (norm " + std::to_string(norm) + ")");
    }
    for (int k = 0; k < 3; ++k) kf.cam_from_world.translation[k] = r.GetFinite("translation");
    const uint8_t flags = r.Get<uint8_t>("flags");
    if (flags & ~3u) r.Fail("flags", "unknown flag bits " + std::to_string(flags));
    if (flags & 1) kf.timestamp_ns = r.Get<int64_t>("timestamp_ns");
    if (flags & 2) {
      Matrix6d cov;
      for (int rr = 0; rr < 6; ++rr)
        for (int c = 0; c < 6; ++c) cov(rr, c) = r.GetFinite("pose_covariance");
      kf.pose_covariance = cov;
    }
    kf.name = r.GetString("name");
    const uint32_t num_features = r.GetCount<uint32_t>("num_features", kFeatureRecordSize);
    const char* p = r.Raw(size_t{num_features} * kFeatureRecordSize, "features");
    const size_t features_start = r.pos() - size_t{num_features} * kFeatureRecordSize;
    kf.features.resize(num_features);
    for (uint32_t j = 0; j < num_features; ++j, p += kFeatureRecordSize) {
      Feature& f = kf.features[j];
      f.xy.x() = Load<double>(p);
      f.xy.y() = Load<double>(p + 8);
      const float scale = Load<float>(p + 16);
      const float orientation = Load<float>(p + 20);
      f.level = Load<uint8_t>(p + 24);
      const uint8_t fflags = Load<uint8_t>(p + 25);
      const bool bad_xy = !std::isfinite(f.xy.x()) || !std::isfinite(f.xy.y());
      if (bad_xy || (fflags & ~3u) || ((fflags & 1) && !std::isfinite(scale)) ||
          ((fflags & 2) && !std::isfinite(orientation))) {
        const std::string frec = "byte " + std::to_string(features_start + j * kFeatureRecordSize) +
                                 ": " + rec + " feature " + std::to_string(j);
        const char* field = bad_xy ? (std::isfinite(f.xy.x()) ? "y" : "x")
                            : (fflags & ~3u) ? "flags"
                            : ((fflags & 1) && !std::isfinite(scale)) ? "scale"
                                                                       : "orientation";
        throw InputError(source, frec, field,
                         (fflags & ~3u) && !bad_xy ? "unknown flag bits" : "not a finite number");
      }
      if (fflags & 1) f.scale = scale;
      if (fflags & 2) f.orientation = orientation;
    }
    keyframes.emplace_hint(keyframes.end(), kf.id, std::move(kf));
  }

  // --- points
  r.Begin("points");
  const uint64_t num_points = r.GetCount<uint64_t>("num_points", 48);
  auto& points = map.mutable_points();
  Keyframe* last_kf = nullptr;
  for (uint64_t i = 0; i < num_points; ++i) {
    const size_t record_start = r.pos();
    r.Begin("point record", i, record_start);
    const point3D_t id = r.Get<uint64_t>("id");
    r.Begin("point", id, record_start);
    auto fail = [&](const std::string& field, const std::string& message) {
      throw InputError(source, "byte " + std::to_string(record_start) + ": point " +
                                   std::to_string(id), field, message);
    };
    if (id == kInvalidPoint3DId) fail("id", "reserved invalid id");
    if (!points.empty() && id <= points.rbegin()->first) {
      fail("id", id == points.rbegin()->first ? "duplicate point id"
                                              : "point ids not in increasing order");
    }
    Point3D point;
    point.id = id;
    for (int k = 0; k < 3; ++k) {
      point.xyz[k] = r.Get<double>("xyz");
      if (!std::isfinite(point.xyz[k])) fail("xyz", "not a finite number");
    }
    for (int k = 0; k < 3; ++k) point.color[k] = r.Get<uint8_t>("color");
    const uint8_t pflags = r.Get<uint8_t>("flags");
    if (pflags & ~1u) fail("flags", "unknown flag bits " + std::to_string(pflags));
    point.error = r.Get<double>("error");
    if (!std::isfinite(point.error)) fail("error", "not a finite number");
    if (pflags & 1) {
      Eigen::Matrix3d cov;
      for (int rr = 0; rr < 3; ++rr)
        for (int c = 0; c < 3; ++c) {
          cov(rr, c) = r.Get<double>("covariance");
          if (!std::isfinite(cov(rr, c))) fail("covariance", "not a finite number");
        }
      point.covariance = cov;
    }
    const uint32_t track_length = r.GetCount<uint32_t>("track_length", kTrackElementSize);
    const char* t = r.Raw(size_t{track_length} * kTrackElementSize, "track");
    point.track.resize(track_length);
    for (uint32_t j = 0; j < track_length; ++j, t += kTrackElementSize) {
      TrackElement& e = point.track[j];
      e.keyframe_id = Load<uint32_t>(t);
      e.feature_idx = Load<uint32_t>(t + 4);
      if (last_kf == nullptr || last_kf->id != e.keyframe_id) {
        const auto it = keyframes.find(e.keyframe_id);
        if (it == keyframes.end()) {
          fail("track", "element " + std::to_string(j) + ": keyframe " +
                            std::to_string(e.keyframe_id) + " does not exist");
        }
        last_kf = &it->second;
      }
      if (e.feature_idx >= last_kf->features.size()) {
        fail("track", "element " + std::to_string(j) + ": feature index " +
                          std::to_string(e.feature_idx) + " out of range for keyframe " +
                          std::to_string(e.keyframe_id) + " (" +
                          std::to_string(last_kf->features.size()) + " features)");
      }
      Feature& f = last_kf->features[e.feature_idx];
      if (f.point3D_id != kInvalidPoint3DId) {
        fail("track", "element " + std::to_string(j) + ": feature " +
                          std::to_string(e.feature_idx) + " of keyframe " +
                          std::to_string(e.keyframe_id) + " is already observed by point " +
                          std::to_string(f.point3D_id));
      }
      f.point3D_id = id;
    }
    points.emplace_hint(points.end(), id, std::move(point));
  }
  if (r.remaining() != 0) {
    r.Begin("end");
    r.Fail("payload", std::to_string(r.remaining()) + " unexpected bytes after the last point");
  }
  return map;
}

}  // namespace

void WriteNativeMap(const Map& map, std::ostream& out) {
  EncodeNative(map, out);
  if (!out) throw InputError("", "", "", "write failed");
}

void WriteNativeMap(const Map& map, const std::string& path) {
  CheckWritable(map);  // before a file is created
  AtomicFileWriter writer(path);
  EncodeNative(map, writer.stream());
  writer.Commit();
}

Map ReadNativeMap(std::istream& in, const std::string& source) {
  std::string buffer;
  char chunk[1 << 16];
  while (in.read(chunk, sizeof(chunk)) || in.gcount() > 0) {
    buffer.append(chunk, static_cast<size_t>(in.gcount()));
  }
  return DecodeNative(buffer.data(), buffer.size(), source);
}

Map ReadNativeMap(const std::string& path) {
  // One read() of the whole file into an uninitialised buffer. Not mmap: a
  // mapped file that someone truncates while we decode raises SIGBUS, whereas
  // a short read here is just a truncated buffer, which the decoder reports
  // as a clean InputError. The copy costs ~1 ms per 10 MB, well below decoding.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw InputError(path, "", "", "cannot open file");
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st;
  if (::fstat(fd, &st) != 0) throw InputError(path, "", "", "cannot stat file");
  auto read_some = [&](char* dst, size_t want) -> size_t {
    for (;;) {
      const ssize_t n = ::read(fd, dst, want);
      if (n >= 0) return static_cast<size_t>(n);
      if (errno != EINTR) {
        throw InputError(path, "", "", std::string("read failed: ") + std::strerror(errno));
      }
    }
  };
  if (!S_ISREG(st.st_mode)) {
    // Pipes, character devices: read the same descriptor until end of file
    // (opening a FIFO a second time would wait for a new writer).
    std::string buffer;
    char chunk[1 << 16];
    for (size_t n; (n = read_some(chunk, sizeof(chunk))) > 0;) buffer.append(chunk, n);
    return DecodeNative(buffer.data(), buffer.size(), path);
  }
  const size_t size = static_cast<size_t>(st.st_size);
  std::unique_ptr<char[]> data(new char[size + 1]);
  size_t got = 0;
  while (got < size) {
    const size_t n = read_some(data.get() + got, size - got);
    if (n == 0) break;  // the file shrank while we read it: decode what is there
    got += n;
  }
  return DecodeNative(data.get(), got, path);
}

}  // namespace amloc
