// BA back end vs a baseline configured like Ceres' examples/bundle_adjuster,
// side by side, on the BAL problems in ../shared/datasets/bal.
//
// Baseline (written here from the BAL equations): one 9-parameter block per
// camera (angle-axis r, t, f, k1, k2), one 3-parameter block per point,
// auto-differentiated Snavely reprojection error
//   P = R(r) X + t,  p = -P / P_z,  p' = f (1 + k1 |p|^2 + k2 |p|^4) p,
//   residual = p' - observed,
// Levenberg-Marquardt, SPARSE_SCHUR on SuiteSparse, automatic ordering, one
// thread, tolerances 1e-16 (bundle_adjuster's settings: it always runs the
// iteration limit). Observations behind their camera at the start (31 of
// 31843 in problem-49) are left out of both, so both solve the same problem.
// Ours: ReadBal -> Map (RADIAL cameras, cam_from_world = diag(1,-1,-1)[R|t]),
// BundleAdjust with its defaults for this input: analytic Jacobians, focal +
// distortion refined per camera (principal point constant: it is BAL's
// implicit 0), each keyframe's pose and its own camera's f, k1, k2 in one
// 9-parameter rotation-vector block [w, t, f, k1, k2] without a manifold
// (reprojection.h), no gauge fixing (as the baseline), explicit points-first
// Schur ordering, the same iteration limit and tolerances. Configurations
// (RunConfig): ours-auto (BaLinearSolver::kAuto: DENSE_SCHUR here, 21 and 49
// camera blocks), 1 and 2 threads; ours-sparse (SPARSE_SCHUR, as the
// baseline); ours-iterative (ITERATIVE_SCHUR + SCHUR_JACOBI); ours-quat-sparse
// (the previous [quaternion | t | 5 params] block on a product manifold,
// SPARSE_SCHUR); ours-autodiff (autodiff of the quaternion block,
// SPARSE_SCHUR).
//
// Every solve runs in a forked child so that its peak RSS (growth over the
// process at fork time) and its CPU time are its own; the working copy of
// the input (BalProblem / Map) is made before the fork. After the Google Benchmark table a
// comparison is printed: medians (and minima) over repetitions of the wall
// time and the process CPU time (all threads; from the start of problem
// construction, per Ceres iteration) until the cost first reaches 1.001 x the
// larger final cost of baseline-autodiff-1t and ours-auto-1t, the total wall
// and CPU times, iterations, final cost (relative to the baseline's), peak
// RSS growth and Ceres' phases (wall). CPU times are the work done and much
// less sensitive to other processes on a loaded machine than wall times. Environment: AMLOC_BA_BENCH_ITERATIONS (default 20),
// AMLOC_BA_BENCH_REPS (default 3), AMLOC_BA_BENCH_CSV=FILE (every run as a
// CSV row), AMLOC_BA_BENCH_INTERLEAVE=1: skip Google
// Benchmark and run the configurations interleaved (rep 1 of every
// configuration, then rep 2, ...), so that a change of the machine's load
// during the run does not favour one configuration.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "amloc/ba/cpu_time.h"
#include "amloc/ba/bundle_adjustment.h"
#include "amloc/core/logging.h"
#include "amloc/core/timer.h"
#include "amloc/map/map_io.h"

