// Writes seed corpora for the fuzz harnesses into <dir>/{native,colmap_text,
// colmap_bin,bal}/: small synthetic rooms (a few seeds, sparse texture, few
// landmarks, with and without optional fields) in every format; and into
// <dir>/{poses,world,octomap,mavlink,tello}/ for the flight's inputs: goal
// files and pose strings, the built-in worlds (copied from DIR_WORLDS, the
// second argument) plus small worlds of every texture and surface type, the
// OctoMaps of two small synthetic rooms, one frame of every MAVLink message
// the codec knows, and Tello datagrams and commands.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "amloc/map/map_io.h"
#include "amloc/map/synthetic.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/online/mavlink_codec.h"

namespace {

void WriteFile(const std::string& path, const std::string& data) {
  std::ofstream out(path, std::ios::binary);
  out.write(data.data(), static_cast<std::streamsize>(data.size()));
}

void WriteFlightSeeds(const std::filesystem::path& dir, const std::filesystem::path& worlds) {
  namespace fs = std::filesystem;
  namespace mav = amloc::online::mavlink;
  const std::string sep = "\n@@@\n";
  // Goal files (pose CSV) and pose strings.
  WriteFile((dir / "poses" / "goals").string(),
            "id,tx,ty,tz,qw,qx,qy,qz\n1,2.5,0,1.2,1,0,0,0\n2,2.5,1.5,1.2,0.7071067811865476,0,0,"
            "0.7071067811865476\n" + sep + "1.5,-0.25,1.2,0,0,0,1");
  WriteFile((dir / "poses" / "one").string(),
            "id,tx,ty,tz,qw,qx,qy,qz\n7,-4,0,1.2,0,0,0,1\n" + sep + "0,0,1,1,0,0,0");
  // Worlds: the built-in ones, and one of every texture type and surface.
  for (const auto& e : fs::directory_iterator(worlds)) {
    if (e.path().extension() != ".yaml") continue;
    std::ifstream in(e.path());
    std::stringstream ss;
    ss << in.rdbuf();
    WriteFile((dir / "world" / e.path().stem()).string(), ss.str());
  }
  WriteFile((dir / "world" / "every_type").string(),
            "format: amloc-world\nversion: 1\nname: t\ntexel_size: 0.01\n"
            "start: {position: [0, 0, 1], yaw_deg: 30}\n"
            "textures:\n"
            "  u: {type: uniform, base: 0.5, feature_density: 2}\n"
            "  b: {type: blobs, base: 0.5, contrast: 0.3, density: 2, radius: [0.05, 0.1], "
            "shapes: squares, seed: 3}\n"
            "  c: {type: checker, cell: 0.2, contrast: 0.4}\n"
            "  n: {type: noise, cell: 0.5, contrast: 0.2, seed: 2}\n"
            "  m: {type: marks, marks: [[0.5, 0.5, 0.1], [1, 1, 0.2]], contrast: 0.3}\n"
            "surfaces:\n"
            "  - {type: room, min: [-3, -3, 0], max: [3, 3, 2.5], texture: b, "
            "floor_texture: c, ceiling_texture: n}\n"
            "  - {type: box, name: crate, min: [1, 1, 0], max: [1.5, 1.6, 0.8], texture: m}\n"
            "  - {type: plane, name: poster, origin: [2.9, -1, 0.5], u: [0, 1, 0], "
            "v: [0, 0, 1], texture: u}\n");
  WriteFile((dir / "world" / "generator").string(),
            "format: amloc-world\nversion: 1\nname: g\n"
            "generator: {type: random, seed: 4, size: [6, 8], height: [2.5, 3], "
            "obstacles: [1, 3], max_obstacle_size: 1.0, start_clearance: 1.5, density: [2, 5]}\n");
  // MAVLink: one frame of each message, concatenated, and each alone.
  std::string all;
  int seq = 0;
  for (uint32_t id : {0u, 30u, 32u, 76u, 77u, 84u, 102u, 105u, 253u}) {
    const mav::MessageInfo* info = mav::FindMessage(id);
    mav::Frame f;
    f.seq = static_cast<uint8_t>(seq++);
    f.sysid = 1;
    f.compid = 1;
    f.msgid = id;
    f.payload.resize(info->max_length);
    for (size_t i = 0; i < f.payload.size(); ++i) f.payload[i] = static_cast<uint8_t>(i * 7 + id);
    const std::vector<uint8_t> bytes = mav::EncodeFrame(f);
    const std::string frame(bytes.begin(), bytes.end());
    WriteFile((dir / "mavlink" / info->name).string(), std::string(1, '\x05') + frame);
    all += frame;
  }
  WriteFile((dir / "mavlink" / "all").string(), std::string(1, '\x10') + all);
  // Tello: a state datagram, a reply, an rc and a go command.
  WriteFile((dir / "tello" / "flight").string(),
            "pitch:0;roll:0;yaw:-12;vgx:0;vgy:0;vgz:0;templ:60;temph:63;tof:110;h:100;bat:87;"
            "baro:12.34;time:5;agx:-1.00;agy:2.00;agz:-999.00;\r\n" + sep + "ok\r\n" + sep +
            "rc -20 35 0 100" + sep + "go 50 -20 30 60");
  WriteFile((dir / "tello" / "error").string(),
            "mid:-1;x:0;y:0;z:0;" + sep + "error Motor stop" + sep + "rc 0 0 0 0" + sep +
            "go 500 500 500 100");
}

}  // namespace

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  if (argc != 3) {
    std::fprintf(stderr, "usage: fuzz_seeds DIR DIR_WORLDS\n");
    return 2;
  }
  const fs::path dir = argv[1];
  for (const char* sub :
       {"native", "colmap_text", "colmap_bin", "bal", "poses", "world", "octomap", "mavlink",
        "tello"}) {
    fs::create_directories(dir / sub);
  }
  const std::string sep = "\n@@@\n";
  for (int seed = 1; seed <= 4; ++seed) {
    amloc::SynthOptions o;
    o.seed = seed;
    o.texture = amloc::TextureDensity::kSparse;
    o.num_landmarks = 20 + 10 * seed;
    o.num_keyframes = 2 + seed;
    o.pixel_noise = 0.5;
    o.keep_truth = false;
    amloc::Map map = amloc::SynthesizeRoom(o).map;
    map.metadata().source = "seed " + std::to_string(seed);
    if (seed % 2 == 0) {
      // Exercise the optional fields.
      int k = 0;
      for (auto& [id, kf] : map.mutable_keyframes()) {
        kf.timestamp_ns = 1000000000LL * (++k);
        kf.pose_covariance = amloc::Matrix6d::Identity() * 1e-4;
        for (auto& f : kf.features) {
          f.scale = 1.2f;
          f.orientation = 0.5f;
        }
      }
      for (auto& [id, p] : map.mutable_points()) p.covariance = Eigen::Matrix3d::Identity() * 1e-3;
      map.metadata().metric_scale = true;
    }
    const std::string name = "seed" + std::to_string(seed);
    std::ostringstream native;
    amloc::WriteNativeMap(map, native);
    WriteFile((dir / "native" / name).string(), native.str());
    std::string c, i, p;
    amloc::FormatColmapText(map, &c, &i, &p);
    WriteFile((dir / "colmap_text" / name).string(), c + sep + i + sep + p);
    amloc::FormatColmapBinary(map, &c, &i, &p);
    WriteFile((dir / "colmap_bin" / name).string(), c + sep + i + sep + p);
    if (seed <= 2) {
      // A coarse OctoMap (0.5 m cells) keeps the seed small.
      amloc::OccupancyOptions oo;
      oo.resolution = 0.5;
      std::ostringstream bt;
      amloc::OccupancyMap::FromMap(map, oo).WriteBinary(bt);
      WriteFile((dir / "octomap" / name).string(), bt.str());
    }
  }
  // BAL: a tiny hand-written problem (2 cameras, 2 points, 3 observations).
  WriteFile((dir / "bal" / "tiny").string(),
            "2 2 3\n0 0 -3.3e+02 2.6e+02\n1 0 -1.9e+02 1.6e+02\n0 1 1.0e+01 -2.0e+01\n"
            "0.01\n-0.02\n0.03\n0.1\n0.2\n-1.5\n400\n-1e-7\n1e-13\n"
            "-0.01\n0.02\n0.01\n0.3\n0.1\n-1.4\n410\n-2e-7\n2e-13\n"
            "0.5\n-0.3\n-6.0\n1.0\n0.2\n-7.0\n");
  WriteFlightSeeds(dir, argv[2]);
  std::printf("seed corpora written to %s\n", dir.c_str());
  return 0;
}
