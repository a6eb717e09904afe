// Native snapshot (.amap) tests: layout against the documented offsets,
// lossless and bit-identical round trips, and every kind of bad input.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <thread>

#include <sys/stat.h>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/map/map_io.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

std::string Encode(const Map& map) {
  std::ostringstream out;
  WriteNativeMap(map, out);
  return out.str();
}

Map Decode(const std::string& bytes, const std::string& source = "mem") {
  std::istringstream in(bytes);
  return ReadNativeMap(in, source);
}

// Rewrites payload size and checksum so that a patched payload reaches the
// record parser (as a consistent but malicious file would).
std::string Reseal(std::string bytes) {
  const uint64_t payload = bytes.size() - 32;
  std::memcpy(&bytes[16], &payload, 8);
  const uint64_t sum = NativeChecksum(bytes.data() + 32, payload);
  std::memcpy(&bytes[24], &sum, 8);
  return bytes;
}

template <typename T>
std::string Patch(std::string bytes, size_t offset, T value) {
  std::memcpy(&bytes[offset], &value, sizeof(T));
  return Reseal(bytes);
}

template <typename T>
T Peek(const std::string& bytes, size_t offset) {
  T v;
  std::memcpy(&v, bytes.data() + offset, sizeof(T));
  return v;
}

// The message of the InputError `f` throws ("" if it throws nothing).
template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// A tiny hand-built map whose byte layout is derived by hand from
// docs/snapshot-format.md:
//   header 32 | metadata 24+1+4+1 = 30 -> [32, 62)
//   num_cameras @62 | camera @66: id, model, width @74, height @78,
//     num_params @82, params @86 (4 doubles) -> 118
//   num_keyframes @118 | keyframe 1 @122: id, camera_id @126, qx @130, qy @138,
//     qz @146, qw @154, tx @162, ty @170, tz @178, flags @186, name_len @187,
//     name @191, num_features @192, features @196 (2 x 26) -> 248
//   keyframe 2 @248 (same layout, +126) -> 374
//   num_points @374 | point 5 @382: id, x @390, y @398, z @406, rgb @414,
//     flags @417, error @418, track_length @426, track @430 (2 x 8) -> 446
struct Tiny {
  static constexpr size_t kSize = 446;
  static constexpr size_t kCameraWidth = 74, kCameraFx = 86;
  static constexpr size_t kKf1 = 122, kKf1Qx = 130, kKf1Qw = 154, kKf1Ty = 170;
  static constexpr size_t kKf2 = 248;
  static constexpr size_t kKf1Feature1X = 196 + 26;
  static constexpr size_t kPoint = 382, kPointX = 390, kPointError = 418;
  static constexpr size_t kTrack0Kf = 430, kTrack1Kf = 438, kTrack1Feature = 442;
};

Map TinyMap() {
  Map map;
  map.metadata().source = "t";
  map.AddCamera(Camera::Pinhole(3, 640, 480, 500, 510, 320, 240));
  for (keyframe_t id : {1u, 2u}) {
    Keyframe kf;
    kf.id = id;
    kf.camera_id = 3;
    kf.name = id == 1 ? "a" : "b";
    kf.cam_from_world.translation = Eigen::Vector3d(0.1 * id, 0.2, 0.3);
    kf.features.resize(2);
    kf.features[0].xy = Eigen::Vector2d(10, 20);
    kf.features[1].xy = Eigen::Vector2d(30.5, 40.25);
    map.AddKeyframe(kf);
  }
  Point3D p;
  p.id = 5;
  p.xyz = Eigen::Vector3d(1, 2, 3);
  p.error = 0.5;
  map.AddPoint(p);
  map.AddObservation(5, {1, 1});
  map.AddObservation(5, {2, 0});
  return map;
}

