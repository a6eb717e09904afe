// Recognition measurement costs: rendering one planar-target view, matching
// one query view per pipeline (detection in the query + search for every
// reference feature), and the multi-start Eq. (6) fit.
#include <cmath>

#include <benchmark/benchmark.h>

#include "amloc/recognition/fit.h"
#include "amloc/recognition/pipeline.h"
#include "amloc/recognition/planar_target.h"

namespace {

using namespace amloc::recognition;

const GrayImage& Texture() {
  static const GrayImage tex = ProceduralTexture(2048, 1024, 1);
  return tex;
}

void BM_RenderTarget(benchmark::State& state) {
  const PlanarTarget target;
  const VirtualCamera cam;
  const RenderOptions ro;
  const auto pose = ArcView(45.0 * M_PI / 180.0, 2.0);
  uint64_t seed = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(RenderTarget(Texture(), target, cam, pose, ro, ++seed));
  }
}
BENCHMARK(BM_RenderTarget)->Unit(benchmark::kMillisecond);

void BM_MatchQuery(benchmark::State& state) {
  const auto kind = static_cast<PipelineKind>(state.range(0));
  const PlanarTarget target;
  const VirtualCamera cam;
  const RenderOptions ro;
  const auto source_pose = AxisView(2.0);
  const auto query_pose = ArcView(30.0 * M_PI / 180.0, 2.0);
  const GrayImage source = RenderTarget(Texture(), target, cam, source_pose, ro, 1);
  const GrayImage query = RenderTarget(Texture(), target, cam, query_pose, ro, 2);
  const Eigen::Matrix3d H = ImageFromTargetPlane(cam, query_pose) *
                            ImageFromTargetPlane(cam, source_pose).inverse();
  auto pipeline = RecognitionPipeline::Create(kind, PipelineOptions{});
  pipeline->SetReference(source);
  int recognised = 0;
  for (auto _ : state) {
    recognised = 0;
    for (const auto& o : pipeline->Match(query, H)) recognised += o.recognised;
  }
  state.SetLabel(PipelineName(kind) + ": " + std::to_string(pipeline->reference_features().size()) +
                 " reference features, " + std::to_string(recognised) + " recognised at 30 deg");
}
BENCHMARK(BM_MatchQuery)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_FitBreakpoints(benchmark::State& state) {
  std::vector<ScalePoint> pts;
  for (int k = 0; k <= 48; ++k) {
    const double s = 0.05 * std::pow(120.0, k / 48.0);
    pts.push_back({s, PScale(s, {0.13, 0.3, 1.2, 2.8})});
  }
  for (auto _ : state) benchmark::DoNotOptimize(FitBreakpoints(pts));
}
BENCHMARK(BM_FitBreakpoints)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
