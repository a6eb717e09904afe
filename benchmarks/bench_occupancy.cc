// OctoMap refresh of a growing map (session 11): what one snapshot's
// OccupancyMap::InsertKeyframes costs when the map gains its newest keyframe,
// now that it also walks every older keyframe's features for observations
// that have no ray yet ("late rays"), side by side with the former rule
// (the newest keyframe's scan only, InsertKeyframe).
//
// The scene: the synthetic room of bench_planning (64,000 wall landmarks, a
// full turn) seen by N keyframes; the tree holds keyframes 1..N-1 (built
// from the snapshot without the newest keyframe and without the points only
// it and the older ones share, as a SLAM that triangulates them with the new
// keyframe would have it); the timed call inserts snapshot N.
//
// Reading a .bt file (session 12): OccupancyMap::ReadBinary, which checks
// the header and the node stream before liboctomap reads it, side by side
// with liboctomap's reader alone, on the one-shot OctoMap of that room.
//
// Sub-cell free evidence (session 13, OccupancyOptions::free_subcells): a
// one-shot build of that room's 100-keyframe snapshot, a CollisionField
// around the first keyframe and 10,000 ball queries in it, each with the
// option off (the cell test, argument 0) and on (argument 1).
//
// View carving (session 22, OccupancyOptions::view_carving): the one-shot
// build of the 100-keyframe snapshot with it off (argument 0) and on (1),
// in that room (64,000 landmarks) and in one with 4,000.
//
//   build/bin/bench_occupancy --benchmark_counters_tabular=true
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <utility>

#include <octomap/OcTree.h>

#include <benchmark/benchmark.h>

#include "amloc/map/synthetic.h"
#include "amloc/occupancy/occupancy_map.h"

