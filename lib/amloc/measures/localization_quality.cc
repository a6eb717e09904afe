#include "amloc/measures/localization_quality.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/measures/frustum_index.h"
#include "amloc/measures/point_quality.h"

namespace amloc {

namespace {

bool IsPowerOfTwo(int v) { return v >= 1 && (v & (v - 1)) == 0; }

int Log2(int v) {
  int l = 0;
  while ((1 << l) < v) ++l;
  return l;
}

// Weights w(x, y) = d(x, y) / d_max(x) of Eq. (9) on an n x n grid, row-major
// n^2 x n^2 (row x). For n = 1 the table is [0] and unused.
std::vector<double> RelativeWeights(int n) {
  const int m = n * n;
  std::vector<double> w(static_cast<size_t>(m) * m, 0.0);
  for (int x = 0; x < m; ++x) {
    const double xi = x % n, xj = x / n;
    double dmax = 0.0;
    for (int y = 0; y < m; ++y) {
      const double di = (y % n) - xi, dj = (y / n) - xj;
      const double d = std::sqrt(di * di + dj * dj);
      w[static_cast<size_t>(x) * m + y] = d;
      dmax = std::max(dmax, d);
    }
    for (int y = 0; y < m; ++y) {
      double& v = w[static_cast<size_t>(x) * m + y];
      v = dmax > 0 ? v / dmax : 0.0;
    }
  }
  return w;
}

// Mean of s_r (Eq. 9) with a precomputed weight table.
double MeanRelativeScoreWithTable(const double* values, int n, const std::vector<double>& w) {
  if (n == 1) return values[0];
  const int m = n * n;
  double sum = 0.0;
  for (int x = 0; x < m; ++x) {
    const double qx = values[x];
    if (qx == 0.0) continue;
    const double* wx = w.data() + static_cast<size_t>(x) * m;
    // Four partial maxima (the maximum of non-negative products does not
    // depend on the order), which the compiler keeps in vector registers.
    double best[4] = {0.0, 0.0, 0.0, 0.0};
    int y = 0;
    for (; y + 4 <= m; y += 4) {
      for (int j = 0; j < 4; ++j) best[j] = std::max(best[j], values[y + j] * wx[y + j]);
    }
    for (; y < m; ++y) best[0] = std::max(best[0], values[y] * wx[y]);
    sum += qx * std::max(std::max(best[0], best[1]), std::max(best[2], best[3]));
  }
  return sum / m;
}

// Level-l cell values of the robust pyramid from the level-0 q_b.
void PyramidCells(const double* q_b, int bins, int level, int excluded, double* cells) {
  const int n = bins >> level, c = 1 << level;
  for (int cj = 0; cj < n; ++cj) {
    for (int ci = 0; ci < n; ++ci) {
      double v = 0.0;
      for (int j = cj * c; j < cj * c + c; ++j) {
        for (int i = ci * c; i < ci * c + c; ++i) {
          const int ring = std::min(std::min(i, j), std::min(bins - 1 - i, bins - 1 - j));
          if (ring < excluded) continue;
          v = std::max(v, q_b[j * bins + i]);
        }
      }
      cells[cj * n + ci] = v;
    }
  }
}

}  // namespace

void QualityOptions::Check() const {
  const std::string src = "quality options";
  if (alpha_cap && !(std::isfinite(*alpha_cap) && *alpha_cap >= 0)) {
    throw InputError(src, "", "alpha_cap", "must be a finite number >= 0");
  }
  if (n_g < 1) throw InputError(src, "", "n_g", "must be >= 1");
  recognition.Check(src);
  if (!IsPowerOfTwo(bins)) throw InputError(src, "", "bins", "must be a power of two >= 1");
  if (static_cast<int>(excluded_rings.size()) != Log2(bins) + 1) {
    throw InputError(src, "", "excluded_rings",
                     "needs log2(bins) + 1 = " + std::to_string(Log2(bins) + 1) + " entries");
  }
  for (int r : excluded_rings) {
    if (r < 0) throw InputError(src, "", "excluded_rings", "entries must be >= 0");
  }
  if (s0_max && !(std::isfinite(*s0_max) && *s0_max >= 0)) {
    throw InputError(src, "", "s0_max", "must be a finite number >= 0");
  }
  if (leaf_size < 1) throw InputError(src, "", "leaf_size", "must be >= 1");
}

double MeanRelativeScore(const std::vector<double>& values, int n) {
  THROW_CHECK_GE(n, 1);
  THROW_CHECK_EQ(values.size(), static_cast<size_t>(n) * n);
  return MeanRelativeScoreWithTable(values.data(), n, n == 1 ? std::vector<double>{}
                                                             : RelativeWeights(n));
}

std::vector<double> PyramidLevels(const std::vector<double>& q_b, int bins,
                                  const std::vector<int>& excluded_rings) {
  THROW_CHECK(IsPowerOfTwo(bins));
  THROW_CHECK_EQ(q_b.size(), static_cast<size_t>(bins) * bins);
  THROW_CHECK_EQ(static_cast<int>(excluded_rings.size()), Log2(bins) + 1);
  std::vector<double> levels;
  std::vector<double> cells(q_b.size());
  for (int l = 0; l <= Log2(bins); ++l) {
    const int n = bins >> l;
    PyramidCells(q_b.data(), bins, l, excluded_rings[l], cells.data());
    levels.push_back(MeanRelativeScore(std::vector<double>(cells.begin(), cells.begin() + n * n), n));
  }
  return levels;
}

namespace {

// ---------------------------------------------------------------------------
// The per-point kernel of Eq. (5)-(7) for one source keyframe per point.
//
// Pass 1 (ViewBlock, branch-free, four points per step in GCC vector types,
// which the compiler maps to SSE2 or AVX2 instructions): for a block of at
// most kBlock consecutive points, project, test visibility, compute
// max(0, p_alpha p_s) q_f and the accumulator slot bin * kCopies + (index
// mod kCopies); an invisible point goes to the slots of a spill bin (index
// B*B) that is never read. Pass 2 (scalar, no branches): acc[slot] += value.
// Every lane operation is the same IEEE operation, in the same order, as the
// scalar formulas (no fused multiply-adds: the default build has none and
// the AVX2 clone is built without FMA; std::max(a, b) = (a < b) ? b : a and
// std::min(a, b) = (b < a) ? b : a lane by lane), so each p_f q_f term is the
// scalar loop's to the bit; only the summation order of a bin differs (four
// partial sums instead of one), an error of a few ulp of s_0(b) (tested to
// 1e-12 against an independent per-point loop over the Map). The partial sum
// of a point depends on its index only, so Evaluate and EvaluateMany (which
// splits the ranges at cache tiles) give identical bits.
//
// Bins: for a visible point t = u B / W >= 0 and trunc(min(t, B-1)) =
// min(trunc(t), B-1) (trunc is monotone and B-1 an integer), so the clamp is
// done on doubles before the conversion.

// 32-byte vector types are passed only between inlined helpers; GCC still
// warns about their ABI (at the end of the file, hence no pop).
#pragma GCC diagnostic ignored "-Wpsabi"

typedef double D4 __attribute__((vector_size(32)));
typedef int64_t M4 __attribute__((vector_size(32)));  // lane masks: 0 or -1
typedef int32_t I4 __attribute__((vector_size(16)));

#define AMLOC_LANE_INLINE inline __attribute__((always_inline))

AMLOC_LANE_INLINE D4 Load4(const double* p) {
  D4 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
AMLOC_LANE_INLINE D4 Max4(D4 a, D4 b) { return a < b ? b : a; }  // std::max per lane
AMLOC_LANE_INLINE D4 Min4(D4 a, D4 b) { return b < a ? b : a; }  // std::min per lane
AMLOC_LANE_INLINE D4 Sqrt4(D4 a) {
  // Four scalar square roots (IEEE, correctly rounded); with -fno-math-errno
  // (set for this file) the compiler emits one packed sqrtpd.
  return D4{std::sqrt(a[0]), std::sqrt(a[1]), std::sqrt(a[2]), std::sqrt(a[3])};
}

// Points per pass-1 block (stack arrays); a multiple of 4.
constexpr int kBlock = 128;
// Each bin score is summed in kCopies partial sums (point index mod kCopies)
// so that consecutive points in one bin do not wait for each other's
// store-to-load round trip; s_0(b) = (acc_0 + acc_1) + (acc_2 + acc_3).
constexpr int kCopies = 4;
// EvaluateMany: poses scored together, and points per cache tile (2048
// points of 11 doubles = 176 KB, well inside a 512 KB - 1 MB L2 cache).
constexpr int kGroup = 8;
constexpr uint32_t kTile = 2048;
// The SoA arrays are padded by this many entries so that a 4-lane load at
// the last point stays inside the allocation.
constexpr size_t kPad = 3;

struct PointArrays {
  const double *x, *y, *z, *qf;
  const double *nx, *ny, *nz, *b0, *b3, *rise, *fall;
};

struct ViewConstants {
  double r00, r01, r02, r10, r11, r12, r20, r21, r22;
  double t0, t1, t2;
  double cx, cy, cz;
  double fx, fy, ppx, ppy, W, H, bin_u, bin_v;
  int B;
};

// Runtime-dispatched clones: the x86-64 baseline (SSE2, the vector types
// split into two 2-lane halves) and AVX2 (one 4-lane register; no FMA, so the
// results are identical). AMLOC_MEASURES_NO_CLONES builds the baseline only.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__AVX2__) && \
    !defined(AMLOC_MEASURES_NO_CLONES)
#define AMLOC_VIEW_CLONES __attribute__((target_clones("default", "avx2")))
#else
#define AMLOC_VIEW_CLONES
#endif

// Pass 1 over points [begin, begin + n), n <= kBlock. Writes value[k] =
// max(0, p_alpha p_s) q_f (with_angle = false) or value[k] = p_s and
// angle[k] = max(cos alpha, 0) (with_angle = true: the caller applies the
// angle power), bin[k] = flat bin index or B*B (invisible). Lanes past n are
// invisible. Returns the number of visible points.
AMLOC_VIEW_CLONES int ViewBlock(const PointArrays& P, const ViewConstants& V, uint32_t begin,
                                int n, bool with_angle, double* __restrict value,
                                double* __restrict angle, int32_t* __restrict bin) {
  const D4 zero = {0, 0, 0, 0};
  const D4 last = zero + static_cast<double>(V.B - 1);
  const D4 spill_row = zero + static_cast<double>(V.B);
  const M4 lane = {0, 1, 2, 3};
  int vis = 0;
  for (int k = 0; k < n; k += 4) {
    const uint32_t i = begin + static_cast<uint32_t>(k);
    const D4 X = Load4(P.x + i), Y = Load4(P.y + i), Z = Load4(P.z + i);
    const D4 z = V.r20 * X + V.r21 * Y + V.r22 * Z + V.t2;
    const D4 iz = 1.0 / z;
    const D4 x = V.r00 * X + V.r01 * Y + V.r02 * Z + V.t0;
    const D4 y = V.r10 * X + V.r11 * Y + V.r12 * Z + V.t1;
    const D4 u = V.fx * (x * iz) + V.ppx;
    const D4 v = V.fy * (y * iz) + V.ppy;
    const M4 in = (z > 0.0) & (u >= 0.0) & (u < V.W) & (v >= 0.0) & (v < V.H) &
                  ((lane + k) < static_cast<int64_t>(n));
    // Query ray and distance (Eq. 5, 6).
    const D4 dx = V.cx - X, dy = V.cy - Y, dz = V.cz - Z;
    const D4 d2 = dx * dx + dy * dy + dz * dz;
    const D4 inv_dist = 1.0 / Sqrt4(d2);
    const D4 dist = d2 * inv_dist;
    const D4 cos_alpha = (Load4(P.nx + i) * dx + Load4(P.ny + i) * dy + Load4(P.nz + i) * dz) *
                         inv_dist;
    const D4 pa = Max4(cos_alpha, zero);  // p_alpha = 0 for alpha >= pi/2
    const D4 ps = Min4(Max4(Min4((dist - Load4(P.b0 + i)) * Load4(P.rise + i),
                                 (Load4(P.b3 + i) - dist) * Load4(P.fall + i)),
                            zero),
                       zero + 1.0);
    if (with_angle) {
      std::memcpy(value + k, &ps, sizeof(ps));
      std::memcpy(angle + k, &pa, sizeof(pa));
    } else {
      const D4 pf_qf = Max4(zero, pa * ps) * Load4(P.qf + i);  // Eq. (7) term
      std::memcpy(value + k, &pf_qf, sizeof(pf_qf));
    }
    const D4 bu = in ? Min4(u * V.bin_u, last) : zero;
    const D4 bv = in ? Min4(v * V.bin_v, last) : spill_row;  // invisible: index B*B
    const I4 flat = __builtin_convertvector(bv, I4) * V.B + __builtin_convertvector(bu, I4);
    // Accumulator slot: bin * kCopies + (point index mod kCopies).
    const I4 slot = flat * kCopies + ((I4{0, 1, 2, 3} + static_cast<int32_t>(i)) & (kCopies - 1));
    std::memcpy(bin + k, &slot, sizeof(slot));
    const M4 count = -in;
    vis += static_cast<int>(count[0] + count[1] + count[2] + count[3]);
  }
  return vis;
}

}  // namespace

struct LocalizationQuality::Impl {
  QualityOptions options;
  Camera camera;
  internal::PinholeFrustumCamera fcam;
  double alpha_cap = 0.0;
  double s0_max = 0.0;
  int num_levels = 0;
  std::vector<std::vector<double>> weights;  // per level

