// Speed of the localization quality and the point generation likelihood
// (issue 3): score the paper's planning grid of 9 x 9 x 9 positions (0.3 m
// steps, +-1.2 m) x 7 yaws (0.2 rad steps, +-0.6 rad) = 5,103 poses around a
// keyframe, on maps of ~1e4, ~1e5 and ~1e6 points, on one and two threads,
// side by side with a straightforward baseline: the 6x6 Fisher information of
// the pose (J^T J of the 2x6 pixel Jacobian) summed over all map points.
//
// Counters:
//   grid_ms          time to score the whole grid (all 5,103 poses)
//   ns_per_vis_pair  time / (sum over poses of visible points)
//   ns_per_map_pair  time / (map points x poses)
//   visible_frac     mean fraction of the map a grid pose sees
// Runs with very large work (the Fisher baseline on 1e6 points) score a
// subset of the grid (every k-th pose, counter `poses`); grid_ms is then
// extrapolated to 5,103 poses (counter `extrapolated` = 1).
//
// On a shared machine run with repetitions and read the minimum, e.g.
//   bench_measures --benchmark_filter='BM_Quality|BM_Fisher'
//                  --benchmark_repetitions=5 --benchmark_out=q.json
// (each benchmark reports a `min` aggregate next to mean / median / stddev).
// The single-thread runs also report the CPU time of the scoring thread
// (Google Benchmark's cpu_time), which is what a loaded machine distorts
// least.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "amloc/core/rng.h"
#include "amloc/core/timer.h"
#include "amloc/map/synthetic.h"
#include "amloc/measures/localization_quality.h"
#include "amloc/measures/point_generation.h"