namespace {

using amloc::CpuTimeCallback;
using amloc::ProcessCpuSeconds;
using amloc::Timer;

std::string DatasetPath(const std::string& name) {
  const char* env = std::getenv("AMLOC_DATASETS");
  const std::string dir = env ? env : std::string(AMLOC_SOURCE_DIR) + "/../shared/datasets";
  return dir + "/bal/" + name;
}

int IterationLimit() {
  const char* e = std::getenv("AMLOC_BA_BENCH_ITERATIONS");
  return e ? std::atoi(e) : 20;
}
int Repetitions() {
  const char* e = std::getenv("AMLOC_BA_BENCH_REPS");
  return e ? std::atoi(e) : 3;
}

// ------------------------------------------------------------------ baseline

struct BalProblem {
  int num_cameras = 0, num_points = 0, num_observations = 0;
  std::vector<int> camera_index, point_index;
  std::vector<double> observations;  // 2 per observation
  std::vector<double> parameters;    // 9 per camera, then 3 per point
  bool Load(const std::string& path) {
    std::ifstream in(path);
    if (!(in >> num_cameras >> num_points >> num_observations)) return false;
    camera_index.resize(num_observations);
    point_index.resize(num_observations);
    observations.resize(2 * num_observations);
    for (int i = 0; i < num_observations; ++i) {
      in >> camera_index[i] >> point_index[i] >> observations[2 * i] >> observations[2 * i + 1];
    }
    parameters.resize(9 * num_cameras + 3 * num_points);
    for (double& p : parameters) in >> p;
    return static_cast<bool>(in);
  }
};

struct SnavelyReprojectionError {
  SnavelyReprojectionError(double x, double y) : observed_x(x), observed_y(y) {}
  template <typename T>
  bool operator()(const T* camera, const T* point, T* residuals) const {
    T p[3];
    ceres::AngleAxisRotatePoint(camera, point, p);
    p[0] += camera[3];
    p[1] += camera[4];
    p[2] += camera[5];
    const T xp = -p[0] / p[2];
    const T yp = -p[1] / p[2];
    const T r2 = xp * xp + yp * yp;
    const T distortion = T(1) + camera[7] * r2 + camera[8] * r2 * r2;
    residuals[0] = camera[6] * distortion * xp - observed_x;
    residuals[1] = camera[6] * distortion * yp - observed_y;
    return true;
  }
  double observed_x, observed_y;
};

// ------------------------------------------------------------------ results

struct RunResult {
  double setup_s = 0, total_s = 0, initial_cost = 0, final_cost = 0;
  int iterations = 0;
  long peak_rss_growth_kb = 0;
  double preprocessor_s = 0, residual_s = 0, jacobian_s = 0, linear_solver_s = 0,
         minimizer_s = 0;
  double cpu_s = 0;  // user + system of the child while it ran fn()
  int num_trace = 0;
  double trace_cost[256] = {};
  double trace_time[256] = {};  // since the start of setup
  int num_trace_cpu = 0;
  double trace_cpu[256] = {};  // process CPU time since the start of setup
};

void FillCpuTrace(RunResult* r, const std::vector<double>& cpu) {
  r->num_trace_cpu = static_cast<int>(std::min<size_t>(cpu.size(), 256));
  for (int i = 0; i < r->num_trace_cpu; ++i) r->trace_cpu[i] = cpu[i];
}

long CurrentRssKb() {
  std::ifstream statm("/proc/self/statm");
  long pages = 0, resident = 0;
  statm >> pages >> resident;
  return resident * (sysconf(_SC_PAGESIZE) / 1024);
}

template <typename Fn>
RunResult InChild(Fn fn) {
  int fd[2];
  if (pipe(fd) != 0) return {};
  const pid_t pid = fork();
  if (pid == 0) {
    close(fd[0]);
    const long rss0 = CurrentRssKb();
    auto cpu = [] {
      rusage u{};
      getrusage(RUSAGE_SELF, &u);
      return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
    };
    const double cpu0 = cpu();
    RunResult r = fn();
    r.cpu_s = cpu() - cpu0;
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    r.peak_rss_growth_kb = ru.ru_maxrss - rss0;
    const ssize_t n = write(fd[1], &r, sizeof(r));
    (void)n;
    close(fd[1]);
    _exit(0);
  }
  close(fd[1]);
  RunResult r;
  const ssize_t n = read(fd[0], &r, sizeof(r));
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (n != static_cast<ssize_t>(sizeof(r))) r.final_cost = -1;
  return r;
}

void FillTrace(RunResult* r, const std::vector<double>& costs, const std::vector<double>& times,
               double offset) {
  r->num_trace = static_cast<int>(std::min<size_t>(costs.size(), 256));
  for (int i = 0; i < r->num_trace; ++i) {
    r->trace_cost[i] = costs[i];
    r->trace_time[i] = times[i] + offset;
  }
}

RunResult RunBaseline(const BalProblem& bal_in, int threads) {
  // The working copy is made before the fork (the child writes to its
  // copy-on-write pages): copying the input is harness work, not timed.
  BalProblem bal = bal_in;
  return InChild([&] {
    RunResult r;
    Timer total;
    const double cpu_start = ProcessCpuSeconds();
    ceres::Problem problem;
    for (int i = 0; i < bal.num_observations; ++i) {
      // Leave out what ours leaves out: points behind the camera at the start
      // (BAL: in front iff P_z < 0), so both solve the same problem.
      const double* cam = &bal.parameters[9 * bal.camera_index[i]];
      const double* X = &bal.parameters[9 * bal.num_cameras + 3 * bal.point_index[i]];
      double P[3];
      ceres::AngleAxisRotatePoint(cam, X, P);
      if (!(P[2] + cam[5] < 0)) continue;
      auto* cost = new ceres::AutoDiffCostFunction<SnavelyReprojectionError, 2, 9, 3>(
          new SnavelyReprojectionError(bal.observations[2 * i], bal.observations[2 * i + 1]));
      problem.AddResidualBlock(cost, nullptr, &bal.parameters[9 * bal.camera_index[i]],
                               &bal.parameters[9 * bal.num_cameras + 3 * bal.point_index[i]]);
    }
    r.setup_s = total.ElapsedSeconds();
    ceres::Solver::Options o;
    o.linear_solver_type = ceres::SPARSE_SCHUR;
    o.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
    o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    o.max_num_iterations = IterationLimit();
    o.num_threads = threads;
    o.function_tolerance = o.gradient_tolerance = o.parameter_tolerance = 1e-16;
    o.logging_type = ceres::SILENT;
    std::vector<double> cpu_trace;
    CpuTimeCallback cpu_callback(cpu_start, &cpu_trace);
    o.callbacks.push_back(&cpu_callback);
    ceres::Solver::Summary s;
    ceres::Solve(o, &problem, &s);
    FillCpuTrace(&r, cpu_trace);
    r.total_s = total.ElapsedSeconds();
    r.initial_cost = s.initial_cost;
    r.final_cost = s.final_cost;
    r.iterations = static_cast<int>(s.iterations.size()) - 1;
    r.preprocessor_s = s.preprocessor_time_in_seconds;
    r.residual_s = s.residual_evaluation_time_in_seconds;
    r.jacobian_s = s.jacobian_evaluation_time_in_seconds;
    r.linear_solver_s = s.linear_solver_time_in_seconds;
    r.minimizer_s = s.minimizer_time_in_seconds;
    std::vector<double> costs, times;
    for (const auto& it : s.iterations) {
      costs.push_back(it.cost);
      times.push_back(it.cumulative_time_in_seconds);
    }
    FillTrace(&r, costs, times, r.setup_s);
    return r;
  });
}

RunResult RunOurs(const amloc::Map& map_in, int threads, bool analytic,
                  amloc::BaLinearSolver solver, bool rotation_vector = true) {
  amloc::Map map = map_in;  // before the fork, as in RunBaseline
  return InChild([&] {
    RunResult r;
    amloc::BundleAdjustmentOptions o;
    o.refine_focal = true;
    o.refine_distortion = true;
    o.analytic_jacobians = analytic;
    o.rotation_vector_camera_blocks = rotation_vector;
    // No gauge fixing, like the baseline: the same problem, and every camera
    // block (pose + f, k1, k2, merged) has tangent size 9.
    o.gauge = amloc::BaGauge::kNone;
    o.num_threads = threads;
    o.linear_solver = solver;
    o.max_iterations = IterationLimit();
    o.function_tolerance = o.gradient_tolerance = o.parameter_tolerance = 1e-16;
    const amloc::BundleAdjustmentSummary s =
        amloc::BundleAdjust(o, amloc::BundleAdjustmentConfig::Global(map), &map);
    r.setup_s = s.setup_time_s;
    r.total_s = s.time_s;
    r.initial_cost = s.initial_cost;
    r.final_cost = s.success ? s.final_cost : -1;
    r.iterations = s.iterations;
    r.preprocessor_s = s.preprocessor_time_s;
    r.residual_s = s.residual_evaluation_time_s;
    r.jacobian_s = s.jacobian_evaluation_time_s;
    r.linear_solver_s = s.linear_solver_time_s;
    r.minimizer_s = s.minimizer_time_s;
    FillTrace(&r, s.iteration_costs, s.iteration_times_s, s.setup_time_s);
    FillCpuTrace(&r, s.iteration_cpu_times_s);
    return r;
  });
}

struct Dataset {
  std::string label, file;
  bool loaded = false;
  BalProblem bal;
  amloc::Map map;
};

std::map<std::string, Dataset>& Datasets() {
  static std::map<std::string, Dataset> d;
  return d;
}

// results[dataset][config] = runs
std::map<std::string, std::map<std::string, std::vector<RunResult>>>& Results() {
  static std::map<std::string, std::map<std::string, std::vector<RunResult>>> r;
  return r;
}

Dataset* Load(const std::string& label) {
  Dataset& d = Datasets()[label];
  if (!d.loaded) {
    if (!d.bal.Load(DatasetPath(d.file))) return nullptr;
    d.map = amloc::ReadBal(DatasetPath(d.file));
    d.loaded = true;
  }
  return &d;
}

const std::vector<std::string>& Configs() {
  static const std::vector<std::string> c = {
      "baseline-autodiff-1t", "baseline-autodiff-2t", "ours-auto-1t",     "ours-auto-2t",
      "ours-sparse-1t",       "ours-iterative-1t",    "ours-quat-sparse-1t", "ours-autodiff-1t"};
  return c;
}

// ours-*: analytic Jacobians, rotation-vector camera blocks (the defaults)
// unless named: auto = BaLinearSolver::kAuto (DENSE_SCHUR here: 21 and 49
// camera blocks), sparse = SPARSE_SCHUR, iterative = ITERATIVE_SCHUR +
// SCHUR_JACOBI, quat-sparse = the [quaternion | t | params] block on a
// product manifold with SPARSE_SCHUR (the previous path), autodiff = the
// autodiff variant (quaternion block), SPARSE_SCHUR.
RunResult RunConfig(const Dataset& d, const std::string& config) {
  using amloc::BaLinearSolver;
  if (config == "baseline-autodiff-1t") return RunBaseline(d.bal, 1);
  if (config == "baseline-autodiff-2t") return RunBaseline(d.bal, 2);
  if (config == "ours-auto-1t") return RunOurs(d.map, 1, true, BaLinearSolver::kAuto);
  if (config == "ours-auto-2t") return RunOurs(d.map, 2, true, BaLinearSolver::kAuto);
  if (config == "ours-sparse-1t") return RunOurs(d.map, 1, true, BaLinearSolver::kSparseSchur);
  if (config == "ours-iterative-1t") {
    return RunOurs(d.map, 1, true, BaLinearSolver::kIterativeSchur);
  }
  if (config == "ours-quat-sparse-1t") {
    return RunOurs(d.map, 1, true, BaLinearSolver::kSparseSchur, /*rotation_vector=*/false);
  }
  return RunOurs(d.map, 1, false, BaLinearSolver::kSparseSchur);  // ours-autodiff-1t
}

void BM_Ba(benchmark::State& state, std::string label, std::string config) {
  Dataset* d = Load(label);
  if (!d) {
    state.SkipWithError("BAL dataset not found (set AMLOC_DATASETS)");
    return;
  }
  for (auto _ : state) {
    const RunResult r = RunConfig(*d, config);
    state.SetIterationTime(r.total_s);
    state.counters["cpu_s"] = r.cpu_s;
    state.counters["final_cost"] = r.final_cost;
    state.counters["iterations"] = r.iterations;
    state.counters["peak_rss_MB"] = r.peak_rss_growth_kb / 1024.0;
    state.counters["jacobian_s"] = r.jacobian_s;
    state.counters["linear_solver_s"] = r.linear_solver_s;
    Results()[label][config].push_back(r);
  }
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

double Min(const std::vector<double>& v) {
  return v.empty() ? 0 : *std::min_element(v.begin(), v.end());
}

double TimeToCost(const RunResult& r, double target) {
  for (int i = 0; i < r.num_trace; ++i) {
    if (r.trace_cost[i] <= target) return r.trace_time[i];
  }
  return -1;
}

// Process CPU time until the cost first reaches target (-1: never, or no
// CPU trace aligned with the cost trace).
double CpuToCost(const RunResult& r, double target) {
  if (r.num_trace_cpu != r.num_trace) return -1;
  for (int i = 0; i < r.num_trace; ++i) {
    if (r.trace_cost[i] <= target) return r.trace_cpu[i];
  }
  return -1;
}

int IterationsToCost(const RunResult& r, double target) {
  for (int i = 0; i < r.num_trace; ++i) {
    if (r.trace_cost[i] <= target) return i;
  }
  return -1;
}

std::string LoadAverage() {
  double l[3] = {0, 0, 0};
  if (getloadavg(l, 3) != 3) return "?";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.2f %.2f %.2f", l[0], l[1], l[2]);
  return buf;
}

// Every run as CSV (AMLOC_BA_BENCH_CSV=FILE): one row per run.
void WriteCsv(const std::string& path) {
  std::ofstream out(path);
  out << "problem,config,rep,total_s,to_target_s,cpu_to_target_s,iterations_to_target,cpu_s,"
         "cpu_iteration0_s,initial_cost,"
         "final_cost,iterations,setup_s,preprocessor_s,residual_s,jacobian_s,linear_solver_s,"
         "minimizer_s,peak_rss_growth_MB\n";
  char buf[512];
  for (auto& [label, configs] : Results()) {
    double worst_final = 0;
    for (const char* c : {"baseline-autodiff-1t", "ours-auto-1t"}) {
      for (const RunResult& r : configs[c]) worst_final = std::max(worst_final, r.final_cost);
    }
    const double target = 1.001 * worst_final;
    for (auto& [config, runs] : configs) {
      for (size_t k = 0; k < runs.size(); ++k) {
        const RunResult& r = runs[k];
        std::snprintf(buf, sizeof(buf),
                      "%s,%s,%zu,%.6f,%.6f,%.6f,%d,%.6f,%.6f,%.10g,%.10g,%d,%.6f,%.6f,%.6f,%.6f,%.6f,"
                      "%.6f,%.2f\n",
                      label.c_str(), config.c_str(), k + 1, r.total_s, TimeToCost(r, target),
                      CpuToCost(r, target), IterationsToCost(r, target), r.cpu_s,
                      r.num_trace_cpu > 0 ? r.trace_cpu[0] : -1.0, r.initial_cost, r.final_cost,
                      r.iterations, r.setup_s, r.preprocessor_s, r.residual_s, r.jacobian_s,
                      r.linear_solver_s, r.minimizer_s, r.peak_rss_growth_kb / 1024.0);
        out << buf;
      }
    }
  }
}

void PrintComparison(const std::string& load_before) {
  std::printf(
      "\nBA comparison (medians over %d repetitions, min in []; iteration limit %d, tolerances "
      "1e-16; load average before %s, after %s)\n",
      Repetitions(), IterationLimit(), load_before.c_str(), LoadAverage().c_str());
  for (auto& [label, configs] : Results()) {
    const auto& base = configs["baseline-autodiff-1t"];
    const auto& ours = configs["ours-auto-1t"];
    if (base.empty() || ours.empty()) continue;
    double worst_final = 0;
    for (const auto* runs : {&base, &ours}) {
      for (const RunResult& r : *runs) worst_final = std::max(worst_final, r.final_cost);
    }
    const double target = 1.001 * worst_final;
    const double base_final = Median([&] {
      std::vector<double> v;
      for (const RunResult& r : base) v.push_back(r.final_cost);
      return v;
    }());
    std::printf("\n%s: target cost %.8g (1.001 x the larger final cost of baseline-autodiff-1t "
                "and ours-auto-1t)\n",
                label.c_str(), target);
    std::printf("%-21s %6s %6s %6s %6s %6s %6s %3s %13s %9s %4s %6s %6s %6s %6s %6s %6s\n",
                "config", "to_tgt", "[min]", "cputgt", "[min]", "total", "cpuall", "itt",
                "final_cost", "vs_base", "iter", "setup", "preprc", "resid", "jacob", "linsol",
                "peakMB");
    struct Stats {
      double to_target = 0, to_target_min = 0, cpu_to_target = 0, cpu_to_target_min = 0, cpu = 0;
    };
    Stats base_stats;
    std::map<std::string, Stats> stats;
    for (auto& [config, runs] : configs) {
      std::vector<double> total, to_target, cpu_to_target, final_cost, setup, pre, res, jac, lin,
          rss, cpu, itt;
      for (const RunResult& r : runs) {
        cpu.push_back(r.cpu_s);
        total.push_back(r.total_s);
        to_target.push_back(TimeToCost(r, target));
        cpu_to_target.push_back(CpuToCost(r, target));
        itt.push_back(IterationsToCost(r, target));
        final_cost.push_back(r.final_cost);
        setup.push_back(r.setup_s);
        pre.push_back(r.preprocessor_s);
        res.push_back(r.residual_s);
        jac.push_back(r.jacobian_s);
        lin.push_back(r.linear_solver_s);
        rss.push_back(r.peak_rss_growth_kb / 1024.0);
      }
      Stats& st = stats[config];
      st = {Median(to_target), Min(to_target), Median(cpu_to_target), Min(cpu_to_target),
            Median(cpu)};
      if (config == "baseline-autodiff-1t") base_stats = st;
      std::printf(
          "%-21s %6.3f %6.3f %6.3f %6.3f %6.3f %6.3f %3.0f %13.8g %+9.1e %4d %6.3f %6.3f %6.3f "
          "%6.3f %6.3f %6.1f\n",
          config.c_str(), st.to_target, st.to_target_min, st.cpu_to_target, st.cpu_to_target_min,
          Median(total), st.cpu, Median(itt), Median(final_cost),
          Median(final_cost) / base_final - 1, runs[0].iterations, Median(setup), Median(pre),
          Median(res), Median(jac), Median(lin), Median(rss));
    }
    std::printf("  speed-up vs baseline-autodiff-1t (median/median, [min/min]):\n");
    for (auto& [config, st] : stats) {
      if (st.to_target > 0 && base_stats.to_target > 0 && st.cpu_to_target > 0 &&
          base_stats.cpu_to_target > 0) {
        std::printf(
            "    %-21s wall to target %.2fx [%.2fx], CPU to target %.2fx [%.2fx], CPU of the "
            "whole run %.2fx\n",
            config.c_str(), base_stats.to_target / st.to_target, base_stats.to_target_min / st.to_target_min,
            base_stats.cpu_to_target / st.cpu_to_target,
            base_stats.cpu_to_target_min / st.cpu_to_target_min, base_stats.cpu / st.cpu);
      } else {
        std::printf("    %-21s does not reach the target cost (or no CPU trace)\n",
                    config.c_str());
      }
    }
  }
}

void Register() {
  Datasets()["ladybug-49"].file = "problem-49-7776-pre.txt";
  Datasets()["trafalgar-21"].file = "problem-21-11315-pre.txt";
  for (const std::string label : {"ladybug-49", "trafalgar-21"}) {
    for (const std::string& config : Configs()) {
      benchmark::RegisterBenchmark(("BM_Ba/" + label + "/" + config).c_str(), BM_Ba, label, config)
          ->UseManualTime()
          ->Unit(benchmark::kMillisecond)
          ->Iterations(1)
          ->Repetitions(Repetitions())
          ->ReportAggregatesOnly(false);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  amloc::InitLogging(argv[0], false);
  Register();
  const std::string load_before = LoadAverage();
  const char* interleave = std::getenv("AMLOC_BA_BENCH_INTERLEAVE");
  if (interleave && std::string(interleave) == "1") {
    for (int rep = 0; rep < Repetitions(); ++rep) {
      for (const std::string label : {"ladybug-49", "trafalgar-21"}) {
        const Dataset* d = Load(label);
        if (!d) {
          std::fprintf(stderr, "%s: BAL dataset not found (set AMLOC_DATASETS)\n", label.c_str());
          continue;
        }
        for (const std::string& config : Configs()) {
          const RunResult r = RunConfig(*d, config);
          std::fprintf(stderr, "rep %d %s %s: %.3f s wall, %.3f s CPU, final cost %.8g\n", rep + 1,
                       label.c_str(), config.c_str(), r.total_s, r.cpu_s, r.final_cost);
          Results()[label][config].push_back(r);
        }
      }
    }
  } else {
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
  }
  PrintComparison(load_before);
  if (const char* csv = std::getenv("AMLOC_BA_BENCH_CSV")) WriteCsv(csv);
  return 0;
}
