// Map I/O throughput: native snapshot save/load on a synthetic map with about
// 10^6 observations, with COLMAP text and binary for comparison. Counters:
//   obs_per_s    observations per second (the map's observations / time)
//   MB_per_s     file bytes per second
//   peak_rss_MB  the process's VmHWM after the benchmark (it includes the map
//                held by the benchmark itself, ~ the "resident" line printed at
//                start-up)
// Environment: AMLOC_BENCH_LANDMARKS overrides the landmark count (default
// 2,800,000, which gives ~10^6 observations with 6 keyframes).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <unistd.h>

#include <benchmark/benchmark.h>

#include "amloc/map/map_io.h"
#include "amloc/map/synthetic.h"

namespace {

namespace fs = std::filesystem;

// Peak resident set size (VmHWM) of this process, MB.
double PeakRssMb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::atof(line.c_str() + 6) / 1024.0;
  }
  return 0;
}

struct Fixture {
  amloc::Map map;
  std::string dir;
  size_t observations = 0;
};

const Fixture& Get() {
  static const std::unique_ptr<Fixture> f = [] {
    auto fx = std::make_unique<Fixture>();
    amloc::SynthOptions o;
    o.seed = 1;
    o.num_keyframes = 6;
    o.num_landmarks = 2800000;
    if (const char* env = std::getenv("AMLOC_BENCH_LANDMARKS")) o.num_landmarks = std::atoll(env);
    o.pixel_noise = 0.5;
    o.keep_truth = false;
    fx->map = amloc::SynthesizeRoom(o).map;
    fx->observations = fx->map.NumObservations();
    fx->dir = (fs::temp_directory_path() / ("amloc_bench_map_io." + std::to_string(::getpid()))).string();
    fs::create_directories(fx->dir);
    std::fprintf(stderr,
                 "bench_map_io: %zu keyframes, %zu points, %zu observations, %zu features; "
                 "resident %.0f MB\n",
                 fx->map.keyframes().size(), fx->map.points().size(), fx->observations,
                 fx->map.NumFeatures(), PeakRssMb());
    return fx;
  }();
  return *f;
}

uintmax_t SizeOf(const std::string& path) {
  if (fs::is_directory(path)) {
    uintmax_t n = 0;
    for (const auto& e : fs::directory_iterator(path)) n += e.file_size();
    return n;
  }
  return fs::file_size(path);
}

void Report(benchmark::State& state, const std::string& path) {
  const Fixture& f = Get();
  state.counters["obs_per_s"] = benchmark::Counter(
      static_cast<double>(f.observations), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["MB_per_s"] = benchmark::Counter(static_cast<double>(SizeOf(path)) / 1e6,
                                                  benchmark::Counter::kIsIterationInvariantRate);
  state.counters["observations"] = static_cast<double>(f.observations);
  state.counters["file_MB"] = static_cast<double>(SizeOf(path)) / 1e6;
  state.counters["peak_rss_MB"] = PeakRssMb();
}

void BM_Save(benchmark::State& state, amloc::MapFormat format, const char* name) {
  const Fixture& f = Get();
  const std::string path = f.dir + "/" + name;
  for (auto _ : state) {
    amloc::WriteMap(f.map, path, format);
  }
  Report(state, path);
}

void BM_Load(benchmark::State& state, amloc::MapFormat format, const char* name) {
  const Fixture& f = Get();
  const std::string path = f.dir + "/" + name;
  amloc::WriteMap(f.map, path, format);
  for (auto _ : state) {
    amloc::Map map = amloc::ReadMap(path);
    benchmark::DoNotOptimize(map);
  }
  Report(state, path);
}

BENCHMARK_CAPTURE(BM_Save, native, amloc::MapFormat::kNative, "map.amap")
    ->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_CAPTURE(BM_Load, native, amloc::MapFormat::kNative, "map.amap")
    ->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_CAPTURE(BM_Save, colmap_bin, amloc::MapFormat::kColmapBinary, "bin")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Load, colmap_bin, amloc::MapFormat::kColmapBinary, "bin")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Save, colmap_text, amloc::MapFormat::kColmapText, "txt")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Load, colmap_text, amloc::MapFormat::kColmapText, "txt")
    ->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  Get();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::error_code ec;
  fs::remove_all(Get().dir, ec);
  return 0;
}