namespace amloc {
namespace {

using Matrix26 = Eigen::Matrix<double, 2, 6>;

// The planning grid around `world_from_cam` (a keyframe): offsets in the
// world frame, yaw about world z.
std::vector<Rigid3d> PlanningGrid(const Rigid3d& world_from_cam) {
  std::vector<Rigid3d> grid;
  for (int ix = -4; ix <= 4; ++ix) {
    for (int iy = -4; iy <= 4; ++iy) {
      for (int iz = -4; iz <= 4; ++iz) {
        for (int iw = -3; iw <= 3; ++iw) {
          const Eigen::Quaterniond yaw(Eigen::AngleAxisd(0.2 * iw, Eigen::Vector3d::UnitZ()));
          Rigid3d p(yaw * world_from_cam.rotation,
                    world_from_cam.translation + 0.3 * Eigen::Vector3d(ix, iy, iz));
          grid.push_back(p.Inverse());  // cam_from_world
        }
      }
    }
  }
  return grid;
}

// A long corridor along y (x in [-2, 2], z in [0, 3]) with keyframes every
// 2 m facing +x or -x; every point is observed by the two keyframes nearest
// in y. A pose sees ~1% of it.
Map CorridorMap(int64_t num_points, double length, uint64_t seed) {
  Map map;
  map.AddCamera(Camera::Pinhole(1, 640, 360, 560, 560, 320, 180));
  const int num_kf = static_cast<int>(length / 2);
  std::vector<Rigid3d> kfs;
  for (int k = 0; k < num_kf; ++k) {
    const double y = -length / 2 + 1 + 2 * k;
    Eigen::Matrix3d base;
    const double s = (k % 2 == 0) ? 1 : -1;
    base.col(0) = -s * Eigen::Vector3d::UnitY();
    base.col(1) = -Eigen::Vector3d::UnitZ();
    base.col(2) = s * Eigen::Vector3d::UnitX();
    Keyframe kf;
    kf.id = k + 1;
    kf.camera_id = 1;
    kf.cam_from_world = Rigid3d(Eigen::Quaterniond(base), Eigen::Vector3d(0, y, 1.2)).Inverse();
    kfs.push_back(kf.cam_from_world);
    map.AddKeyframe(kf);
  }
  Rng rng(seed);
  const double perimeter = 2 * 4 + 2 * 3;  // per metre of corridor: walls 3 + 3, floor/ceil 4 + 4
  for (int64_t i = 0; i < num_points; ++i) {
    const double y = rng.Uniform(-length / 2, length / 2);
    const double r = rng.Uniform(0, perimeter);
    Eigen::Vector3d X;
    if (r < 3) {
      X = {2, y, r};
    } else if (r < 6) {
      X = {-2, y, r - 3};
    } else if (r < 10) {
      X = {r - 8, y, 0};
    } else {
      X = {r - 12, y, 3};
    }
    Point3D p;
    p.xyz = X;
    const point3D_t id = map.AddPoint(p);
    int k0 = std::clamp(static_cast<int>((y + length / 2) / 2), 0, num_kf - 1);
    int k1 = (k0 + 1 < num_kf) ? k0 + 1 : k0 - 1;
    for (int k : {k0, k1}) {
      Keyframe& kf = map.keyframe(k + 1);
      Feature f;
      const Eigen::Vector3d Xc = kfs[k] * X;
      if (Xc.z() > 0) f.xy = {560 * Xc.x() / Xc.z() + 320, 560 * Xc.y() / Xc.z() + 180};
      f.level = static_cast<uint8_t>(rng.UniformInt(0, 3));
      kf.features.push_back(f);
      map.AddObservation(id, {static_cast<keyframe_t>(k + 1),
                              static_cast<feature_t>(kf.features.size() - 1)});
    }
  }
  return map;
}

struct Scene {
  Map map;
  std::vector<Rigid3d> grid;
  std::unique_ptr<LocalizationQuality> quality;
  std::vector<double> visible_per_pose;
  double build_ms = 0;
};

// Rooms sized so the map has about `target` points: SynthesizeRoom keeps the
// landmarks seen by >= 2 keyframes; a pilot run gives the ratio.
Scene& GetScene(const std::string& name) {
  static std::map<std::string, std::unique_ptr<Scene>> scenes;
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  auto& s = scenes[name];
  if (s) return *s;
  s = std::make_unique<Scene>();
  if (name == "corridor_1e6") {
    s->map = CorridorMap(1000000, 400, 5);
  } else {
    const int64_t target = name == "room_1e4" ? 10000 : name == "room_1e5" ? 100000 : 1000000;
    SynthOptions pilot;
    pilot.num_landmarks = 20000;
    pilot.keep_truth = false;
    const double ratio =
        static_cast<double>(SynthesizeRoom(pilot).map.points().size()) / pilot.num_landmarks;
    SynthOptions so = pilot;
    so.num_landmarks = static_cast<int64_t>(target / ratio);
    s->map = SynthesizeRoom(so).map;
  }
  const auto& kfs = s->map.keyframes();
  // Grid around the middle keyframe.
  auto it = kfs.begin();
  std::advance(it, kfs.size() / 2);
  s->grid = PlanningGrid(it->second.cam_from_world.Inverse());
  Timer t;
  s->quality = std::make_unique<LocalizationQuality>(s->map);
  s->build_ms = t.ElapsedMs();
  s->visible_per_pose.resize(s->grid.size());
  const auto results = s->quality->EvaluateMany(s->grid, 0);
  for (size_t k = 0; k < results.size(); ++k) {
    s->visible_per_pose[k] = static_cast<double>(results[k].visible_points);
  }
  return *s;
}

void SetCounters(benchmark::State& state, const Scene& s, size_t stride, double seconds_total) {
  const double iters = static_cast<double>(state.iterations());
  double visible = 0;
  size_t poses = 0;
  for (size_t k = 0; k < s.grid.size(); k += stride) {
    visible += s.visible_per_pose[k];
    ++poses;
  }
  const double per_iter = seconds_total / iters;
  const double grid_seconds = per_iter * static_cast<double>(s.grid.size()) / poses;
  state.counters["map_points"] = static_cast<double>(s.map.points().size());
  state.counters["poses"] = static_cast<double>(poses);
  state.counters["extrapolated"] = stride > 1 ? 1 : 0;
  state.counters["grid_ms"] = 1e3 * grid_seconds;
  state.counters["ns_per_vis_pair"] = 1e9 * per_iter / visible;
  state.counters["ns_per_map_pair"] =
      1e9 * per_iter / (static_cast<double>(s.map.points().size()) * poses);
  state.counters["visible_frac"] = visible / poses / static_cast<double>(s.map.points().size());
  state.counters["build_ms"] = s.build_ms;
}

const char* kSceneNames[] = {"room_1e4", "room_1e5", "room_1e6", "corridor_1e6"};

void BM_Quality(benchmark::State& state) {
  Scene& s = GetScene(kSceneNames[state.range(0)]);
  const int threads = static_cast<int>(state.range(1));
  const size_t stride = static_cast<size_t>(state.range(2));
  std::vector<Rigid3d> poses;
  for (size_t k = 0; k < s.grid.size(); k += stride) poses.push_back(s.grid[k]);
  double total = 0;
  for (auto _ : state) {
    Timer t;
    auto r = s.quality->EvaluateMany(poses, threads);
    benchmark::DoNotOptimize(r.data());
    total += t.ElapsedSeconds();
  }
  SetCounters(state, s, stride, total);
  state.SetLabel(std::string(kSceneNames[state.range(0)]) + " quality threads=" +
                 std::to_string(threads));
}

// Baseline: 6x6 Fisher information of the pose summed over all map points
// that project into the image (point-cloud method of the FIF paper).
Matrix6d FisherInformation(const std::vector<Eigen::Vector3d>& points, const Camera& cam,
                           const Rigid3d& cam_from_world) {
  const Eigen::Matrix3d R = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d& t = cam_from_world.translation;
  const double fx = cam.FocalX(), fy = cam.FocalY(), cx = cam.PrincipalX(), cy = cam.PrincipalY();
  Matrix6d H = Matrix6d::Zero();
  for (const Eigen::Vector3d& X : points) {
    const Eigen::Vector3d RX = R * X;
    const Eigen::Vector3d Xc = RX + t;
    if (!(Xc.z() > 0)) continue;
    const double iz = 1.0 / Xc.z();
    const double u = fx * Xc.x() * iz + cx, v = fy * Xc.y() * iz + cy;
    if (!(u >= 0 && u < cam.width && v >= 0 && v < cam.height)) continue;
    Eigen::Matrix<double, 2, 3> d_pix_d_xc;
    d_pix_d_xc << fx * iz, 0, -fx * Xc.x() * iz * iz, 0, fy * iz, -fy * Xc.y() * iz * iz;
    Eigen::Matrix<double, 3, 6> d_xc_d_pose;
    // Left perturbation: Xc = Exp(dtheta) R X + t + dt.
    d_xc_d_pose << 0, RX.z(), -RX.y(), 1, 0, 0,  //
        -RX.z(), 0, RX.x(), 0, 1, 0,             //
        RX.y(), -RX.x(), 0, 0, 0, 1;
    const Matrix26 J = d_pix_d_xc * d_xc_d_pose;
    H.noalias() += J.transpose() * J;
  }
  return H;
}

void BM_FisherBaseline(benchmark::State& state) {
  Scene& s = GetScene(kSceneNames[state.range(0)]);
  const int threads = static_cast<int>(state.range(1));
  const size_t stride = static_cast<size_t>(state.range(2));
  std::vector<Eigen::Vector3d> points;
  for (const auto& [id, p] : s.map.points()) points.push_back(p.xyz);
  const Camera& cam = s.map.cameras().begin()->second;
  std::vector<Rigid3d> poses;
  for (size_t k = 0; k < s.grid.size(); k += stride) poses.push_back(s.grid[k]);
  std::vector<Matrix6d> out(poses.size());
  double total = 0;
  for (auto _ : state) {
    Timer t;
    tbb::task_arena arena(threads);
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, poses.size(), 4),
                        [&](const tbb::blocked_range<size_t>& r) {
                          for (size_t k = r.begin(); k < r.end(); ++k) {
                            out[k] = FisherInformation(points, cam, poses[k]);
                          }
                        });
    });
    benchmark::DoNotOptimize(out.data());
    total += t.ElapsedSeconds();
  }
  SetCounters(state, s, stride, total);
  state.SetLabel(std::string(kSceneNames[state.range(0)]) + " fisher-baseline threads=" +
                 std::to_string(threads));
}