// A small synthetic room with every optional field set to non-default values.
Map RichMap(uint64_t seed, int64_t landmarks) {
  SynthOptions o;
  o.seed = seed;
  o.num_landmarks = landmarks;
  o.num_keyframes = 4;
  o.pixel_noise = 0.7;
  o.keep_truth = false;
  Map map = SynthesizeRoom(o).map;
  map.metadata().up = Eigen::Vector3d(0.1, -0.2, 0.97).normalized();
  map.metadata().metric_scale = true;
  map.metadata().source = "unit test \xce\xbc";
  int k = 0;
  for (auto& [id, kf] : map.mutable_keyframes()) {
    ++k;
    if (k % 2 == 0) kf.timestamp_ns = -123456789012345LL * k;
    if (k != 3) kf.pose_covariance = Matrix6d::Identity() * (1e-4 * k) + Matrix6d::Constant(1e-7);
    for (size_t i = 0; i < kf.features.size(); ++i) {
      Feature& f = kf.features[i];
      if (i % 3 == 0) f.scale = 1.0f + 0.1f * static_cast<float>(i % 7);
      if (i % 4 == 1) f.orientation = -0.25f * static_cast<float>(i % 5);
    }
  }
  int n = 0;
  for (auto& [id, p] : map.mutable_points()) {
    p.color = Eigen::Matrix<uint8_t, 3, 1>(static_cast<uint8_t>(n), 200, static_cast<uint8_t>(255 - n % 256));
    if (n++ % 5 == 0) p.covariance = Eigen::Matrix3d::Identity() * 1e-3 + Eigen::Matrix3d::Constant(1e-6);
  }
  return map;
}

void ExpectSameMap(const Map& a, const Map& b) {
  EXPECT_EQ(a.metadata().up, b.metadata().up);
  EXPECT_EQ(a.metadata().metric_scale, b.metadata().metric_scale);
  EXPECT_EQ(a.metadata().source, b.metadata().source);
  ASSERT_EQ(a.cameras().size(), b.cameras().size());
  for (const auto& [id, ca] : a.cameras()) {
    const Camera& cb = b.camera(id);
    EXPECT_EQ(ca.model, cb.model);
    EXPECT_EQ(ca.width, cb.width);
    EXPECT_EQ(ca.height, cb.height);
    EXPECT_EQ(ca.params, cb.params);
  }
  ASSERT_EQ(a.keyframes().size(), b.keyframes().size());
  for (const auto& [id, ka] : a.keyframes()) {
    const Keyframe& kb = b.keyframe(id);
    EXPECT_EQ(ka.camera_id, kb.camera_id);
    EXPECT_EQ(ka.cam_from_world.rotation.coeffs(), kb.cam_from_world.rotation.coeffs());
    EXPECT_EQ(ka.cam_from_world.translation, kb.cam_from_world.translation);
    EXPECT_EQ(ka.timestamp_ns, kb.timestamp_ns);
    EXPECT_EQ(ka.pose_covariance.has_value(), kb.pose_covariance.has_value());
    if (ka.pose_covariance && kb.pose_covariance) {
      EXPECT_EQ(*ka.pose_covariance, *kb.pose_covariance);
    }
    EXPECT_EQ(ka.name, kb.name);
    ASSERT_EQ(ka.features.size(), kb.features.size());
    for (size_t i = 0; i < ka.features.size(); ++i) {
      const Feature& fa = ka.features[i];
      const Feature& fb = kb.features[i];
      EXPECT_EQ(fa.xy, fb.xy);
      EXPECT_EQ(fa.level, fb.level);
      EXPECT_EQ(fa.scale, fb.scale);
      EXPECT_EQ(fa.orientation, fb.orientation);
      EXPECT_EQ(fa.point3D_id, fb.point3D_id);
    }
  }
  ASSERT_EQ(a.points().size(), b.points().size());
  for (const auto& [id, pa] : a.points()) {
    const Point3D& pb = b.point(id);
    EXPECT_EQ(pa.xyz, pb.xyz);
    EXPECT_EQ(pa.color, pb.color);
    EXPECT_EQ(pa.error, pb.error);
    EXPECT_EQ(pa.track, pb.track);
    EXPECT_EQ(pa.covariance.has_value(), pb.covariance.has_value());
    if (pa.covariance && pb.covariance) {
      EXPECT_EQ(*pa.covariance, *pb.covariance);
    }
  }
}

