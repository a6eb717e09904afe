// SLAM front-end timings: ORB extraction (synthetic 640x480 and, when the
// shared data is present, a KITTI 1241x376 frame), motion-only refinement
// and the local BA (through lib/amloc/ba, against the front end's former own
// Ceres autodiff problems, kept below as the baseline), and whole frames
// (tracking + inline mapping) of the synthetic sequence.
#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <ceres/ceres.h>

#include <cmath>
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

// --- Baseline: the front end's own Ceres problems before they moved to
// lib/amloc/ba (slam/bundle.cc up to commit 5552237): autodiff residual
// (f / sigma)(pi(R X + t) - x) on (quaternion[4], t[3], point[3]) blocks,
// EigenQuaternionManifold, Huber; pose refinement 3 rounds x 10 iterations
// DENSE_QR, local BA SPARSE_SCHUR with Ceres' automatic ordering.
namespace before {

struct ReprojectionCost {
  ReprojectionCost(const Eigen::Vector2d& n, double scale) : n_(n), scale_(scale) {}
  template <typename T>
  bool operator()(const T* q, const T* t, const T* x, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rot(q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> trans(t);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> point(x);
    const Eigen::Matrix<T, 3, 1> p = rot * point + trans;
    if (p.z() <= T(1e-9)) {
      residual[0] = T(scale_) * T(10);
      residual[1] = T(scale_) * T(10);
      return true;
    }
    residual[0] = T(scale_) * (p.x() / p.z() - T(n_.x()));
    residual[1] = T(scale_) * (p.y() / p.z() - T(n_.y()));
    return true;
  }
  Eigen::Vector2d n_;
  double scale_;
};

struct PoseOnlyCost {
  PoseOnlyCost(const Eigen::Vector3d& X, const Eigen::Vector2d& n, double scale)
      : X_(X), inner_(n, scale) {}
  template <typename T>
  bool operator()(const T* q, const T* t, T* residual) const {
    const T x[3] = {T(X_.x()), T(X_.y()), T(X_.z())};
    return inner_(q, t, x, residual);
  }
  Eigen::Vector3d X_;
  ReprojectionCost inner_;
};

int RefinePose(const Rigid3d& initial, const std::vector<PoseObservation>& obs, double focal,
               const PoseRefineOptions& o, Rigid3d* out) {
  std::vector<char> inlier(obs.size(), 1);
  Eigen::Quaterniond q = initial.rotation.normalized();
  Eigen::Vector3d t = initial.translation;
  for (int round = 0; round < o.rounds; ++round) {
    ceres::Problem::Options po;
    po.manifold_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    int used = 0;
    for (size_t i = 0; i < obs.size(); ++i) {
      if (!inlier[i]) continue;
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PoseOnlyCost, 2, 4, 3>(
              new PoseOnlyCost(obs[i].point_in_world, obs[i].normalized, focal / obs[i].sigma_px)),
          new ceres::HuberLoss(std::sqrt(o.huber_chi2)), q.coeffs().data(), t.data());
      ++used;
    }
    if (used < 3) break;
    problem.SetManifold(q.coeffs().data(), new ceres::EigenQuaternionManifold);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = o.max_iterations;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    q.normalize();
    const Rigid3d pose(q, t);
    for (size_t i = 0; i < obs.size(); ++i) {
      inlier[i] = ReprojectionChi2(pose, obs[i].point_in_world, obs[i].normalized,
                                   obs[i].sigma_px, focal) < o.outlier_chi2;
    }
  }
  *out = Rigid3d(q.normalized(), t);
  return static_cast<int>(std::count(inlier.begin(), inlier.end(), 1));
}

void SolveBundle(BundleProblem* bp, const BundleOptions& o) {
  const size_t nc = bp->cams_from_world.size();
  std::vector<Eigen::Vector4d> qs(nc);
  std::vector<Eigen::Vector3d> ts(nc);
  for (size_t i = 0; i < nc; ++i) {
    qs[i] = bp->cams_from_world[i].rotation.normalized().coeffs();
    ts[i] = bp->cams_from_world[i].translation;
  }
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (const auto& ob : bp->observations) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 3>(
            new ReprojectionCost(ob.normalized, bp->focal / ob.sigma_px)),
        new ceres::HuberLoss(std::sqrt(o.huber_chi2)), qs[ob.camera].data(), ts[ob.camera].data(),
        bp->points[ob.point].data());
  }
  for (size_t i = 0; i < nc; ++i) {
    problem.SetManifold(qs[i].data(), new ceres::EigenQuaternionManifold);
    if (bp->camera_fixed[i]) {
      problem.SetParameterBlockConstant(qs[i].data());
      problem.SetParameterBlockConstant(ts[i].data());
    }
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_SCHUR;
  so.max_num_iterations = o.max_iterations;
  so.num_threads = o.num_threads;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  for (size_t i = 0; i < nc; ++i) {
    bp->cams_from_world[i] = Rigid3d(Eigen::Quaterniond(qs[i]).normalized(), ts[i]);
  }
}

}  // namespace before

