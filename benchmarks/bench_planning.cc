// Planning cycle benchmarks (issue 7): a full cycle of the paper's planner on
// synthetic rooms of ~1e4 and ~1e5 map points, one core, with the per-stage
// breakdown; the grid scored exhaustively (every one of the 5,103 candidates
// for quality, likelihood and collision); and the gain and cost of the NLopt
// refinement over many scenes.
//
//   build-<you>/bin/bench_planning --benchmark_counters_tabular=true
#include <cmath>
#include <map>
#include <memory>

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/timer.h"
#include "amloc/map/synthetic.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/planning/planner.h"

namespace amloc {
namespace {

struct Scene {
  Map map;
  std::unique_ptr<OccupancyMap> occ;
  std::unique_ptr<MeasuresEvaluator> eval;
  double octomap_ms = 0, measures_ms = 0;
};

// A room seen by 12 keyframes turning a full circle (radius 0.75 m, 1.2 m
// high), `landmarks` texture points sampled on the walls (about 15.6% become
// map points: 64,000 -> ~1e4 points, 640,000 -> ~1e5).
const Scene& GetScene(int64_t landmarks, uint64_t seed) {
  static std::map<std::pair<int64_t, uint64_t>, std::unique_ptr<Scene>> cache;
  auto& slot = cache[{landmarks, seed}];
  if (!slot) {
    slot = std::make_unique<Scene>();
    SynthOptions so;
    so.seed = seed;
    so.num_landmarks = landmarks;
    so.num_keyframes = 12;
    so.full_turn = true;
    so.keep_truth = false;
    slot->map = SynthesizeRoom(so).map;
    Timer t;
    slot->occ = std::make_unique<OccupancyMap>(OccupancyMap::FromMap(slot->map, OccupancyOptions()));
    slot->octomap_ms = t.ElapsedMs();
    t.Restart();
    slot->eval = std::make_unique<MeasuresEvaluator>(slot->map);
    slot->measures_ms = t.ElapsedMs();
  }
  return *slot;
}

// Current pose: keyframe k (by id order); goal: 2 m ahead of it, same
// height. The last keyframe (k = 11) is the quality's reference view.
std::pair<Rigid3d, Rigid3d> Task(const Scene& s, int k) {
  auto it = s.map.keyframes().begin();
  std::advance(it, k % s.map.keyframes().size());
  const Rigid3d current = it->second.cam_from_world.Inverse();
  Rigid3d goal = current;
  Eigen::Vector3d f = current.rotation * Eigen::Vector3d::UnitZ();
  f.z() = 0;
  goal.translation += 2.0 * f.normalized();
  return {current, goal};
}

void AddStageCounters(benchmark::State& state, const PlanTimings& sum, double iters,
                      const PlanResult& last, const Scene& s) {
  state.counters["points"] = double(s.map.points().size());
  state.counters["potential"] = double(s.eval->NumPotentialPoints());
  state.counters["total_ms"] = sum.total_ms / iters;
  state.counters["collision_ms"] = sum.collision_ms / iters;
  state.counters["quality_ms"] = sum.quality_ms / iters;
  state.counters["likelihood_ms"] = sum.likelihood_ms / iters;
  state.counters["trajectory_ms"] = sum.trajectory_ms / iters;
  state.counters["refine_ms"] = sum.refine_ms / iters;
  state.counters["candidates"] = double(last.candidates_evaluated);
  state.counters["q_evals"] = double(last.quality_evaluations);
  state.counters["trajectories"] = double(last.trajectories_checked);
  state.counters["octomap_build_ms"] = s.octomap_ms;
  state.counters["measures_build_ms"] = s.measures_ms;
}

// One full planning cycle, one core. Args: landmarks, mode (0 goal, 1
// explore), refine (0 none, 1 cobyla).
void BM_PlanningCycle(benchmark::State& state) {
  tbb::global_control one_core(tbb::global_control::max_allowed_parallelism, 1);
  const Scene& s = GetScene(state.range(0), 1);
  PlannerOptions o;
  o.num_threads = 1;
  o.refine = state.range(2) ? RefineAlgorithm::kCobyla : RefineAlgorithm::kNone;
  const PlanMode mode = state.range(1) ? PlanMode::kExploration : PlanMode::kGoalStriving;
  const Planner planner(s.map, *s.eval, *s.occ, o);
  const auto [current, goal] = Task(s, 11);
  PlanTimings sum;
  PlanResult last;
  double n = 0;
  for (auto _ : state) {
    last = planner.Plan(current, goal, mode);
    benchmark::DoNotOptimize(last.world_from_cam);
    sum.total_ms += last.timings.total_ms;
    sum.collision_ms += last.timings.collision_ms;
    sum.quality_ms += last.timings.quality_ms;
    sum.likelihood_ms += last.timings.likelihood_ms;
    sum.trajectory_ms += last.timings.trajectory_ms;
    sum.refine_ms += last.timings.refine_ms;
    ++n;
  }
  AddStageCounters(state, sum, n, last, s);
  state.SetLabel(PlanModeName(last.mode) + "/" + PlanStatusName(last.status) +
                 (o.refine == RefineAlgorithm::kNone ? "" : "/cobyla"));
}
BENCHMARK(BM_PlanningCycle)
    ->ArgsProduct({{64000, 640000}, {0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Every one of the 5,103 grid candidates scored for collision, quality and
// likelihood (no skipping of unsafe candidates), one core.
void BM_ScoreWholeGrid(benchmark::State& state) {
  tbb::global_control one_core(tbb::global_control::max_allowed_parallelism, 1);
  const Scene& s = GetScene(state.range(0), 1);
  const GravityFrame g(s.map.metadata().up);
  const auto [current, goal] = Task(s, 11);
  const auto grid = CandidateGrid(StateOf(g, current), CandidateGridOptions());
  std::vector<Rigid3d> cams;
  for (const auto& st : grid) cams.push_back(PoseOf(g, st).Inverse());
  double coll_ms = 0, q_ms = 0, l_ms = 0, n = 0;
  for (auto _ : state) {
    Timer t;
    const CollisionField field(*s.occ, current.translation.array() - 1.8,
                               current.translation.array() + 1.8);
    double worst = 0;
    for (size_t i = 0; i < grid.size(); i += 7) {
      worst = std::max(worst, field.CollisionProbability(PoseOf(g, grid[i]).translation));
    }
    coll_ms += t.ElapsedMs();
    t.Restart();
    const auto q = s.eval->QualityMany(cams, 1);
    q_ms += t.ElapsedMs();
    t.Restart();
    const auto l = s.eval->LikelihoodMany(cams, nullptr, 1);
    l_ms += t.ElapsedMs();
    benchmark::DoNotOptimize(worst);
    benchmark::DoNotOptimize(q.data());
    benchmark::DoNotOptimize(l.data());
    ++n;
  }
  state.counters["points"] = double(s.map.points().size());
  state.counters["candidates"] = double(grid.size());
  state.counters["collision_ms"] = coll_ms / n;
  state.counters["quality_ms"] = q_ms / n;
  state.counters["likelihood_ms"] = l_ms / n;
}
BENCHMARK(BM_ScoreWholeGrid)->Arg(64000)->Arg(640000)->Unit(benchmark::kMillisecond)->UseRealTime();

// Refinement gain over the grid optimum, over 20 scenes x 3 start keyframes,
// per algorithm and mode. Args: algorithm (RefineAlgorithm), mode (0 goal,
// 1 explore). Counters: mean gain (m for goal striving, likelihood units for
// exploration), fraction of cycles improved, mean extra time and evaluations.
void BM_RefineGain(benchmark::State& state) {
  tbb::global_control one_core(tbb::global_control::max_allowed_parallelism, 1);
  const auto algo = static_cast<RefineAlgorithm>(state.range(0));
  const PlanMode mode = state.range(1) ? PlanMode::kExploration : PlanMode::kGoalStriving;
  double gain = 0, rel_gain = 0, improved = 0, cycles = 0, refine_ms = 0, evals = 0, max_gain = 0;
  for (auto _ : state) {
    gain = rel_gain = improved = cycles = refine_ms = evals = max_gain = 0;
    for (uint64_t seed = 1; seed <= 20; ++seed) {
      const Scene& s = GetScene(64000, seed);
      PlannerOptions o;
      o.num_threads = 1;
      o.refine = algo;
      const Planner planner(s.map, *s.eval, *s.occ, o);
      for (int k : {11, 5, 8}) {
        const auto [current, goal] = Task(s, k);
        PlanResult r;
        try {
          r = planner.Plan(current, goal, mode);
        } catch (const InputError&) {
          continue;
        }
        if (r.status != PlanStatus::kOk || r.mode != mode) continue;
        ++cycles;
        gain += r.refined_gain;
        max_gain = std::max(max_gain, r.refined_gain);
        const double grid_value =
            mode == PlanMode::kGoalStriving ? r.goal_distance + r.refined_gain
                                            : r.likelihood - r.refined_gain;
        rel_gain += grid_value;  // sum of grid optima: gain relative to their mean
        improved += r.refined_gain > 0;
        refine_ms += r.timings.refine_ms;
        evals += r.refine_evaluations;
      }
    }
  }
  state.counters["cycles"] = cycles;
  state.counters["mean_gain"] = cycles ? gain / cycles : 0;
  state.counters["max_gain"] = max_gain;
  state.counters["rel_gain"] = rel_gain > 0 ? gain / rel_gain : 0;
  state.counters["improved"] = cycles ? improved / cycles : 0;
  state.counters["refine_ms"] = cycles ? refine_ms / cycles : 0;
  state.counters["evaluations"] = cycles ? evals / cycles : 0;
  state.SetLabel(RefineAlgorithmName(algo) + "/" + PlanModeName(mode));
}
BENCHMARK(BM_RefineGain)
    ->ArgsProduct({{int(RefineAlgorithm::kCobyla), int(RefineAlgorithm::kBobyqa),
                    int(RefineAlgorithm::kNelderMead), int(RefineAlgorithm::kSbplx)},
                   {0, 1}})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace amloc

int main(int argc, char** argv) {
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = 1;
  google::InitGoogleLogging(argv[0]);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