TEST(NativeIo, TinyMapLayoutMatchesTheDocumentedOffsets) {
  const std::string bytes = Encode(TinyMap());
  ASSERT_EQ(bytes.size(), Tiny::kSize);
  EXPECT_EQ(bytes.substr(0, 8), "AMLOCMAP");
  EXPECT_EQ(Peek<uint32_t>(bytes, 8), 1u);                  // version
  EXPECT_EQ(Peek<uint32_t>(bytes, 12), 0u);                 // header flags
  EXPECT_EQ(Peek<uint64_t>(bytes, 16), Tiny::kSize - 32);   // payload size
  EXPECT_EQ(Peek<double>(bytes, 32 + 16), 1.0);             // up.z
  EXPECT_EQ(Peek<uint32_t>(bytes, 62), 1u);                 // num_cameras
  EXPECT_EQ(Peek<uint32_t>(bytes, 66), 3u);                 // camera id
  EXPECT_EQ(Peek<uint32_t>(bytes, 70), 1u);                 // PINHOLE = COLMAP id 1
  EXPECT_EQ(Peek<int32_t>(bytes, Tiny::kCameraWidth), 640);
  EXPECT_EQ(Peek<double>(bytes, Tiny::kCameraFx + 8), 510.0);  // fy
  EXPECT_EQ(Peek<uint32_t>(bytes, 118), 2u);                // num_keyframes
  EXPECT_EQ(Peek<uint32_t>(bytes, Tiny::kKf1), 1u);
  EXPECT_EQ(Peek<double>(bytes, Tiny::kKf1Qw), 1.0);        // identity rotation, w last
  EXPECT_EQ(Peek<double>(bytes, 162), 0.1);                 // tx
  EXPECT_EQ(Peek<uint8_t>(bytes, 186), 0u);                 // no optional fields
  EXPECT_EQ(Peek<uint32_t>(bytes, 187), 1u);                // name length
  EXPECT_EQ(bytes[191], 'a');
  EXPECT_EQ(Peek<uint32_t>(bytes, 192), 2u);                // num_features
  EXPECT_EQ(Peek<double>(bytes, Tiny::kKf1Feature1X), 30.5);
  EXPECT_EQ(Peek<double>(bytes, Tiny::kKf1Feature1X + 8), 40.25);
  EXPECT_EQ(Peek<uint32_t>(bytes, Tiny::kKf2), 2u);
  EXPECT_EQ(Peek<uint64_t>(bytes, 374), 1u);                // num_points
  EXPECT_EQ(Peek<uint64_t>(bytes, Tiny::kPoint), 5u);
  EXPECT_EQ(Peek<double>(bytes, Tiny::kPointX + 16), 3.0);  // z
  EXPECT_EQ(Peek<double>(bytes, Tiny::kPointError), 0.5);
  EXPECT_EQ(Peek<uint32_t>(bytes, 426), 2u);                // track length
  EXPECT_EQ(Peek<uint32_t>(bytes, Tiny::kTrack0Kf), 1u);
  EXPECT_EQ(Peek<uint32_t>(bytes, Tiny::kTrack0Kf + 4), 1u);
  EXPECT_EQ(Peek<uint32_t>(bytes, Tiny::kTrack1Kf), 2u);
  EXPECT_EQ(Peek<uint32_t>(bytes, Tiny::kTrack1Feature), 0u);
  // The checksum, recomputed here from its documented definition.
  uint64_t h = 0xcbf29ce484222325ULL;
  size_t i = 32;
  for (; i + 8 <= bytes.size(); i += 8) {
    h = (h ^ Peek<uint64_t>(bytes, i)) * 0x100000001b3ULL;
    h ^= h >> 29;
  }
  for (; i < bytes.size(); ++i) h = (h ^ static_cast<uint8_t>(bytes[i])) * 0x100000001b3ULL;
  EXPECT_EQ(Peek<uint64_t>(bytes, 24), h);
}

TEST(NativeIo, TinyMapReadsBack) {
  const Map map = Decode(Encode(TinyMap()));
  map.Validate();
  ExpectSameMap(map, TinyMap());
  EXPECT_EQ(map.keyframe(1).features[1].point3D_id, 5u);
  EXPECT_EQ(map.keyframe(1).features[0].point3D_id, kInvalidPoint3DId);
}

TEST(NativeIo, RoundTripIsLosslessAndBitIdentical) {
  for (uint64_t seed : {1, 2, 3}) {
    const Map original = RichMap(seed, 3000);
    ASSERT_GT(original.NumObservations(), 100u);
    const std::string first = Encode(original);
    const Map read = Decode(first);
    read.Validate();
    ExpectSameMap(original, read);
    EXPECT_EQ(Encode(read), first) << "seed " << seed;
  }
}

TEST(NativeIo, PointsWithoutObservationsRoundTrip) {
  // The smallest point record (no covariance, empty track) is 48 bytes; a
  // file made of them must not be mistaken for a corrupt count.
  Map map = TinyMap();
  for (point3D_t id = 10; id < 200; ++id) {
    Point3D p;
    p.id = id;
    p.xyz = Eigen::Vector3d(1.0 * id, 2, 3);
    map.AddPoint(p);
  }
  const std::string bytes = Encode(map);
  EXPECT_EQ(bytes.size(), Tiny::kSize + 190 * 48);
  const Map read = Decode(bytes);
  ExpectSameMap(map, read);
  EXPECT_EQ(Encode(read), bytes);
}

