// COLMAP text and binary import/export: round trips on the generator's scenes
// and on the real models in ../shared/datasets/colmap, the binary layout, and
// bad input.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/map/map_io.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

namespace fs = std::filesystem;

template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

Map SynthMap(uint64_t seed) {
  SynthOptions o;
  o.seed = seed;
  o.num_landmarks = 1500;
  o.num_keyframes = 5;
  o.pixel_noise = 0.3;
  o.keep_truth = false;
  return SynthesizeRoom(o).map;
}

// An independent reading of a COLMAP text file: data lines (not comments, not
// empty, except that the line after an image line is always its POINTS2D
// line) split into numbers with strtod. The image NAME is skipped.
using Record = std::vector<double>;
std::map<uint64_t, std::vector<Record>> ParseNumbers(const std::string& path, bool images) {
  std::ifstream in(path);
  std::map<uint64_t, std::vector<Record>> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    Record r;
    std::string tok;
    int i = 0;
    while (ss >> tok) {
      if (images && i == 9) break;  // NAME
      if (!images && path.find("cameras") != std::string::npos && i == 1) {
        ++i;
        continue;  // MODEL
      }
      r.push_back(std::strtod(tok.c_str(), nullptr));
      ++i;
    }
    const uint64_t id = static_cast<uint64_t>(r.at(0));
    out[id].push_back(r);
    if (images) {
      std::getline(in, line);
      std::istringstream ps(line);
      Record p;
      while (ps >> tok) p.push_back(std::strtod(tok.c_str(), nullptr));
      out[id].push_back(p);
    }
  }
  return out;
}

// Compares two COLMAP text models number by number. Quaternions (images,
// fields 1..4) are compared to `quat_tol` (the importer normalises them);
// everything else must be equal exactly.
void ExpectSameColmapText(const std::string& a, const std::string& b, double quat_tol) {
  for (const char* file : {"cameras.txt", "images.txt", "points3D.txt"}) {
    const bool images = std::string(file) == "images.txt";
    const auto ra = ParseNumbers(a + "/" + file, images);
    const auto rb = ParseNumbers(b + "/" + file, images);
    ASSERT_EQ(ra.size(), rb.size()) << file;
    ASSERT_FALSE(ra.empty()) << file;
    for (const auto& [id, recs] : ra) {
      ASSERT_TRUE(rb.count(id)) << file << " id " << id;
      const auto& other = rb.at(id);
      ASSERT_EQ(recs.size(), other.size());
      for (size_t k = 0; k < recs.size(); ++k) {
        ASSERT_EQ(recs[k].size(), other[k].size()) << file << " id " << id;
        for (size_t j = 0; j < recs[k].size(); ++j) {
          if (images && k == 0 && j >= 1 && j <= 4) {
            EXPECT_NEAR(recs[k][j], other[k][j], quat_tol) << file << " id " << id;
          } else {
            EXPECT_EQ(recs[k][j], other[k][j]) << file << " id " << id << " field " << j;
          }
        }
      }
    }
  }
}

void ExpectSameGeometry(const Map& a, const Map& b) {
  ASSERT_EQ(a.cameras().size(), b.cameras().size());
  for (const auto& [id, c] : a.cameras()) {
    EXPECT_EQ(c.params, b.camera(id).params);
    EXPECT_EQ(c.model, b.camera(id).model);
    EXPECT_EQ(c.width, b.camera(id).width);
  }
  ASSERT_EQ(a.keyframes().size(), b.keyframes().size());
  for (const auto& [id, k] : a.keyframes()) {
    const Keyframe& o = b.keyframe(id);
    EXPECT_EQ(k.cam_from_world.rotation.coeffs(), o.cam_from_world.rotation.coeffs());
    EXPECT_EQ(k.cam_from_world.translation, o.cam_from_world.translation);
    EXPECT_EQ(k.name, o.name);
    EXPECT_EQ(k.camera_id, o.camera_id);
    ASSERT_EQ(k.features.size(), o.features.size());
    for (size_t i = 0; i < k.features.size(); ++i) {
      EXPECT_EQ(k.features[i].xy, o.features[i].xy);
      EXPECT_EQ(k.features[i].point3D_id, o.features[i].point3D_id);
    }
  }
  ASSERT_EQ(a.points().size(), b.points().size());
  for (const auto& [id, p] : a.points()) {
    const Point3D& o = b.point(id);
    EXPECT_EQ(p.xyz, o.xyz);
    EXPECT_EQ(p.color, o.color);
    EXPECT_EQ(p.error, o.error);
    EXPECT_EQ(p.track, o.track);
  }
}

