// Writes seed corpora for the fuzz harnesses into <dir>/{native,colmap_text,
// colmap_bin,bal}/: small synthetic rooms (a few seeds, sparse texture, few
// landmarks, with and without optional fields) in every format.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "amloc/map/map_io.h"
#include "amloc/map/synthetic.h"

namespace {

void WriteFile(const std::string& path, const std::string& data) {
  std::ofstream out(path, std::ios::binary);
  out.write(data.data(), static_cast<std::streamsize>(data.size()));
}

}  // namespace

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds DIR\n");
    return 2;
  }
  const fs::path dir = argv[1];
  for (const char* sub : {"native", "colmap_text", "colmap_bin", "bal"}) {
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
  }
  // BAL: a tiny hand-written problem (2 cameras, 2 points, 3 observations).
  WriteFile((dir / "bal" / "tiny").string(),
            "2 2 3\n0 0 -3.3e+02 2.6e+02\n1 0 -1.9e+02 1.6e+02\n0 1 1.0e+01 -2.0e+01\n"
            "0.01\n-0.02\n0.03\n0.1\n0.2\n-1.5\n400\n-1e-7\n1e-13\n"
            "-0.01\n0.02\n0.01\n0.3\n0.1\n-1.4\n410\n-2e-7\n2e-13\n"
            "0.5\n-0.3\n-6.0\n1.0\n0.2\n-7.0\n");
  std::printf("seed corpora written to %s\n", dir.c_str());
  return 0;
}