TEST(NativeIo, FileWriteIsAtomicAndReadsBack) {
  testing::TempDir dir;
  const std::string path = dir.File("room.amap");
  const Map original = RichMap(4, 300);
  WriteNativeMap(original, path);
  ExpectSameMap(original, ReadNativeMap(path));
  EXPECT_EQ(testing::ReadFile(path), Encode(original));
  // No temporary left beside the output.
  size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    (void)e;
    ++n;
  }
  EXPECT_EQ(n, 1u);
}

TEST(NativeIo, ReadsFromANamedPipe) {
  // Not a regular file: the reader streams it instead of reading st_size bytes.
  testing::TempDir dir;
  const std::string fifo = dir.File("map.fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const Map original = RichMap(3, 120);
  const std::string bytes = Encode(original);
  std::thread writer([&] {
    std::ofstream out(fifo, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  });
  const Map back = ReadNativeMap(fifo);
  writer.join();
  ExpectSameMap(original, back);
}

TEST(NativeIo, TruncationAtEveryOffsetIsAnInputError) {
  const std::string bytes = Encode(RichMap(5, 40));
  ASSERT_GT(bytes.size(), 500u);
  for (size_t len = 0; len < bytes.size(); ++len) {
    const std::string cut = bytes.substr(0, len);
    EXPECT_THROW(Decode(cut), InputError) << "cut at " << len;
    // The same cut with a header that agrees with it: the record parser must
    // notice the missing bytes itself.
    if (len >= 32) {
      EXPECT_THROW(Decode(Reseal(cut)), InputError) << "resealed cut at " << len;
    }
  }
}

TEST(NativeIo, EmptyWrongMagicFutureVersionTrailingDataAndCorruption) {
  const std::string good = Encode(TinyMap());
  EXPECT_NE(ErrorOf([] { Decode(""); }).find("empty file"), std::string::npos);
  std::string magic = good;
  magic[0] = 'X';
  EXPECT_NE(ErrorOf([&] { Decode(magic); }).find("field 'magic'"), std::string::npos);
  const std::string future = Patch<uint32_t>(good, 8, 2);
  const std::string msg = ErrorOf([&] { Decode(future, "f.amap"); });
  EXPECT_NE(msg.find("f.amap: byte 0: header: field 'version'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("version 2"), std::string::npos) << msg;
  EXPECT_NE(ErrorOf([&] { Decode(good + "x"); }).find("payload_size"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { Decode(Reseal(good + "x")); }).find("unexpected bytes"), std::string::npos);
  std::string corrupt = good;
  corrupt[300] ^= 0x10;
  EXPECT_NE(ErrorOf([&] { Decode(corrupt); }).find("checksum"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { Decode(Patch<uint32_t>(good, 12, 1)); }).find("header_flags"),
            std::string::npos);
}

TEST(NativeIo, NanAndInfAreRejectedWithRecordAndField) {
  const std::string good = Encode(TinyMap());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  std::string msg = ErrorOf([&] { Decode(Patch(good, Tiny::kKf1Feature1X, nan)); });
  EXPECT_NE(msg.find("byte " + std::to_string(Tiny::kKf1Feature1X) + ": keyframe 1 feature 1: field 'x'"),
            std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch(good, Tiny::kPointX, inf)); });
  EXPECT_NE(msg.find("byte 382: point 5: field 'xyz'"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch(good, Tiny::kKf1Ty, -inf)); });
  EXPECT_NE(msg.find("keyframe 1: field 'translation'"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch(good, Tiny::kCameraFx, nan)); });
  EXPECT_NE(msg.find("camera 3: field 'params'"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch(good, Tiny::kPointError, nan)); });
  EXPECT_NE(msg.find("field 'error'"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch(good, 32, nan)); });
  EXPECT_NE(msg.find("metadata: field 'up'"), std::string::npos) << msg;
}