TEST(ColmapIo, SynthTextRoundTripKeepsEveryColmapField) {
  testing::TempDir dir;
  const Map original = SynthMap(1);
  ASSERT_GT(original.NumObservations(), 300u);
  WriteColmapText(original, dir.File("m"));
  const Map read = ReadColmapText(dir.File("m"));
  read.Validate();
  ExpectSameGeometry(original, read);
  // What COLMAP cannot store comes back as defaults.
  for (const auto& [id, kf] : read.keyframes()) {
    for (const Feature& f : kf.features) {
      EXPECT_EQ(f.level, 0);
      EXPECT_FALSE(f.scale.has_value());
    }
    EXPECT_FALSE(kf.timestamp_ns.has_value());
  }
  EXPECT_EQ(read.NumUnmappedFeatures(), original.NumUnmappedFeatures());
}

TEST(ColmapIo, TextToNativeToTextIsIdentical) {
  testing::TempDir dir;
  WriteColmapText(SynthMap(2), dir.File("a"));
  WriteNativeMap(ReadColmapText(dir.File("a")), dir.File("a.amap"));
  WriteColmapText(ReadNativeMap(dir.File("a.amap")), dir.File("b"));
  for (const char* f : {"cameras.txt", "images.txt", "points3D.txt"}) {
    EXPECT_EQ(testing::ReadFile(dir.File("a/") + f), testing::ReadFile(dir.File("b/") + f)) << f;
  }
  ExpectSameColmapText(dir.File("a"), dir.File("b"), 0.0);
}

TEST(ColmapIo, BinaryRoundTripAndLayout) {
  testing::TempDir dir;
  const Map original = SynthMap(3);
  WriteColmapBinary(original, dir.File("bin"));
  ExpectSameGeometry(original, ReadColmapBinary(dir.File("bin")));
  EXPECT_EQ(DetectMapFormat(dir.File("bin")), MapFormat::kColmapBinary);
  // cameras.bin: u64 count, then per camera i32 id, i32 model, u64 width,
  // u64 height, f64 params[] (PINHOLE: 4) = 56 bytes.
  const std::string cams = testing::ReadFile(dir.File("bin/cameras.bin"));
  ASSERT_EQ(cams.size(), 8 + 56 * original.cameras().size());
  uint64_t n;
  std::memcpy(&n, cams.data(), 8);
  EXPECT_EQ(n, original.cameras().size());
  uint64_t width;
  std::memcpy(&width, cams.data() + 16, 8);
  EXPECT_EQ(width, static_cast<uint64_t>(original.cameras().begin()->second.width));
  // images.bin: per image 4 + 7*8 + 4 + name + NUL + 8 + 24 per point2D.
  size_t expected = 8;
  for (const auto& [id, kf] : original.keyframes()) {
    expected += 64 + kf.name.size() + 1 + 8 + 24 * kf.features.size();
  }
  EXPECT_EQ(testing::ReadFile(dir.File("bin/images.bin")).size(), expected);
  // points3D.bin: per point 8 + 24 + 3 + 8 + 8 + 8 per track element.
  expected = 8 + 51 * original.points().size() + 8 * original.NumObservations();
  EXPECT_EQ(testing::ReadFile(dir.File("bin/points3D.bin")).size(), expected);
}