std::vector<PoseObservation> PoseProblem(int n) {
  Rng rng(1);
  std::vector<PoseObservation> obs;
  const Rigid3d truth(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.1, 0, 0));
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d X(rng.Uniform(-2, 2), rng.Uniform(-1, 1), rng.Uniform(3, 8));
    // Levels 0..3 as in tracking; 10 % gross outliers (20 px at f = 500).
    const double sigma = std::pow(1.2, i % 4);
    Eigen::Vector2d x = (truth * X).hnormalized() + rng.NormalVector2(sigma / 500);
    if (i % 10 == 0) x += Eigen::Vector2d(20.0 / 500, -12.0 / 500);
    obs.push_back({X, x, sigma});
  }
  return obs;
}

// Arg 0: points; Arg 1: 0 = through ba (MotionOnlyBundleAdjust), 1 = baseline.
void BM_RefinePose(benchmark::State& state) {
  const std::vector<PoseObservation> obs = PoseProblem(static_cast<int>(state.range(0)));
  int inliers = 0;
  for (auto _ : state) {
    if (state.range(1) == 0) {
      inliers = RefinePose(Rigid3d(), obs, 500, PoseRefineOptions()).num_inliers;
    } else {
      Rigid3d out;
      inliers = before::RefinePose(Rigid3d(), obs, 500, PoseRefineOptions(), &out);
    }
    benchmark::DoNotOptimize(inliers);
  }
  state.counters["inliers"] = inliers;
  state.SetLabel(state.range(1) == 0 ? "ba" : "before (own autodiff)");
}
BENCHMARK(BM_RefinePose)
    ->Args({100, 0})->Args({100, 1})->Args({300, 0})->Args({300, 1})
    ->Unit(benchmark::kMillisecond);

// The image-only covariance RefinePose now computes at its end (session
// 18), alone: its share of BM_RefinePose's time.
void BM_PoseCovariance(benchmark::State& state) {
  const std::vector<PoseObservation> obs = PoseProblem(static_cast<int>(state.range(0)));
  const PoseRefineResult r = RefinePose(Rigid3d(), obs, 500, PoseRefineOptions());
  Eigen::Matrix<double, 6, 6> cov;
  double factor = 0.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(PoseCovariance(r.cam_from_world, obs, &r.inlier, 500, &cov, &factor));
    benchmark::DoNotOptimize(cov);
  }
  state.counters["inliers"] = r.num_inliers;
}
BENCHMARK(BM_PoseCovariance)->Arg(100)->Arg(300)->Unit(benchmark::kMicrosecond);