namespace amloc {
namespace {

struct Growth {
  Map full;     // N keyframes
  Map partial;  // the first N - 1, without the points they share with the newest
  keyframe_t newest = kInvalidKeyframeId;
  size_t shared = 0;  // observations of the older keyframes of those points
};

const Growth& GetGrowth(int keyframes, int landmarks = 64000) {
  static std::map<std::pair<int, int>, std::unique_ptr<Growth>> cache;
  auto& slot = cache[{keyframes, landmarks}];
  if (!slot) {
    slot = std::make_unique<Growth>();
    SynthOptions so;
    so.num_landmarks = landmarks;
    so.num_keyframes = keyframes;
    so.full_turn = true;
    so.keep_truth = false;
    slot->full = SynthesizeRoom(so).map;
    slot->newest = slot->full.keyframes().rbegin()->first;
    slot->partial = slot->full;
    std::vector<point3D_t> shared;
    for (const auto& [pid, pt] : slot->full.points()) {
      bool newest = false;
      size_t older = 0;
      for (const TrackElement& e : pt.track) {
        if (e.keyframe_id == slot->newest) newest = true; else ++older;
      }
      if (newest && older > 0) {
        shared.push_back(pid);
        slot->shared += older;
      }
    }
    for (const point3D_t pid : shared) slot->partial.DeletePoint(pid);
    slot->partial.DeleteKeyframe(slot->newest);
  }
  return *slot;
}

size_t Observations(const Map& map) {
  size_t n = 0;
  for (const auto& [id, kf] : map.keyframes())
    for (const Feature& f : kf.features) n += f.IsMapped();
  return n;
}

void BM_RefreshWithLateRays(benchmark::State& state) {
  const Growth& g = GetGrowth(static_cast<int>(state.range(0)));
  size_t late = 0;
  for (auto _ : state) {
    state.PauseTiming();
    OccupancyMap occ = OccupancyMap::FromMap(g.partial, OccupancyOptions());
    state.ResumeTiming();
    occ.InsertKeyframes(g.full);
    state.PauseTiming();
    late = occ.Stats().num_late_rays_inserted;
    state.ResumeTiming();
  }
  state.counters["keyframes"] = double(g.full.keyframes().size());
  state.counters["observations"] = double(Observations(g.full));
  state.counters["late_rays"] = double(late);
}
BENCHMARK(BM_RefreshWithLateRays)->Arg(25)->Arg(100)->Unit(benchmark::kMillisecond);

// The former rule, for comparison: only the newest keyframe's scan.
void BM_RefreshNewestKeyframeOnly(benchmark::State& state) {
  const Growth& g = GetGrowth(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    state.PauseTiming();
    OccupancyMap occ = OccupancyMap::FromMap(g.partial, OccupancyOptions());
    state.ResumeTiming();
    occ.InsertKeyframe(g.full, g.newest);
  }
  state.counters["keyframes"] = double(g.full.keyframes().size());
  state.counters["observations"] = double(Observations(g.full));
  state.counters["late_rays"] = 0;
}
BENCHMARK(BM_RefreshNewestKeyframeOnly)->Arg(25)->Arg(100)->Unit(benchmark::kMillisecond);

// The walk alone: a snapshot with nothing new (every keyframe inserted, every
// observation has its ray), the cost each refresh pays now.
void BM_RefreshNothingNew(benchmark::State& state) {
  const Growth& g = GetGrowth(static_cast<int>(state.range(0)));
  OccupancyMap occ = OccupancyMap::FromMap(g.full, OccupancyOptions());
  for (auto _ : state) benchmark::DoNotOptimize(occ.InsertKeyframes(g.full));
  state.counters["keyframes"] = double(g.full.keyframes().size());
  state.counters["observations"] = double(Observations(g.full));
}
BENCHMARK(BM_RefreshNothingNew)->Arg(25)->Arg(100)->Unit(benchmark::kMicrosecond);

// The .bt bytes of the one-shot OctoMap of the N-keyframe room.
const std::string& BtBytes(int keyframes) {
  static std::map<int, std::string> cache;
  std::string& bytes = cache[keyframes];
  if (bytes.empty()) {
    std::ostringstream out;
    OccupancyMap::FromMap(GetGrowth(keyframes).full, OccupancyOptions()).WriteBinary(out);
    bytes = out.str();
  }
  return bytes;
}

void BM_ReadBinaryChecked(benchmark::State& state) {
  const std::string& bytes = BtBytes(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    std::istringstream in(bytes);
    const OccupancyMap occ = OccupancyMap::ReadBinary(in, "bench.bt");
    benchmark::DoNotOptimize(occ.options().resolution);
  }
  state.counters["bytes"] = static_cast<double>(bytes.size());
}
BENCHMARK(BM_ReadBinaryChecked)->Arg(100)->Unit(benchmark::kMillisecond);

// The baseline: liboctomap's reader alone (no checks, no copy of the input).
void BM_ReadBinaryLiboctomapOnly(benchmark::State& state) {
  const std::string& bytes = BtBytes(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    std::istringstream in(bytes);
    octomap::OcTree tree(0.1);
    benchmark::DoNotOptimize(tree.readBinary(in));
  }
  state.counters["bytes"] = static_cast<double>(bytes.size());
}
BENCHMARK(BM_ReadBinaryLiboctomapOnly)->Arg(100)->Unit(benchmark::kMillisecond);

OccupancyOptions SubcellArg(int64_t on) {
  OccupancyOptions oo;
  oo.free_subcells = on != 0;
  return oo;
}

void BM_BuildFromMap(benchmark::State& state) {
  const Growth& g = GetGrowth(100);
  const OccupancyOptions oo = SubcellArg(state.range(0));
  size_t masks = 0;
  for (auto _ : state) {
    OccupancyMap occ = OccupancyMap::FromMap(g.full, oo);
    masks = occ.Stats().num_subcell_masks;
    benchmark::DoNotOptimize(masks);
  }
  state.counters["subcell_masks"] = double(masks);
}
BENCHMARK(BM_BuildFromMap)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_BuildFromMapViewCarving(benchmark::State& state) {
  const Growth& g = GetGrowth(100, int(state.range(1)));
  OccupancyOptions oo;
  oo.view_carving = state.range(0) != 0;
  OccupancyStats st;
  for (auto _ : state) {
    OccupancyMap occ = OccupancyMap::FromMap(g.full, oo);
    st = occ.Stats();
    benchmark::DoNotOptimize(st);
  }
  state.counters["observations"] = double(Observations(g.full));
  state.counters["view_triangles"] = double(st.num_view_triangles);
  state.counters["view_cells"] = double(st.num_view_carved_cells);
  state.counters["free_m3"] = st.free_volume;
}
BENCHMARK(BM_BuildFromMapViewCarving)
    ->Args({0, 64000})->Args({1, 64000})->Args({0, 4000})->Args({1, 4000})
    ->Unit(benchmark::kMillisecond);

void BM_FieldQueries(benchmark::State& state) {
  const Growth& g = GetGrowth(100);
  const OccupancyMap occ = OccupancyMap::FromMap(g.full, SubcellArg(state.range(0)));
  const Eigen::Vector3d c = g.full.keyframes().begin()->second.Centre();
  const Eigen::Vector3d half(1.5, 1.5, 0.75);
  double sum = 0.0;
  for (auto _ : state) {
    const CollisionField field(occ, c - half, c + half, 0.4);
    for (int i = 0; i < 10000; ++i) {
      // A fixed 3D lattice walk through the box.
      const Eigen::Vector3d p = c - half + Eigen::Vector3d((i % 25) * 0.12, (i / 25 % 20) * 0.15,
                                                           (i / 500) * 0.075);
      sum += field.CollisionProbability(p);
    }
  }
  benchmark::DoNotOptimize(sum);
  state.counters["queries"] = 10000;
}
BENCHMARK(BM_FieldQueries)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace amloc

BENCHMARK_MAIN();