TEST(ColmapIo, BinaryTruncatedAtEveryOffsetIsAnInputError) {
  SynthOptions o;
  o.seed = 4;
  o.num_landmarks = 30;
  o.num_keyframes = 3;
  o.keep_truth = false;
  std::string c, i, p;
  FormatColmapBinary(SynthesizeRoom(o).map, &c, &i, &p);
  ASSERT_GT(i.size(), 200u);
  EXPECT_NO_THROW(ParseColmapBinary(c, i, p, "m"));
  for (size_t len = 0; len < c.size(); ++len) {
    EXPECT_THROW(ParseColmapBinary(c.substr(0, len), i, p, "m"), InputError) << len;
  }
  for (size_t len = 0; len < i.size(); ++len) {
    EXPECT_THROW(ParseColmapBinary(c, i.substr(0, len), p, "m"), InputError) << len;
  }
  for (size_t len = 0; len < p.size(); ++len) {
    EXPECT_THROW(ParseColmapBinary(c, i, p.substr(0, len), "m"), InputError) << len;
  }
}

void RealModelRoundTrip(const std::string& model) {
  testing::TempDir dir;
  const Map map = ReadColmapText(model);
  map.Validate();
  WriteNativeMap(map, dir.File("m.amap"));
  const Map native = ReadNativeMap(dir.File("m.amap"));
  WriteColmapText(native, dir.File("out"));
  // Same numbers as the original files: quaternions to the original's
  // printed precision (6 significant digits), everything else exactly.
  ExpectSameColmapText(model, dir.File("out"), 2e-6);
  // And the binary path gives the same map as the text path.
  WriteColmapBinary(native, dir.File("bin"));
  ExpectSameGeometry(map, ReadColmapBinary(dir.File("bin")));
}

TEST(ColmapIo, RealModelArColmap7RoundTrips) {
  AMLOC_REQUIRE_DATASET(model, "colmap/ar-colmap-7");
  const Map map = ReadColmapText(model);
  // Counts from the file's own header comments.
  EXPECT_EQ(map.keyframes().size(), 7u);
  EXPECT_EQ(map.points().size(), 2707u);
  EXPECT_NEAR(static_cast<double>(map.NumObservations()) / map.points().size(), 3.65571, 1e-5);
  EXPECT_NEAR(static_cast<double>(map.NumObservations()) / 7, 1413.71, 1e-2);
  RealModelRoundTrip(model);
}

TEST(ColmapIo, RealModelTable14RoundTrips) {
  AMLOC_REQUIRE_DATASET(model, "colmap/table-14");
  const Map map = ReadColmapText(model);
  EXPECT_EQ(map.keyframes().size(), 14u);
  EXPECT_EQ(map.cameras().size(), 14u);
  EXPECT_NEAR(static_cast<double>(map.NumObservations()) / 14, 1141.93, 1e-2);
  RealModelRoundTrip(model);
}

struct TextModel {
  std::string cameras = "# c\n1 PINHOLE 640 480 500 500 320 240\n";
  std::string images =
      "# i\n"
      "1 1 0 0 0 0.1 0.2 0.3 1 a.png\n"
      "10 20 -1 30 40 7\n"
      "2 0.7071067811865476 0 0.7071067811865476 0 1 2 3 1 b c.png\n"
      "50 60 7\n";
  std::string points = "# p\n7 1 2 3 255 0 10 0.5 1 1 2 0\n";
  Map Parse() const { return ParseColmapText(cameras, images, points, "m"); }
};

