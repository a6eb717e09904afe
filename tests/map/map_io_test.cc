// Format names, detection, output-format rule and dispatch (map_io.h).
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/map/map_io.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

namespace fs = std::filesystem;

Map SmallMap() {
  SynthOptions o;
  o.seed = 11;
  o.num_landmarks = 300;
  o.num_keyframes = 3;
  o.keep_truth = false;
  return SynthesizeRoom(o).map;
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

TEST(MapIo, FormatNamesRoundTrip) {
  for (MapFormat f : {MapFormat::kNative, MapFormat::kColmapText, MapFormat::kColmapBinary,
                      MapFormat::kBal}) {
    EXPECT_EQ(MapFormatFromName(MapFormatName(f)), f);
  }
  EXPECT_EQ(MapFormatName(MapFormat::kColmapBinary), "colmap-bin");
  EXPECT_FALSE(MapFormatFromName("ply").has_value());
}

TEST(MapIo, OutputFormatRule) {
  EXPECT_EQ(OutputMapFormat("out/room.amap", std::nullopt), MapFormat::kNative);
  EXPECT_EQ(OutputMapFormat("out/model", std::nullopt), MapFormat::kColmapText);
  EXPECT_EQ(OutputMapFormat("out/model/", std::nullopt), MapFormat::kColmapText);
  EXPECT_EQ(OutputMapFormat("room.amap", std::string("colmap-bin")), MapFormat::kColmapBinary);
  EXPECT_EQ(OutputMapFormat("model", std::string("native")), MapFormat::kNative);
  EXPECT_THROW(OutputMapFormat("room.txt", std::nullopt), InputError);
  EXPECT_THROW(OutputMapFormat("model", std::string("bal")), InputError);
  EXPECT_THROW(OutputMapFormat("model", std::string("ply")), InputError);
}

TEST(MapIo, DetectsEveryFormatFromWhatItIs) {
  testing::TempDir dir;
  const Map map = SmallMap();
  WriteMap(map, dir.File("a.amap"), MapFormat::kNative);
  WriteMap(map, dir.File("txt"), MapFormat::kColmapText);
  WriteMap(map, dir.File("bin"), MapFormat::kColmapBinary);
  // A native snapshot is detected by its magic, whatever its name.
  fs::copy_file(dir.File("a.amap"), dir.File("snapshot.dat"));
  WriteText(dir.File("p.txt"), "\n1 1 1\n0 0 1.0 2.0\n0\n0\n0\n0\n0\n-5\n100\n0\n0\n0 0 -1\n");
  EXPECT_EQ(DetectMapFormat(dir.File("a.amap")), MapFormat::kNative);
  EXPECT_EQ(DetectMapFormat(dir.File("snapshot.dat")), MapFormat::kNative);
  EXPECT_EQ(DetectMapFormat(dir.File("txt")), MapFormat::kColmapText);
  EXPECT_EQ(DetectMapFormat(dir.File("bin")), MapFormat::kColmapBinary);
  EXPECT_EQ(DetectMapFormat(dir.File("p.txt")), MapFormat::kBal);

  MapFormat detected;
  for (const char* name : {"a.amap", "txt", "bin"}) {
    const Map read = ReadMap(dir.File(name), &detected);
    EXPECT_EQ(read.NumObservations(), map.NumObservations()) << name;
    EXPECT_EQ(read.NumUnmappedFeatures(), map.NumUnmappedFeatures()) << name;
  }
  EXPECT_EQ(detected, MapFormat::kColmapBinary);
  EXPECT_EQ(ReadMap(dir.File("p.txt"), &detected).NumObservations(), 1u);
  EXPECT_EQ(detected, MapFormat::kBal);
}

TEST(MapIo, UndetectableInputsAreInputErrors) {
  testing::TempDir dir;
  WriteText(dir.File("empty"), "");
  WriteText(dir.File("junk"), "hello world\n");
  fs::create_directories(dir.File("emptydir"));
  auto message = [](const std::string& path) {
    try {
      ReadMap(path);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message(dir.File("empty")), dir.File("empty") + ": empty file");
  EXPECT_NE(message(dir.File("junk")).find("unknown map format"), std::string::npos);
  EXPECT_NE(message(dir.File("emptydir")).find("not a COLMAP model"), std::string::npos);
  EXPECT_NE(message(dir.File("missing")).find("no such file"), std::string::npos);
}

TEST(MapIo, WriteMapReplacesAtomicallyAndStripsTrailingSlash) {
  testing::TempDir dir;
  const Map map = SmallMap();
  WriteMap(map, dir.File("m") + "/", MapFormat::kColmapText);
  EXPECT_TRUE(fs::is_regular_file(dir.File("m/images.txt")));
  WriteMap(map, dir.File("m"), MapFormat::kColmapText);  // replaces the folder
  size_t entries = 0;
  for (const auto& e : fs::directory_iterator(dir.path())) {
    (void)e;
    ++entries;
  }
  EXPECT_EQ(entries, 1u);  // no temporaries left behind
  EXPECT_THROW(WriteMap(map, dir.File("nodir/x.amap"), MapFormat::kNative), InputError);
  EXPECT_FALSE(fs::exists(dir.File("nodir")));
  EXPECT_THROW(WriteMap(map, dir.File("x"), MapFormat::kBal), InputError);
}

}  // namespace
}  // namespace amloc