// A local-BA window of the mapping thread's shape: 6 variable keyframes
// 0.3 m apart looking along +z, 4 fixed older ones, `points` points seen by
// 4-8 consecutive keyframes each, sigma 1.2^level, 0.02 m / 0.005 rad
// perturbations of the variable poses and 0.03 m of the points.
BundleProblem LocalWindowProblem(int num_points) {
  Rng rng(3);
  BundleProblem bp;
  bp.focal = 700;
  const int nc = 10;
  std::vector<Rigid3d> truth;
  for (int i = 0; i < nc; ++i) {
    truth.push_back(Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.02 * i, Eigen::Vector3d::UnitY())),
                            Eigen::Vector3d(-0.3 * i, 0, 0)));
    Rigid3d init = truth.back();
    if (i >= 4) {
      init.translation += rng.NormalVector3(0.02);
      init.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.005, rng.NormalVector3(1).normalized())) *
                      init.rotation;
    }
    bp.cams_from_world.push_back(init);
    bp.camera_fixed.push_back(i < 4 ? 1 : 0);
  }
  for (int j = 0; j < num_points; ++j) {
    const Eigen::Vector3d X(rng.Uniform(-1, 4), rng.Uniform(-1.5, 1.5), rng.Uniform(4, 12));
    const int first = static_cast<int>(rng.Uniform(0, nc - 4));
    const int len = 4 + static_cast<int>(rng.Uniform(0, 5));
    bp.points.push_back(X + rng.NormalVector3(0.03));
    for (int i = first; i < std::min(nc, first + len); ++i) {
      const double sigma = std::pow(1.2, (i + j) % 4);
      bp.observations.push_back({i, j, (truth[i] * X).hnormalized() + rng.NormalVector2(sigma / 700),
                                 sigma});
    }
  }
  return bp;
}

// Arg 0: points; Arg 1: 0 = through ba (BundleAdjust), 1 = baseline.
void BM_LocalBundle(benchmark::State& state) {
  const BundleProblem problem = LocalWindowProblem(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    state.PauseTiming();
    BundleProblem bp = problem;
    state.ResumeTiming();
    if (state.range(1) == 0) {
      benchmark::DoNotOptimize(SolveBundle(&bp, BundleOptions()).final_cost);
    } else {
      before::SolveBundle(&bp, BundleOptions());
    }
    benchmark::DoNotOptimize(bp.cams_from_world.back().translation.x());
  }
  state.counters["observations"] = static_cast<double>(problem.observations.size());
  state.SetLabel(state.range(1) == 0 ? "ba" : "before (own autodiff)");
}
BENCHMARK(BM_LocalBundle)
    ->Args({1000, 0})->Args({1000, 1})->Args({3000, 0})->Args({3000, 1})
    ->Unit(benchmark::kMillisecond);

// The same window with an odometry's centre priors (session 19,
// `--navdata-map`): a displacement prior between each consecutive pair of
// cameras 3-9 (the fixed one before the window and the six variable ones;
// the true displacement, 0.03 m) and a one-row height prior on each
// variable camera, against the window without them in the same run.
// Arg 0: points; Arg 1: 0 = without, 1 = with the 12 priors.
void BM_LocalBundleCentrePriors(benchmark::State& state) {
  BundleProblem problem = LocalWindowProblem(static_cast<int>(state.range(0)));
  if (state.range(1) == 1) {
    // The true centres (LocalWindowProblem's poses).
    auto centre = [](int i) {
      return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.02 * i, Eigen::Vector3d::UnitY())),
                     Eigen::Vector3d(-0.3 * i, 0, 0))
          .CentreOfCamFromWorld();
    };
    for (int i = 4; i < 10; ++i) {
      BundleCentrePrior rel;
      rel.camera = i;
      rel.relative_to = i - 1;
      rel.value = centre(i) - centre(i - 1);
      rel.sqrt_information = Eigen::Matrix3d::Identity() / 0.03;
      problem.centre_priors.push_back(rel);
      BundleCentrePrior height;
      height.camera = i;
      height.value = Eigen::Vector3d(0, centre(i).y(), 0);
      height.sqrt_information.setZero();
      height.sqrt_information(0, 1) = 1.0 / 0.05;
      problem.centre_priors.push_back(height);
    }
  }
  int priors = 0;
  for (auto _ : state) {
    state.PauseTiming();
    BundleProblem bp = problem;
    state.ResumeTiming();
    priors = SolveBundle(&bp, BundleOptions()).centre_priors;
    benchmark::DoNotOptimize(bp.cams_from_world.back().translation.x());
  }
  state.counters["priors"] = priors;
  state.SetLabel(state.range(1) == 0 ? "without priors" : "with centre priors");
}
BENCHMARK(BM_LocalBundleCentrePriors)
    ->Args({1000, 0})->Args({1000, 1})->Args({3000, 0})->Args({3000, 1})
    ->Unit(benchmark::kMillisecond);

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