// The `min` aggregate over repetitions (of times and of every counter).
double MinOf(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

// Args: scene index, threads, pose stride.
BENCHMARK(BM_Quality)
    ->Args({0, 1, 1})->Args({0, 2, 1})
    ->Args({1, 1, 1})->Args({1, 2, 1})
    ->Args({2, 1, 7})->Args({2, 2, 7})
    ->Args({3, 1, 1})->Args({3, 2, 1})
    ->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime()
    ->ComputeStatistics("min", MinOf);
BENCHMARK(BM_FisherBaseline)
    ->Args({0, 1, 1})->Args({0, 2, 1})
    ->Args({1, 1, 7})->Args({1, 2, 7})
    ->Args({2, 1, 63})->Args({2, 2, 63})
    ->Args({3, 1, 63})->Args({3, 2, 63})
    ->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime()
    ->ComputeStatistics("min", MinOf);

// Potential point map at 100 keyframes: build time and per-pose likelihood.
struct GenScene {
  Map map;
  std::vector<Rigid3d> grid;
};

GenScene& GetGenScene() {
  static GenScene* g = [] {
    auto* s = new GenScene();
    SynthOptions so;
    so.num_keyframes = 100;
    so.full_turn = true;
    so.baseline = 2.0;
    so.num_landmarks = 100000;
    so.max_depth = 3.0;  // short range: many landmarks are seen by one keyframe only
    so.keep_truth = false;
    s->map = SynthesizeRoom(so).map;
    s->grid = PlanningGrid(s->map.keyframes().begin()->second.cam_from_world.Inverse());
    return s;
  }();
  return *g;
}

// Arg 0: the default options (t = 3: in this texture-rich room almost every
// feature is rejected); arg 1: no rejection (t = 1e9), the heavy case.
PointGenerationOptions GenOptions(int64_t variant) {
  PointGenerationOptions o;
  if (variant == 1) o.reject_threshold = 1000000000;
  return o;
}

void BM_PotentialPointMapBuild(benchmark::State& state) {
  GenScene& g = GetGenScene();
  size_t n = 0;
  for (auto _ : state) {
    PotentialPointMap pm(g.map, GenOptions(state.range(0)));
    n = pm.size();
    benchmark::DoNotOptimize(n);
  }
  state.counters["keyframes"] = static_cast<double>(g.map.keyframes().size());
  state.counters["map_points"] = static_cast<double>(g.map.points().size());
  state.counters["potential_points"] = static_cast<double>(n);
}
BENCHMARK(BM_PotentialPointMapBuild)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Likelihood(benchmark::State& state) {
  GenScene& g = GetGenScene();
  static PotentialPointMap* pms[2] = {new PotentialPointMap(g.map, GenOptions(0)),
                                      new PotentialPointMap(g.map, GenOptions(1))};
  PotentialPointMap* pm = pms[state.range(1)];
  const int threads = static_cast<int>(state.range(0));
  double total = 0;
  for (auto _ : state) {
    Timer t;
    auto r = pm->LikelihoodMany(g.grid, threads);
    benchmark::DoNotOptimize(r.data());
    total += t.ElapsedSeconds();
  }
  size_t visible = 0;
  for (size_t k = 0; k < g.grid.size(); k += 51) visible += pm->VisiblePoints(g.grid[k]).size();
  const double per_iter = total / static_cast<double>(state.iterations());
  state.counters["potential_points"] = static_cast<double>(pm->size());
  state.counters["grid_ms"] = 1e3 * per_iter;
  state.counters["us_per_pose"] = 1e6 * per_iter / static_cast<double>(g.grid.size());
  state.counters["visible_frac"] =
      static_cast<double>(visible) / ((g.grid.size() + 50) / 51) / static_cast<double>(pm->size());
  state.SetLabel(std::string(state.range(1) ? "no-rejection" : "default") +
                 " likelihood threads=" + std::to_string(threads));
}
BENCHMARK(BM_Likelihood)->Args({1, 0})->Args({2, 0})->Args({1, 1})->Args({2, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace amloc

BENCHMARK_MAIN();
