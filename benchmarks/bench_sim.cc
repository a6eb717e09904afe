// Simulator throughput: frames/s of the ray-casting renderer at the AR.Drone
// resolution (640 x 360) with 1 and 2 threads and with the scalar kernels, the texture baking cost,
// and the feature-level mode's cost per frame.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "amloc/sim/features.h"
#include "amloc/sim/render.h"
#include "amloc/sim/vehicle.h"
#include "amloc/sim/world.h"

namespace {

using namespace amloc;
using namespace amloc::sim;

const World& Lab() {
  static const World w = LoadWorld(std::string(AMLOC_SOURCE_DIR) + "/datasets/worlds/lab.yaml");
  return w;
}
const World& Stairs() {
  static const World w = LoadWorld(std::string(AMLOC_SOURCE_DIR) + "/datasets/worlds/stairs.yaml");
  return w;
}
const World& RichRandom() {
  static const World w = [] {
    RandomWorldOptions o;
    o.seed = 3;
    o.min_obstacles = o.max_obstacles = 8;
    o.min_density = o.max_density = 20.0;
    return GenerateRandomWorld(o);
  }();
  return w;
}

// The forward camera turning in place at the start (a 360 degree turn in
// 36 frames), so every frame sees a different part of the world.
Rigid3d TurnPose(const World& w, int64_t i) {
  const double yaw = w.start_yaw + 2.0 * M_PI * static_cast<double>(i % 36) / 36.0;
  return ForwardCamFromBody() * WorldFromBody(w.start_position, yaw).Inverse();
}

void RenderBench(benchmark::State& state, const World& world, bool scalar_kernels = false) {
  static std::unique_ptr<Renderer> lab_r, stairs_r, random_r;
  std::unique_ptr<Renderer>& r =
      &world == &Lab() ? lab_r : (&world == &Stairs() ? stairs_r : random_r);
  if (!r) r = std::make_unique<Renderer>(world);
  const Camera cam = ArDroneFrontCamera();
  RenderOptions o;
  o.num_threads = static_cast<int>(state.range(0));
  o.scalar_kernels = scalar_kernels;
  GrayImage img;
  DepthImage depth;
  int64_t i = 0;
  for (auto _ : state) {
    r->Render(cam, TurnPose(world, i++), o, &img, &depth);
    benchmark::DoNotOptimize(img.data.data());
  }
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["texture_MB"] = static_cast<double>(r->TextureBytes()) / 1e6;
}

void BM_RenderLab(benchmark::State& state) { RenderBench(state, Lab()); }
void BM_RenderStairs(benchmark::State& state) { RenderBench(state, Stairs()); }
void BM_RenderRandomRich(benchmark::State& state) { RenderBench(state, RichRandom()); }
BENCHMARK(BM_RenderLab)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderStairs)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderRandomRich)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
// The scalar kernels (what a CPU without AVX runs), one thread.
void BM_RenderLabScalar(benchmark::State& state) { RenderBench(state, Lab(), true); }
void BM_RenderStairsScalar(benchmark::State& state) { RenderBench(state, Stairs(), true); }
void BM_RenderRandomRichScalar(benchmark::State& state) { RenderBench(state, RichRandom(), true); }
BENCHMARK(BM_RenderLabScalar)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderStairsScalar)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderRandomRichScalar)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// Full image formation with noise and 4-sample motion blur (1 thread).
void BM_RenderLabNoiseBlur(benchmark::State& state) {
  static const Renderer r(Lab());
  const Camera cam = ArDroneFrontCamera();
  RenderOptions o;
  o.noise_stddev = 2.0;
  o.motion_blur_samples = 4;
  GrayImage img;
  int64_t i = 0;
  for (auto _ : state) {
    r.RenderFrame(cam, TurnPose(Lab(), i), TurnPose(Lab(), i + 1), static_cast<uint64_t>(i), o,
                  &img);
    ++i;
    benchmark::DoNotOptimize(img.data.data());
  }
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderLabNoiseBlur)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_BakeLab(benchmark::State& state) {
  for (auto _ : state) {
    Renderer r(Lab());
    benchmark::DoNotOptimize(r.TextureBytes());
  }
}
BENCHMARK(BM_BakeLab)->Unit(benchmark::kMillisecond)->UseRealTime();

void FeatureBench(benchmark::State& state, const World& world, bool occlusion) {
  const FeatureSimulator sim(world);
  const Camera cam = ArDroneFrontCamera();
  FeatureOptions o;
  o.check_occlusion = occlusion;
  int64_t i = 0;
  size_t features = 0;
  for (auto _ : state) {
    const FeatureFrame f = sim.Observe(cam, TurnPose(world, i), static_cast<uint64_t>(i), o);
    features += f.features.size();
    ++i;
  }
  state.counters["landmarks"] = static_cast<double>(sim.landmarks().size());
  state.counters["features_per_frame"] =
      static_cast<double>(features) / static_cast<double>(std::max<int64_t>(1, i));
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
void BM_FeaturesLab(benchmark::State& state) { FeatureBench(state, Lab(), true); }
void BM_FeaturesRandomRich(benchmark::State& state) { FeatureBench(state, RichRandom(), true); }
void BM_FeaturesRandomRichNoOcclusion(benchmark::State& state) {
  FeatureBench(state, RichRandom(), false);
}
BENCHMARK(BM_FeaturesLab)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FeaturesRandomRich)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FeaturesRandomRichNoOcclusion)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