  // In map order.
  std::vector<point3D_t> ids;
  std::vector<double> qf_map;

  // Per point, in index order (structure of arrays): position and q_f.
  std::vector<double> px, py, pz, qf;
  // Source keyframe terms, one per point (single-source mode), in index
  // order: patch normal n, and Eq. (6) in distance units,
  // p_s = clamp(min((d - b0) r, (b3 - d) f), 0, 1) with b_i = S_l[i] ||X - c_k||,
  // r = 1 / (b1 - b0), f = 1 / (b3 - b2): on [b0, b1] the rise is <= 1 < the
  // fall term, on [b1, b2] both are >= 1, on [b2, b3] the fall is the
  // smaller, outside both are <= 0 -- exactly Eq. (6).
  std::vector<double> nx, ny, nz, b0, b3, rise, fall;
  // Multi-source mode (kLargestRecognition): the candidates of point i are
  // cands[cand_begin[i] .. cand_begin[i+1]).
  struct CandRec {
    double nx, ny, nz, b0, b3, rise, fall, pad;
  };
  std::vector<uint32_t> cand_begin;
  std::vector<CandRec> cands;
  internal::FrustumIndex index;

  PointArrays Arrays() const {
    return {px.data(), py.data(), pz.data(), qf.data(), nx.data(), ny.data(),
            nz.data(), b0.data(), b3.data(), rise.data(), fall.data()};
  }
  ViewConstants View(const Rigid3d& cam_from_world) const;
  // Single source keyframe per point: the two-pass block kernel.
  template <bool kCosPower>
  void AccumulateSingle(const ViewConstants& V, uint32_t begin, uint32_t end, double* acc,
                        size_t* visible) const;
  // Several candidates per point: the per-point loop.
  template <bool kCosPower>
  void AccumulateMulti(const ViewConstants& V, uint32_t begin, uint32_t end, double* acc,
                       size_t* visible) const;
  // Accumulator of one view: kCopies partial sums per bin, slot
  // bin * kCopies + copy, for the B*B bins and the spill bin.
  size_t AccSize() const {
    return (static_cast<size_t>(options.bins) * options.bins + 1) * kCopies;
  }
  // s_0(b) = (acc_0 + acc_1) + (acc_2 + acc_3) into scores (B*B).
  void Reduce(const double* acc, double* scores) const;
  // Accumulates points [begin, end) of one view.
  void Run(const ViewConstants& V, uint32_t begin, uint32_t end, double* acc,
           size_t* visible) const;
  // The index ranges a view has to test (all points without the index).
  void Ranges(const Rigid3d& cam_from_world,
              std::vector<std::pair<uint32_t, uint32_t>>* ranges) const;
  // Accumulator (AccSize(), zeroed by the caller) of one view.
  void Scores(const Rigid3d& cam_from_world, double* acc, size_t* visible) const;
  // The same for `count` <= kGroup views at once, cache-blocked.
  void ScoresGroup(const Rigid3d* cams_from_world, int count, double* const* acc,
                   size_t* visible) const;
  QualityResult Finish(const std::vector<double>& scores, size_t visible, bool with_bins) const;
};

ViewConstants LocalizationQuality::Impl::View(const Rigid3d& cam_from_world) const {
  const Eigen::Matrix3d R = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d t = cam_from_world.translation;
  const Eigen::Vector3d c = cam_from_world.CentreOfCamFromWorld();
  ViewConstants V;
  V.r00 = R(0, 0), V.r01 = R(0, 1), V.r02 = R(0, 2);
  V.r10 = R(1, 0), V.r11 = R(1, 1), V.r12 = R(1, 2);
  V.r20 = R(2, 0), V.r21 = R(2, 1), V.r22 = R(2, 2);
  V.t0 = t.x(), V.t1 = t.y(), V.t2 = t.z();
  V.cx = c.x(), V.cy = c.y(), V.cz = c.z();
  V.fx = fcam.fx, V.fy = fcam.fy, V.ppx = fcam.cx, V.ppy = fcam.cy;
  V.W = fcam.width, V.H = fcam.height;
  V.B = options.bins;
  V.bin_u = V.B / V.W, V.bin_v = V.B / V.H;
  return V;
}

template <bool kCosPower>
void LocalizationQuality::Impl::AccumulateSingle(const ViewConstants& V, uint32_t begin,
                                                 uint32_t end, double* acc,
                                                 size_t* visible) const {
  const PointArrays P = Arrays();
  const double exponent = options.recognition.AngleExponent();
  const int32_t spill = V.B * V.B * kCopies;  // first slot of the spill bin
  alignas(64) double value[kBlock];
  alignas(64) double angle[kBlock];
  alignas(64) int32_t slot[kBlock];
  size_t vis = 0;
  for (uint32_t b = begin; b < end; b += kBlock) {
    const int n = static_cast<int>(std::min<uint32_t>(kBlock, end - b));
    vis += ViewBlock(P, V, b, n, kCosPower, value, angle, slot);
    if (kCosPower) {
      for (int k = 0; k < n; ++k) {
        if (slot[k] >= spill) continue;
        const double pa = angle[k] > 0 ? std::pow(angle[k], exponent) : 0.0;
        acc[slot[k]] += std::max(0.0, pa * value[k]) * qf[b + k];  // Eq. (7)
      }
    } else {
      // Invisible points land in the spill bin (never read).
      for (int k = 0; k < n; ++k) acc[slot[k]] += value[k];  // Eq. (7)
    }
  }
  *visible += vis;
}

template <bool kCosPower>
void LocalizationQuality::Impl::AccumulateMulti(const ViewConstants& V, uint32_t begin,
                                                uint32_t end, double* acc,
                                                size_t* visible) const {
  const int B = V.B;
  const double exponent = options.recognition.AngleExponent();
  const CandRec* C = cands.data();
  size_t vis = 0;
  for (uint32_t i = begin; i < end; ++i) {
    const double X = px[i], Y = py[i], Z = pz[i];
    const double z = V.r20 * X + V.r21 * Y + V.r22 * Z + V.t2;
    if (!(z > 0)) continue;
    const double iz = 1.0 / z;
    const double x = V.r00 * X + V.r01 * Y + V.r02 * Z + V.t0;
    const double y = V.r10 * X + V.r11 * Y + V.r12 * Z + V.t1;
    const double u = V.fx * (x * iz) + V.ppx;
    const double v = V.fy * (y * iz) + V.ppy;
    if (!(u >= 0 && u < V.W && v >= 0 && v < V.H)) continue;
    ++vis;
    const int bi = std::min(static_cast<int>(u * V.bin_u), B - 1);
    const int bj = std::min(static_cast<int>(v * V.bin_v), B - 1);
    // Query ray and distance (Eq. 5, 6).
    const double dx = V.cx - X, dy = V.cy - Y, dz = V.cz - Z;
    const double d2 = dx * dx + dy * dy + dz * dz;
    const double inv_dist = 1.0 / std::sqrt(d2);
    const double dist = d2 * inv_dist;
    double pf = 0.0;
    for (uint32_t k = cand_begin[i]; k < cand_begin[i + 1]; ++k) {
      const CandRec& q = C[k];
      const double cos_alpha = (q.nx * dx + q.ny * dy + q.nz * dz) * inv_dist;
      double pa = std::max(cos_alpha, 0.0);  // p_alpha = 0 for alpha >= pi/2
      if (kCosPower) pa = pa > 0 ? std::pow(pa, exponent) : 0.0;
      const double ps =
          std::min(std::max(std::min((dist - q.b0) * q.rise, (q.b3 - dist) * q.fall), 0.0), 1.0);
      pf = std::max(pf, pa * ps);
    }
    acc[(bj * B + bi) * kCopies + (i & (kCopies - 1))] += pf * qf[i];  // Eq. (7)
  }
  *visible += vis;
}

void LocalizationQuality::Impl::Reduce(const double* acc, double* scores) const {
  static_assert(kCopies == 4, "Reduce sums four partial sums");
  const int bins = options.bins * options.bins;
  for (int b = 0; b < bins; ++b) {
    const double* a = acc + b * kCopies;
    scores[b] = (a[0] + a[1]) + (a[2] + a[3]);
  }
}

void LocalizationQuality::Impl::Run(const ViewConstants& V, uint32_t begin, uint32_t end,
                                    double* acc, size_t* visible) const {
  const bool multi = options.source_keyframe == SourceKeyframeRule::kLargestRecognition;
  const bool pow = options.recognition.angle_model == RecognitionModel::AngleModel::kCosPower;
  if (multi) {
    pow ? AccumulateMulti<true>(V, begin, end, acc, visible)
        : AccumulateMulti<false>(V, begin, end, acc, visible);
  } else {
    pow ? AccumulateSingle<true>(V, begin, end, acc, visible)
        : AccumulateSingle<false>(V, begin, end, acc, visible);
  }
}

void LocalizationQuality::Impl::Ranges(const Rigid3d& cam_from_world,
                                       std::vector<std::pair<uint32_t, uint32_t>>* ranges) const {
  ranges->clear();
  if (!options.use_spatial_index) {
    ranges->emplace_back(0, static_cast<uint32_t>(ids.size()));
  } else {
    index.Query(cam_from_world, fcam, ranges);
  }
}

void LocalizationQuality::Impl::Scores(const Rigid3d& cam_from_world, double* acc,
                                       size_t* visible) const {
  const ViewConstants V = View(cam_from_world);
  std::vector<std::pair<uint32_t, uint32_t>> ranges;
  Ranges(cam_from_world, &ranges);
  for (const auto& [b, e] : ranges) Run(V, b, e, acc, visible);
}

void LocalizationQuality::Impl::ScoresGroup(const Rigid3d* cams_from_world, int count,
                                            double* const* acc, size_t* visible) const {
  // Cache blocking: walk the point arrays tile by tile and run every pose of
  // the group on its part of the tile while the tile is in cache. Each pose
  // still sees its ranges in ascending point order, so its scores are the
  // same additions in the same order as Scores' (bit for bit).
  THROW_CHECK_LE(count, kGroup);
  ViewConstants V[kGroup];
  std::vector<std::pair<uint32_t, uint32_t>> ranges[kGroup];
  size_t cursor[kGroup] = {};
  uint32_t first = UINT32_MAX, last = 0;
  for (int g = 0; g < count; ++g) {
    V[g] = View(cams_from_world[g]);
    Ranges(cams_from_world[g], &ranges[g]);
    if (!ranges[g].empty()) {
      first = std::min(first, ranges[g].front().first);
      last = std::max(last, ranges[g].back().second);
    }
  }
  for (uint32_t t0 = first; t0 < last; t0 += kTile) {
    const uint32_t t1 = std::min(last, t0 + kTile);
    for (int g = 0; g < count; ++g) {
      auto& r = ranges[g];
      while (cursor[g] < r.size() && r[cursor[g]].first < t1) {
        const uint32_t b = std::max(r[cursor[g]].first, t0);
        const uint32_t e = std::min(r[cursor[g]].second, t1);
        Run(V[g], b, e, acc[g], &visible[g]);
        if (r[cursor[g]].second > t1) break;
        ++cursor[g];
      }
    }
  }
}

QualityResult LocalizationQuality::Impl::Finish(const std::vector<double>& scores,
                                                size_t visible, bool with_bins) const {
  const int B = options.bins;
  QualityResult r;
  r.visible_points = visible;
  // Eq. (8).
  std::vector<double> q_b(scores.size(), 0.0);
  if (s0_max > 0) {
    for (size_t b = 0; b < scores.size(); ++b) q_b[b] = std::min(scores[b] / s0_max, 1.0);
  }
  std::vector<double> cells(q_b.size());
  double sum = 0.0;
  for (int l = 0; l < num_levels; ++l) {
    PyramidCells(q_b.data(), B, l, options.excluded_rings[l], cells.data());
    const double q_l = MeanRelativeScoreWithTable(cells.data(), B >> l, weights[l]);  // Eq. (9)
    r.levels.push_back(q_l);
    sum += q_l;
  }
  r.quality = sum / num_levels;
  if (with_bins) {
    r.q_b = std::move(q_b);
    r.bin_scores = scores;
  }
  return r;
}

LocalizationQuality::LocalizationQuality(const Map& map, const QualityOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  Impl& im = *impl_;
  im.options = options;
  if (map.points().empty()) throw InputError("map", "", "points", "the map has no points");
  if (map.keyframes().empty()) {
    throw InputError("map", "", "keyframes", "the map has no keyframes");
  }
  im.camera = internal::SelectQueryCamera(map, options.camera_id, "quality options");
  im.fcam = internal::PinholeFrustumCamera::From(im.camera);
  im.num_levels = Log2(options.bins) + 1;
  for (int l = 0; l < im.num_levels; ++l) im.weights.push_back(RelativeWeights(options.bins >> l));

  // Per point: alpha_max, |K_f|, candidates.
  const size_t n = map.points().size();
  std::vector<double> alpha_max(n);
  std::vector<int> num_kf(n);
  std::vector<Eigen::Vector3d> positions(n);
  struct Candidate {
    keyframe_t kf;
    int level;
  };
  std::vector<std::vector<Candidate>> candidates(n);
  size_t i = 0;
  for (const auto& [id, p] : map.points()) {
    im.ids.push_back(id);
    positions[i] = p.xyz;
    alpha_max[i] = MaxTriangulationAngle(map, p);
    num_kf[i] = NumObservingKeyframes(p);
    // Distinct keyframes, each with the level of its smallest feature index.
    std::vector<std::pair<keyframe_t, feature_t>> obs;
    for (const TrackElement& e : p.track) obs.emplace_back(e.keyframe_id, e.feature_idx);
    std::sort(obs.begin(), obs.end());
    for (size_t k = 0; k < obs.size(); ++k) {
      if (k > 0 && obs[k].first == obs[k - 1].first) continue;
      const Keyframe& kf = map.keyframe(obs[k].first);
      candidates[i].push_back({obs[k].first, kf.features.at(obs[k].second).level});
    }
    if (options.source_keyframe == SourceKeyframeRule::kSmallestId && candidates[i].size() > 1) {
      candidates[i].erase(candidates[i].begin() + 1, candidates[i].end());
    }
    ++i;
  }
  im.alpha_cap = options.alpha_cap ? *options.alpha_cap : UpperQuartile(alpha_max);
  im.qf_map.resize(n);
  for (size_t k = 0; k < n; ++k) {
    im.qf_map[k] = PointQuality(alpha_max[k], num_kf[k], im.alpha_cap, options.n_g);
  }

  // Spatial index and structure-of-arrays layout.
  if (options.use_spatial_index) {
    im.index.Build(positions, options.leaf_size);
  } else {
    im.index = internal::FrustumIndex();
  }
  std::vector<uint32_t> order(n);
  if (options.use_spatial_index) {
    order = im.index.order();
  } else {
    for (size_t k = 0; k < n; ++k) order[k] = static_cast<uint32_t>(k);
  }
  const bool multi = options.source_keyframe == SourceKeyframeRule::kLargestRecognition;
  // Padded with zeros for the 4-lane loads of ViewBlock.
  for (auto* a : {&im.px, &im.py, &im.pz, &im.qf}) a->assign(n + kPad, 0.0);
  if (!multi) {
    for (auto* a : {&im.nx, &im.ny, &im.nz, &im.b0, &im.b3, &im.rise, &im.fall}) {
      a->assign(n + kPad, 0.0);
    }
  }
  im.cand_begin.assign(1, 0);
  auto make_candidate = [&](const Eigen::Vector3d& X, const Candidate* c) {
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    std::array<double, 4> S = {0, 0, 0, 0};
    double dk = 0.0;
    if (c) {
      const Keyframe& kf = map.keyframe(c->kf);
      const Eigen::Vector3d ck = kf.Centre();
      dk = (X - ck).norm();
      if (options.normal == NormalRule::kToSourceCentre) {
        if (dk > 0) normal = (ck - X) / dk;
      } else {
        normal = -(kf.cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ());
      }
      S = options.recognition.Breakpoints(c->level);
    }
    // No candidate (empty track) or dk = 0: all terms 0, p_s = 0.
    Impl::CandRec q;
    q.nx = normal.x();
    q.ny = normal.y();
    q.nz = normal.z();
    q.b0 = S[0] * dk;
    q.b3 = S[3] * dk;
    q.rise = dk > 0 ? 1.0 / ((S[1] - S[0]) * dk) : 0.0;
    q.fall = dk > 0 ? 1.0 / ((S[3] - S[2]) * dk) : 0.0;
    q.pad = 0.0;
    return q;
  };
  for (size_t k = 0; k < n; ++k) {
    const uint32_t src = order[k];
    const Eigen::Vector3d& X = positions[src];
    im.px[k] = X.x();
    im.py[k] = X.y();
    im.pz[k] = X.z();
    im.qf[k] = im.qf_map[src];
    if (multi) {
      for (const Candidate& c : candidates[src]) im.cands.push_back(make_candidate(X, &c));
      im.cand_begin.push_back(static_cast<uint32_t>(im.cands.size()));
    } else {
      const Impl::CandRec q =
          make_candidate(X, candidates[src].empty() ? nullptr : &candidates[src][0]);
      im.nx[k] = q.nx;
      im.ny[k] = q.ny;
      im.nz[k] = q.nz;
      im.b0[k] = q.b0;
      im.b3[k] = q.b3;
      im.rise[k] = q.rise;
      im.fall[k] = q.fall;
    }
  }
  if (options.s0_max) {
    im.s0_max = *options.s0_max;
  } else {
    SetReference(map.keyframes().rbegin()->second.cam_from_world);
  }
  LOG(INFO) << "localization quality: " << n << " points, alpha_cap " << im.alpha_cap
            << " rad, s0_max " << im.s0_max;
}

LocalizationQuality::LocalizationQuality(const Map& map)
    : LocalizationQuality(map, QualityOptions()) {}

LocalizationQuality::~LocalizationQuality() = default;
LocalizationQuality::LocalizationQuality(LocalizationQuality&&) noexcept = default;
LocalizationQuality& LocalizationQuality::operator=(LocalizationQuality&&) noexcept = default;

double LocalizationQuality::SetReference(const Rigid3d& cam_from_world) {
  const std::vector<double> scores = BinScores(cam_from_world);
  impl_->s0_max = *std::max_element(scores.begin(), scores.end());
  return impl_->s0_max;
}

void LocalizationQuality::SetS0Max(double s0_max) {
  if (!(std::isfinite(s0_max) && s0_max >= 0)) {
    throw InputError("s0_max", "", "s0_max", "must be a finite number >= 0");
  }
  impl_->s0_max = s0_max;
}

double LocalizationQuality::s0_max() const { return impl_->s0_max; }
double LocalizationQuality::alpha_cap() const { return impl_->alpha_cap; }
const Camera& LocalizationQuality::camera() const { return impl_->camera; }
const QualityOptions& LocalizationQuality::options() const { return impl_->options; }
size_t LocalizationQuality::num_points() const { return impl_->ids.size(); }
double LocalizationQuality::PointQualityOf(size_t i) const { return impl_->qf_map.at(i); }
point3D_t LocalizationQuality::PointIdOf(size_t i) const { return impl_->ids.at(i); }

std::vector<double> LocalizationQuality::BinScores(const Rigid3d& cam_from_world,
                                                   size_t* visible_points) const {
  const int B = impl_->options.bins;
  std::vector<double> acc(impl_->AccSize(), 0.0);
  size_t visible = 0;
  impl_->Scores(cam_from_world, acc.data(), &visible);
  std::vector<double> scores(static_cast<size_t>(B) * B);
  impl_->Reduce(acc.data(), scores.data());
  if (visible_points) *visible_points = visible;
  return scores;
}

QualityResult LocalizationQuality::Evaluate(const Rigid3d& cam_from_world,
                                            bool with_bins) const {
  size_t visible = 0;
  const std::vector<double> scores = BinScores(cam_from_world, &visible);
  return impl_->Finish(scores, visible, with_bins);
}

std::vector<QualityResult> LocalizationQuality::EvaluateMany(
    const std::vector<Rigid3d>& cams_from_world, int num_threads, bool with_bins) const {
  std::vector<QualityResult> results(cams_from_world.size());
  const size_t n = cams_from_world.size();
  const size_t bins = static_cast<size_t>(impl_->options.bins) * impl_->options.bins;
  tbb::task_arena arena(num_threads > 0 ? num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, (n + kGroup - 1) / kGroup, 1),
        [&](const tbb::blocked_range<size_t>& r) {
          const size_t acc_size = impl_->AccSize();
          std::vector<double> buffer(kGroup * acc_size);
          std::vector<double> scores(bins);
          for (size_t group = r.begin(); group < r.end(); ++group) {
            const size_t k0 = group * kGroup;
            const int count = static_cast<int>(std::min<size_t>(kGroup, n - k0));
            std::fill(buffer.begin(), buffer.end(), 0.0);
            double* acc[kGroup];
            size_t visible[kGroup] = {};
            for (int g = 0; g < count; ++g) acc[g] = buffer.data() + g * acc_size;
            impl_->ScoresGroup(cams_from_world.data() + k0, count, acc, visible);
            for (int g = 0; g < count; ++g) {
              impl_->Reduce(acc[g], scores.data());
              results[k0 + g] = impl_->Finish(scores, visible[g], with_bins);
            }
          }
        });
  });
  return results;
}

}  // namespace amloc