TEST(NativeIo, DanglingAndDuplicateReferencesAreRejected) {
  const std::string good = Encode(TinyMap());
  std::string msg = ErrorOf([&] { Decode(Patch<uint32_t>(good, Tiny::kTrack1Kf, 99)); });
  EXPECT_NE(msg.find("point 5: field 'track'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("keyframe 99 does not exist"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch<uint32_t>(good, Tiny::kTrack1Feature, 2)); });
  EXPECT_NE(msg.find("out of range"), std::string::npos) << msg;
  // Second track element = first one: the same feature twice.
  std::string dup = good;
  std::memcpy(&dup[Tiny::kTrack1Kf], &good[Tiny::kTrack0Kf], 8);
  msg = ErrorOf([&] { Decode(Reseal(dup)); });
  EXPECT_NE(msg.find("already observed"), std::string::npos) << msg;
  // Keyframe 2 renamed to 1: a duplicate id.
  msg = ErrorOf([&] { Decode(Patch<uint32_t>(good, Tiny::kKf2, 1)); });
  EXPECT_NE(msg.find("byte 248: keyframe 1: field 'id'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("duplicate keyframe id"), std::string::npos) << msg;
  // A keyframe naming a camera that doesn't exist.
  msg = ErrorOf([&] { Decode(Patch<uint32_t>(good, Tiny::kKf1 + 4, 4)); });
  EXPECT_NE(msg.find("field 'camera_id'"), std::string::npos) << msg;
  // A huge feature count: rejected before any allocation.
  msg = ErrorOf([&] { Decode(Patch<uint32_t>(good, 192, 0xFFFFFFF0u)); });
  EXPECT_NE(msg.find("exceeds what the remaining"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch<uint64_t>(good, 374, ~uint64_t{0})); });
  EXPECT_NE(msg.find("num_points"), std::string::npos) << msg;
}

TEST(NativeIo, BadQuaternionsAndCamerasAreRejected) {
  const std::string good = Encode(TinyMap());
  std::string zero = good;
  for (int k = 0; k < 4; ++k) std::memset(&zero[Tiny::kKf1Qx + 8 * k], 0, 8);
  std::string msg = ErrorOf([&] { Decode(Reseal(zero)); });
  EXPECT_NE(msg.find("keyframe 1: field 'rotation'"), std::string::npos) << msg;
  // |q| = 1 + 2e-6: beyond the 1e-6 tolerance.
  msg = ErrorOf([&] { Decode(Patch(good, Tiny::kKf1Qw, 1.0 + 2e-6)); });
  EXPECT_NE(msg.find("field 'rotation'"), std::string::npos) << msg;
  // |q| = 1 + 5e-7 is accepted (and kept bit-exact).
  const Map ok = Decode(Patch(good, Tiny::kKf1Qw, 1.0 + 5e-7));
  EXPECT_EQ(ok.keyframe(1).cam_from_world.rotation.w(), 1.0 + 5e-7);
  msg = ErrorOf([&] { Decode(Patch(good, Tiny::kCameraFx, 0.0)); });
  EXPECT_NE(msg.find("camera 3: field 'params'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("focal"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch(good, Tiny::kCameraFx, -500.0)); });
  EXPECT_NE(msg.find("focal"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch<int32_t>(good, Tiny::kCameraWidth, 0)); });
  EXPECT_NE(msg.find("field 'width'"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch<int32_t>(good, Tiny::kCameraWidth + 4, -480)); });
  EXPECT_NE(msg.find("field 'height'"), std::string::npos) << msg;
  msg = ErrorOf([&] { Decode(Patch<uint32_t>(good, 70, 7)); });
  EXPECT_NE(msg.find("field 'model'"), std::string::npos) << msg;
}

TEST(NativeIo, ChecksumOfKnownInputs) {
  // Hand-evaluated from the definition: empty payload -> offset basis; one
  // zero word -> (basis * prime) ^ ((basis * prime) >> 29).
  EXPECT_EQ(NativeChecksum("", 0), 0xcbf29ce484222325ULL);
  const char zeros[8] = {};
  const uint64_t m = 0xcbf29ce484222325ULL * 0x100000001b3ULL;
  EXPECT_EQ(NativeChecksum(zeros, 8), m ^ (m >> 29));
  const uint64_t b = (0xcbf29ce484222325ULL ^ 0x61) * 0x100000001b3ULL;
  EXPECT_EQ(NativeChecksum("a", 1), b);
}

TEST(NativeIo, WriterRefusesInconsistentMaps) {
  Map map = TinyMap();
  map.mutable_keyframes().at(2).features[1].point3D_id = 5;  // not in the track
  std::ostringstream out;
  EXPECT_THROW(WriteNativeMap(map, out), InternalError);
  EXPECT_TRUE(out.str().empty());
}

}  // namespace
}  // namespace amloc
