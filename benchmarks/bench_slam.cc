// SLAM front-end timings: ORB extraction (synthetic 640x480 and, when the
// shared data is present, a KITTI 1241x376 frame), motion-only refinement,
// and whole frames (tracking + inline mapping) of the synthetic sequence.
#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "amloc/core/rng.h"
#include "amloc/slam/bundle.h"
#include "amloc/slam/features.h"
#include "amloc/slam/slam_system.h"
#include "amloc/slam/synthetic_video.h"

namespace {

using namespace amloc;
using namespace amloc::slam;

std::string KittiFrame() {
  const char* env = std::getenv("AMLOC_DATASETS");
  const std::string root = env ? env : std::string(AMLOC_SOURCE_DIR) + "/../shared/datasets";
  return root + "/kitti-00-first200/image_0/000100.png";
}

void BM_OrbSynthetic640x480(benchmark::State& state) {
  cv::setNumThreads(0);
  const SyntheticVideo v = MakeSyntheticVideo(SyntheticVideoOptions());
  const cv::Mat img = RenderSyntheticFrame(v.options, v.camera, v.cams_from_world[0]);
  OrbOptions o;
  o.num_features = static_cast<int>(state.range(0));
  size_t n = 0;
  for (auto _ : state) {
    const FrameFeatures f = ExtractOrb(img, v.camera, o);
    n = f.size();
    benchmark::DoNotOptimize(n);
  }
  state.counters["features"] = static_cast<double>(n);
}
BENCHMARK(BM_OrbSynthetic640x480)->Arg(1000)->Arg(1500)->Unit(benchmark::kMillisecond);

void BM_OrbKitti1241x376(benchmark::State& state) {
  cv::setNumThreads(0);
  const std::string path = KittiFrame();
  if (!std::filesystem::exists(path)) {
    state.SkipWithError("kitti-00-first200 not found");
    return;
  }
  const cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  const Camera cam = Camera::Pinhole(1, img.cols, img.rows, 718.856, 718.856, 607.6928, 185.7157);
  OrbOptions o;
  o.num_features = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(ExtractOrb(img, cam, o).size());
}
BENCHMARK(BM_OrbKitti1241x376)->Arg(1000)->Arg(1500)->Unit(benchmark::kMillisecond);

void BM_RefinePose(benchmark::State& state) {
  Rng rng(1);
  std::vector<PoseObservation> obs;
  const Rigid3d truth(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.1, 0, 0));
  for (int i = 0; i < state.range(0); ++i) {
    const Eigen::Vector3d X(rng.Uniform(-2, 2), rng.Uniform(-1, 1), rng.Uniform(3, 8));
    obs.push_back({X, (truth * X).hnormalized() + rng.NormalVector2(1.0 / 500), 1.0});
  }
  for (auto _ : state) {
    benchmark::DoNotOptimize(RefinePose(Rigid3d(), obs, 500, PoseRefineOptions()).num_inliers);
  }
}
BENCHMARK(BM_RefinePose)->Arg(100)->Arg(300)->Unit(benchmark::kMillisecond);

// Whole frames of the synthetic sequence after initialisation, mapping
// inline (the cost a single core pays per frame, keyframes included).
void BM_SlamSyntheticFrame(benchmark::State& state) {
  cv::setNumThreads(0);
  SyntheticVideoOptions vo;
  vo.num_frames = 30;
  const SyntheticVideo v = MakeSyntheticVideo(vo);
  std::vector<cv::Mat> frames;
  for (size_t k = 0; k < v.cams_from_world.size(); ++k) {
    frames.push_back(RenderSyntheticFrame(v.options, v.camera, v.cams_from_world[k], k));
  }
  double tracking_ms = 0;
  int64_t n = 0;
  for (auto _ : state) {
    state.PauseTiming();
    SlamOptions o;
    o.mapping_thread = false;
    SlamSystem system(v.camera, o);
    state.ResumeTiming();
    for (size_t k = 0; k < frames.size(); ++k) {
      const FrameLog l = system.ProcessFrame(frames[k], v.timestamps_ns[k], static_cast<int64_t>(k), "f");
      if (l.has_pose && !l.initialised_here) {
        tracking_ms += l.ms_features + l.ms_track;
        ++n;
      }
    }
  }
  state.counters["tracking_ms_per_frame"] = n > 0 ? tracking_ms / static_cast<double>(n) : 0.0;
  state.counters["frames"] = static_cast<double>(frames.size());
}
BENCHMARK(BM_SlamSyntheticFrame)->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace

BENCHMARK_MAIN();