TEST(ColmapIo, HandWrittenModelParses) {
  const Map map = TextModel().Parse();
  map.Validate();
  EXPECT_EQ(map.keyframe(2).name, "b c.png");
  EXPECT_EQ(map.keyframe(1).features.size(), 2u);
  EXPECT_EQ(map.keyframe(1).features[0].point3D_id, kInvalidPoint3DId);
  EXPECT_EQ(map.keyframe(1).features[1].point3D_id, 7u);
  EXPECT_EQ(map.point(7).track.size(), 2u);
  EXPECT_EQ(map.point(7).color[0], 255);
  EXPECT_EQ(map.keyframe(2).cam_from_world.translation, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(map.keyframe(1).cam_from_world.rotation.w(), 1.0);
}

TEST(ColmapIo, BadTextInputNamesFileLineAndField) {
  TextModel m;
  m.images = "# i\n1 1 0 0 0 0.1 0.2 1 a.png\n10 20 -1\n";  // TZ missing -> 9 fields incl. name
  std::string msg = ErrorOf([&] { m.Parse(); });
  // 9 fields: the name is taken as CAMERA_ID.
  EXPECT_NE(msg.find("m/images.txt: line 2: field 'CAMERA_ID'"), std::string::npos) << msg;
  m = TextModel();
  m.images = "1 1 0 0 0 0.1 0.2\n\n";
  msg = ErrorOf([&] { m.Parse(); });
  EXPECT_NE(msg.find("m/images.txt: line 1: field 'TZ'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("too few fields"), std::string::npos) << msg;

  m = TextModel();
  m.cameras = "1 OPENCV_FISHEYE 640 480 500 500 320 240 0 0 0 0\n";
  msg = ErrorOf([&] { m.Parse(); });
  EXPECT_NE(msg.find("OPENCV_FISHEYE"), std::string::npos) << msg;
  EXPECT_NE(msg.find("field 'MODEL'"), std::string::npos) << msg;

  m = TextModel();
  m.cameras = "1 PINHOLE 640 480 0 500 320 240\n";
  msg = ErrorOf([&] { m.Parse(); });
  EXPECT_NE(msg.find("focal"), std::string::npos) << msg;
  m.cameras = "1 PINHOLE 0 480 500 500 320 240\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("field 'WIDTH'"), std::string::npos);
  m.cameras = "1 PINHOLE 640 480 500 500 320\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("field 'PARAMS'"), std::string::npos);
  m.cameras = "1 PINHOLE 640\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("field 'HEIGHT'"), std::string::npos);

  m = TextModel();
  m.images = "1 0 0 0 0 0.1 0.2 0.3 1 a.png\n\n";
  msg = ErrorOf([&] { m.Parse(); });
  EXPECT_NE(msg.find("norm"), std::string::npos) << msg;
  m.images = "1 1 0 0 0 nan 0.2 0.3 1 a.png\n\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("field 'TX'"), std::string::npos);
  m.images = "1 1 0 0 0 0.1 0.2 0.3 9 a.png\n\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("camera 9 does not exist"), std::string::npos);

  m = TextModel();
  m.points = "7 1 2 inf 255 0 10 0.5 1 1 2 0\n";
  msg = ErrorOf([&] { m.Parse(); });
  EXPECT_NE(msg.find("m/points3D.txt: line 1: field 'Z'"), std::string::npos) << msg;
  m.points = "7 1 2 3 255 0 10 0.5 1 1 3 0\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("image 3 does not exist"), std::string::npos);
  m.points = "7 1 2 3 255 0 10 0.5 1 5 2 0\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("out of range"), std::string::npos);
  m.points = "7 1 2 3 255 0 10 0.5 1 1 1 1 2 0\n";  // the same point2D twice
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("listed twice"), std::string::npos);
  m.points = "7 1 2 3 255 0 10 0.5 1 1\n";  // image 2's point2D claims 7, the track doesn't
  msg = ErrorOf([&] { m.Parse(); });
  EXPECT_NE(msg.find("image 2 point2D 0"), std::string::npos) << msg;
  m.points = "7 1 2 3 255 0 10 0.5 1 1 2 0\n7 1 2 3 255 0 10 0.5\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("duplicate point id"), std::string::npos);
  m.points = "7 1 2 3 255 0 10\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("field 'ERROR'"), std::string::npos);

  m = TextModel();
  m.images += "1 1 0 0 0 0 0 0 1 dup.png\n\n";
  EXPECT_NE(ErrorOf([&] { m.Parse(); }).find("duplicate image id"), std::string::npos);
}

TEST(ColmapIo, ReadersNameTheMissingFile) {
  testing::TempDir dir;
  fs::create_directories(dir.File("m"));
  const std::string msg = ErrorOf([&] { ReadColmapText(dir.File("m")); });
  EXPECT_NE(msg.find("cameras.txt"), std::string::npos) << msg;
}

TEST(ColmapIo, FailedDirectoryWriteLeavesNothing) {
  testing::TempDir dir;
  Map map = SynthMap(5);
  map.mutable_keyframes().begin()->second.name = "bad\nname";
  EXPECT_THROW(WriteColmapText(map, dir.File("out")), InputError);
  EXPECT_FALSE(fs::exists(dir.File("out")));
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

}  // namespace
}  // namespace amloc
