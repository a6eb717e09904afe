#include "amloc/sim/render.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "amloc/core/atomic_file.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/rng.h"
#include "amloc/sim/texture.h"

namespace amloc::sim {

Camera ArDroneFrontCamera() { return Camera::Pinhole(0, 640, 360, 560.0, 560.0, 320.0, 180.0); }

void RenderOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& msg) {
    throw InputError("render options", "", field, msg);
  };
  if (!(near > 0)) bad("near", "must be > 0");
  if (!(background >= 0 && background <= 255)) bad("background", "must be in [0, 255]");
  if (!(shading >= 0 && shading <= 1)) bad("shading", "must be in [0, 1]");
  if (!(noise_stddev >= 0)) bad("noise_stddev", "must be >= 0");
  if (motion_blur_samples < 1) bad("motion_blur_samples", "must be >= 1");
  if (num_threads < 1) bad("num_threads", "must be >= 1");
}

namespace {

// log2(x) for x >= 1 to about 5e-3: the float exponent plus a quadratic in
// the mantissa m in [1, 2): log2(m) ~ (m - 1) (1.3466 - 0.3466 (m - 1)).
inline float FastLog2(float x) {
  int e;
  std::memcpy(&e, &x, sizeof(e));
  const int exponent = ((e >> 23) & 0xff) - 127;
  e = (e & 0x007fffff) | 0x3f800000;
  float m;
  std::memcpy(&m, &e, sizeof(m));
  const float u = m - 1.0f;
  return static_cast<float>(exponent) + u * (1.3466f - 0.3466f * u);
}

struct MipLevel {
  int width = 0, height = 0;
  float scale_a = 1, scale_b = 1;  // texels per metre: width / size_u, height / size_v
  // Row-major, row = b index. While baking: width x height texels (stride
  // 0). Baked (Pad()): a one-texel border repeating the edge texels, so
  // (height + 2) rows of stride = width + 2 and texel (i, j) at
  // (j + 1) * stride + i + 1; a bilinear fetch at i, j in [-1, width - 1] x
  // [-1, height - 1] then needs no clamping.
  std::vector<uint8_t> texels;
  int stride = 0;

  uint8_t At(int i, int j) const {
    return texels[static_cast<size_t>(j + 1) * stride + static_cast<size_t>(i + 1)];
  }
  void Pad() {
    std::vector<uint8_t> padded(static_cast<size_t>(width + 2) * (height + 2));
    stride = width + 2;
    for (int j = -1; j <= height; ++j) {
      const int src_j = std::clamp(j, 0, height - 1);
      for (int i = -1; i <= width; ++i)
        padded[static_cast<size_t>(j + 1) * stride + static_cast<size_t>(i + 1)] =
            texels[static_cast<size_t>(src_j) * width + std::clamp(i, 0, width - 1)];
    }
    texels = std::move(padded);
  }
};

// A baked texture: level 0 spans the surface with width x height texels.
struct BakedTexture {
  std::vector<MipLevel> levels;
  double size_u = 1, size_v = 1;
  double texel = 1;  // max(size_u / width0, size_v / height0)

  // Bilinear sample of one level at texture coordinates (a, b) in metres,
  // 0..255 (texel centres at (i + 0.5) * size / width; edges clamp).
  float Bilinear(int level, float a, float b) const {
    const MipLevel& m = levels[static_cast<size_t>(level)];
    const float x = a * m.scale_a - 0.5f;
    const float y = b * m.scale_b - 0.5f;
    const float fx = std::floor(x), fy = std::floor(y);
    const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
    const float tx = x - fx, ty = y - fy;
    const int xa = std::clamp(x0, 0, m.width - 1), xb = std::clamp(x0 + 1, 0, m.width - 1);
    const int ya = std::clamp(y0, 0, m.height - 1), yb = std::clamp(y0 + 1, 0, m.height - 1);
    const uint8_t* ra = m.texels.data() + static_cast<size_t>(ya + 1) * m.stride + 1;
    const uint8_t* rb = m.texels.data() + static_cast<size_t>(yb + 1) * m.stride + 1;
    const float top = ra[xa] + tx * (ra[xb] - ra[xa]);
    const float bot = rb[xa] + tx * (rb[xb] - rb[xa]);
    return top + ty * (bot - top);
  }
  // Mip-mapped sample, 0..255, at the level of `footprint` (m per pixel):
  // lod = log2(footprint / texel); between levels l and l + 1 the blend
  // weight is clamp(2 (frac(lod) - 0.25), 0, 1) ("brilinear" filtering, as
  // GPUs do): continuous in lod like trilinear, but one bilinear fetch
  // instead of two for half of all lods.
  float Sample(double a, double b, double footprint) const {
    const int last = static_cast<int>(levels.size()) - 1;
    if (last == 0) return levels[0].At(0, 0);
    const float fa = static_cast<float>(a), fb = static_cast<float>(b);
    if (footprint <= texel) return Bilinear(0, fa, fb);
    const float lod =
        std::min(FastLog2(static_cast<float>(footprint / texel)), static_cast<float>(last));
    const int l0 = static_cast<int>(lod);
    if (l0 >= last) return Bilinear(last, fa, fb);
    const float f = 2.0f * (lod - static_cast<float>(l0)) - 0.5f;
    if (f <= 0.0f) return Bilinear(l0, fa, fb);
    if (f >= 1.0f) return Bilinear(l0 + 1, fa, fb);
    const float v0 = Bilinear(l0, fa, fb);
    return v0 + f * (Bilinear(l0 + 1, fa, fb) - v0);
  }
  size_t Bytes() const {
    size_t n = 0;
    for (const auto& l : levels) n += l.texels.size();
    return n;
  }
};

uint8_t ToByte(double grey) {
  return static_cast<uint8_t>(std::lround(std::clamp(grey, 0.0, 1.0) * 255.0));
}

BakedTexture Bake(const World& world, int surface_index) {
  const Surface& s = world.surfaces[static_cast<size_t>(surface_index)];
  const TextureSpec& spec = world.textures[static_cast<size_t>(s.texture)].spec;
  BakedTexture bt;
  bt.size_u = s.size_u;
  bt.size_v = s.size_v;
  const bool flat = spec.type == TextureType::kUniform;
  // The per-pixel fetch addresses texels from float coordinates (and relies
  // on their sub-texel precision to stay inside the padded level): at most
  // 2^22 texels per side.
  THROW_CHECK_MSG(std::max(s.size_u, s.size_v) / world.texel_size < 4194304.0,
                  "surface '" + s.name + "' needs more than 2^22 texels per side");
  const int w = flat ? 1 : std::max(1, static_cast<int>(std::ceil(s.size_u / world.texel_size)));
  const int h = flat ? 1 : std::max(1, static_cast<int>(std::ceil(s.size_v / world.texel_size)));
  const double tu = s.size_u / w, tv = s.size_v / h;
  bt.texel = std::max(tu, tv);
  MipLevel l0;
  l0.width = w;
  l0.height = h;
  l0.texels.assign(static_cast<size_t>(w) * h, ToByte(spec.base));
  switch (spec.type) {
    case TextureType::kUniform:
      break;
    case TextureType::kBlobs:
    case TextureType::kMarks: {
      std::vector<float> grey(l0.texels.size(), static_cast<float>(spec.base));
      for (const Blob& blob : GenerateBlobs(spec, s, surface_index)) {
        const double reach = blob.square ? blob.radius * std::sqrt(2.0) : blob.radius;
        const int i0 = std::max(0, static_cast<int>(std::floor((blob.a - reach) / tu)));
        const int i1 = std::min(w - 1, static_cast<int>(std::floor((blob.a + reach) / tu)));
        const int j0 = std::max(0, static_cast<int>(std::floor((blob.b - reach) / tv)));
        const int j1 = std::min(h - 1, static_cast<int>(std::floor((blob.b + reach) / tv)));
        for (int j = j0; j <= j1; ++j) {
          for (int i = i0; i <= i1; ++i) {
            const double cover = BlobCoverage(blob, i * tu, j * tv, tu, tv);
            if (cover <= 0) continue;
            float& g = grey[static_cast<size_t>(j) * w + i];
            g = static_cast<float>(g + cover * (blob.intensity - g));
          }
        }
      }
      for (size_t k = 0; k < grey.size(); ++k) l0.texels[k] = ToByte(grey[k]);
      break;
    }
    case TextureType::kChecker:
      for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i)
          l0.texels[static_cast<size_t>(j) * w + i] =
              ToByte(spec.base + spec.contrast * FilteredChecker((i + 0.5) * tu, (j + 0.5) * tv,
                                                                 spec.cell, bt.texel));
      break;
    case TextureType::kNoise: {
      const uint64_t seed = HashSeed(spec.seed, static_cast<uint64_t>(surface_index));
      for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i)
          l0.texels[static_cast<size_t>(j) * w + i] =
              ToByte(spec.base + spec.contrast * FractalNoise(seed, (i + 0.5) * tu, (j + 0.5) * tv,
                                                              spec.cell, 2.0 * bt.texel));
      break;
    }
    case TextureType::kImage: {
      const GrayImage img = ReadGrayImage(spec.image_path);
      cv::Mat src(img.height, img.width, CV_8UC1, const_cast<uint8_t*>(img.data.data()));
      cv::Mat dst;
      if (spec.tile <= 0) {
        cv::resize(src, dst, cv::Size(w, h), 0, 0, cv::INTER_AREA);
      } else {
        // Tile: texel (i, j) samples the image at (a mod tile, b mod tile).
        cv::Mat mapx(h, w, CV_32FC1), mapy(h, w, CV_32FC1);
        for (int j = 0; j < h; ++j)
          for (int i = 0; i < w; ++i) {
            const double a = std::fmod((i + 0.5) * tu, spec.tile) / spec.tile;
            const double b = std::fmod((j + 0.5) * tv, spec.tile) / spec.tile;
            mapx.at<float>(j, i) = static_cast<float>(a * img.width - 0.5);
            mapy.at<float>(j, i) = static_cast<float>(b * img.height - 0.5);
          }
        cv::Mat blurred = src;
        const double shrink = static_cast<double>(img.width) / std::max(1.0, spec.tile / tu);
        if (shrink > 1.5) {
          const int k = 2 * static_cast<int>(shrink / 2) + 1;
          cv::blur(src, blurred, cv::Size(k, k), cv::Point(-1, -1), cv::BORDER_WRAP);
        }
        cv::remap(blurred, dst, mapx, mapy, cv::INTER_LINEAR, cv::BORDER_WRAP);
      }
      // Image row 0 is the top: b runs upward on walls (v up), so flip rows.
      for (int j = 0; j < h; ++j)
        std::copy(dst.ptr<uint8_t>(h - 1 - j), dst.ptr<uint8_t>(h - 1 - j) + w,
                  l0.texels.begin() + static_cast<size_t>(j) * w);
      break;
    }
  }
  bt.levels.push_back(std::move(l0));
  // Mip chain: 2x2 box filter (edge texels repeat for odd sizes).
  while (bt.levels.back().width > 1 || bt.levels.back().height > 1) {
    const MipLevel& p = bt.levels.back();
    MipLevel m;
    m.width = std::max(1, (p.width + 1) / 2);
    m.height = std::max(1, (p.height + 1) / 2);
    m.texels.resize(static_cast<size_t>(m.width) * m.height);
    for (int j = 0; j < m.height; ++j) {
      const int ja = std::min(2 * j, p.height - 1), jb = std::min(2 * j + 1, p.height - 1);
      for (int i = 0; i < m.width; ++i) {
        const int ia = std::min(2 * i, p.width - 1), ib = std::min(2 * i + 1, p.width - 1);
        const int sum = p.texels[static_cast<size_t>(ja) * p.width + ia] +
                        p.texels[static_cast<size_t>(ja) * p.width + ib] +
                        p.texels[static_cast<size_t>(jb) * p.width + ia] +
                        p.texels[static_cast<size_t>(jb) * p.width + ib];
        m.texels[static_cast<size_t>(j) * m.width + i] = static_cast<uint8_t>((sum + 2) / 4);
      }
    }
    bt.levels.push_back(std::move(m));
  }
  for (MipLevel& m : bt.levels) {
    m.Pad();
    m.scale_a = static_cast<float>(m.width / s.size_u);
    m.scale_b = static_cast<float>(m.height / s.size_v);
  }
  return bt;
}

// Per-frame data of one surface.
struct FrameSurface {
  int index = 0;
  int x0 = 0, x1 = -1, y0 = 0, y1 = -1;  // pixel bounding box (inclusive)
  double num = 0;                        // n . (o - c)
  double ca = 0, cb = 0;                 // u . (c - o), v . (c - o)
  Eigen::Vector3d n, u, v;
};

// Flat shading factor of a surface with normal n (see render.h).
float ShadeFactor(const Eigen::Vector3d& n, double shading) {
  static const Eigen::Vector3d l = Eigen::Vector3d(0.4, 0.3, 0.866).normalized();
  return static_cast<float>(1.0 - shading + shading * std::abs(n.dot(l)));
}

// Flat views of a baked texture for the per-pixel loop: no vector
// indirections, one entry per mip level.
struct LevelView {
  const uint8_t* texels = nullptr;  // texel (0, 0) of a padded MipLevel
  ptrdiff_t stride = 0;
  float scale_a = 1, scale_b = 1;
};
struct TextureView {
  const LevelView* levels = nullptr;
  int last = 0;      // number of levels - 1
  double texel = 1;  // BakedTexture::texel
};

// floor(x) as an int for |x| < 2^23 (texel coordinates): truncation, minus
// one for negative non-integers. Equal to std::floor, without the SSE2
// library expansion's range handling.
inline int FloorToInt(float x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<float>(i) ? 1 : 0);
}

// BakedTexture::Bilinear on a LevelView for a in [0, size_u], b in
// [0, size_v] (every hit): the same float operations in the same order, so
// the same result bit for bit. There x = a * scale_a - 0.5 lies in
// [-0.5, width - 0.5] (up to rounding far below half a texel), so x0 in
// [-1, width - 1] and x0 + 1 in [0, width] address the padded level where
// the clamped fetch would repeat an edge texel.
inline float BilinearView(const LevelView& m, float a, float b) {
  const float x = a * m.scale_a - 0.5f;
  const float y = b * m.scale_b - 0.5f;
  const int x0 = FloorToInt(x), y0 = FloorToInt(y);
  const float tx = x - static_cast<float>(x0), ty = y - static_cast<float>(y0);
  const uint8_t* ra = m.texels + y0 * m.stride + x0;
  const uint8_t* rb = ra + m.stride;
  const float top = ra[0] + tx * (ra[1] - ra[0]);
  const float bot = rb[0] + tx * (rb[1] - rb[0]);
  return top + ty * (bot - top);
}

// The nearest hit of every pixel of a row (surface -1: none).
struct RowHits {
  const double* t;
  const double* a;
  const double* b;
  const double* nd;
  const int64_t* surface;
};

// The row kernels: 4-lane versions compiled for AVX (256-bit double
// vectors; no FMA, so the bits are those of the scalar versions) and scalar
// versions for CPUs without AVX (the x86-64 baseline lowers the 4-lane types
// to SSE2 so poorly that they would be slower than the scalar loops) and for
// other architectures. Render() picks once per call (CpuHasAvx()).
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define AMLOC_RENDER_AVX __attribute__((target("avx")))
bool CpuHasAvx() {
  static const bool avx = __builtin_cpu_supports("avx");
  return avx;
}
#else
#define AMLOC_RENDER_AVX
bool CpuHasAvx() { return false; }
#endif

// One surface on one row: t(x) = num / nd(x) with n . d, u . d, v . d affine
// in the pixel column x (render.h).
struct RowSurface {
  double num, ca, cb;  // FrameSurface
  double nd0, ndx, ud0, udx, vd0, vdx;
  double size_u, size_v;
  int64_t index;
  int x0, x1;  // pixel range (inclusive)
};

// 32-byte vector types are passed only between inlined helpers; GCC still
// warns about their ABI (to the end of the file, hence no pop).
#pragma GCC diagnostic ignored "-Wpsabi"

typedef double D4 __attribute__((vector_size(32)));
typedef int64_t I4 __attribute__((vector_size(32)));  // lane masks (0 or -1), indices
#define AMLOC_LANE_INLINE inline __attribute__((always_inline))
AMLOC_LANE_INLINE D4 LoadD4(const double* p) {
  D4 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
AMLOC_LANE_INLINE I4 LoadI4(const int64_t* p) {
  I4 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
AMLOC_LANE_INLINE void StoreD4(double* p, D4 v) { std::memcpy(p, &v, sizeof(v)); }
AMLOC_LANE_INLINE void StoreI4(int64_t* p, I4 v) { std::memcpy(p, &v, sizeof(v)); }
// mask ? a : b per lane, as bit operations (GCC lowers the vector ?: lane
// by lane on the SSE2 baseline, so the bit form is the safe one).
AMLOC_LANE_INLINE D4 Select(I4 mask, D4 a, D4 b) {
  return reinterpret_cast<D4>((reinterpret_cast<I4>(a) & mask) | (reinterpret_cast<I4>(b) & ~mask));
}
AMLOC_LANE_INLINE I4 Select(I4 mask, I4 a, I4 b) { return (a & mask) | (b & ~mask); }

// Keeps, per pixel x in [x0, x1], the hit of `s` if it is nearer than the
// best so far and inside the rectangle: t > near, t < best_t, a in
// [0, size_u], b in [0, size_v] (a NaN passes like in the scalar tests
// `a < 0 || a > size_u`). Four pixels per step (one AVX register); lanes
// past x1 are masked, so the arrays need 3 elements of slack past the last
// pixel.
AMLOC_RENDER_AVX void IntersectRow(const RowSurface& s, double near, double* __restrict best_t,
                                   double* __restrict best_a, double* __restrict best_b,
                                   double* __restrict best_nd, int64_t* __restrict best_s) {
  const D4 zero = {0, 0, 0, 0};
  const D4 step = zero + 4.0;
  const D4 last = zero + static_cast<double>(s.x1);
  const I4 index = {s.index, s.index, s.index, s.index};
  D4 xv = {static_cast<double>(s.x0), s.x0 + 1.0, s.x0 + 2.0, s.x0 + 3.0};
  for (int x = s.x0; x <= s.x1; x += 4, xv += step) {
    const D4 nd = s.nd0 + xv * s.ndx;
    const D4 t = s.num / nd;
    const D4 bt = LoadD4(best_t + x);
    const D4 a = s.ca + t * (s.ud0 + xv * s.udx);
    const D4 b = s.cb + t * (s.vd0 + xv * s.vdx);
    const I4 hit = (xv <= last) & (t > near) & (t < bt) & ~(a < 0.0) & ~(a > s.size_u) &
                   ~(b < 0.0) & ~(b > s.size_v);
    StoreD4(best_t + x, Select(hit, t, bt));
    StoreD4(best_a + x, Select(hit, a, LoadD4(best_a + x)));
    StoreD4(best_b + x, Select(hit, b, LoadD4(best_b + x)));
    StoreD4(best_nd + x, Select(hit, nd, LoadD4(best_nd + x)));
    StoreI4(best_s + x, Select(hit, index, LoadI4(best_s + x)));
  }
}

typedef float F4 __attribute__((vector_size(16)));
typedef int32_t J4 __attribute__((vector_size(16)));  // float lane masks, level indices

// Per-pixel mip selection of one row, four pixels at a time, the operations
// of BakedTexture::Sample on doubles/floats in the same order: the footprint
//   w = t |d|^2 / (f |n.d|)  if |d|^2 <= 16 (n.d)^2, else 4 t |d| / f,
// with |d|^2 = d2_x[x] + yn^2 (d2_x[x] = 1 + xn(x)^2); then level[x] = the
// (first) level to fetch and weight[x] = the blend weight of level[x] + 1,
// or 0 when one bilinear fetch is the whole sample (level 0 when w <= texel
// or the texture is a single texel, the last level when lod >= last, l0 or
// l0 + 1 when the brilinear weight clamps). Pixels without a hit get
// unused values. All arrays have 3 elements of slack past W.
AMLOC_RENDER_AVX void SelectLevels(const RowHits& h, int W, const double* d2_x, double yn2,
                                   double f_mean, const double* texel_of, const float* last_of,
                                   int32_t* __restrict level, float* __restrict weight) {
  const I4 abs_mask = {INT64_MAX, INT64_MAX, INT64_MAX, INT64_MAX};
  for (int x = 0; x < W; x += 4) {
    const I4 si = LoadI4(h.surface + x);
    const int64_t s0 = si[0] < 0 ? 0 : si[0], s1 = si[1] < 0 ? 0 : si[1];
    const int64_t s2 = si[2] < 0 ? 0 : si[2], s3 = si[3] < 0 ? 0 : si[3];
    const D4 texel = {texel_of[s0], texel_of[s1], texel_of[s2], texel_of[s3]};
    const F4 last = {last_of[s0], last_of[s1], last_of[s2], last_of[s3]};
    const D4 t = LoadD4(h.t + x);
    const D4 d2 = LoadD4(d2_x + x) + yn2;
    const D4 nd = reinterpret_cast<D4>(reinterpret_cast<I4>(LoadD4(h.nd + x)) & abs_mask);
    const I4 oblique = ~(d2 <= 16.0 * nd * nd);
    D4 w = t * d2 / (f_mean * nd);
    if (oblique[0] | oblique[1] | oblique[2] | oblique[3]) {
      for (int k = 0; k < 4; ++k)
        if (oblique[k]) w[k] = 4.0 * t[k] * std::sqrt(d2[k]) / f_mean;
    }
    // FastLog2(float(w / texel)), then lod = min(log, last).
    const F4 q = __builtin_convertvector(w / texel, F4);
    const J4 e = reinterpret_cast<J4>(q);
    const J4 exponent = ((e >> 23) & 0xff) - 127;
    const F4 m = reinterpret_cast<F4>((e & 0x007fffff) | 0x3f800000);
    const F4 u = m - 1.0f;
    const F4 log = __builtin_convertvector(exponent, F4) + u * (1.3466f - 0.3466f * u);
    const J4 clamp = last < log;
    const F4 lod = reinterpret_cast<F4>((reinterpret_cast<J4>(last) & clamp) |
                                        (reinterpret_cast<J4>(log) & ~clamp));
    const J4 l0 = __builtin_convertvector(lod, J4);
    const J4 last_i = __builtin_convertvector(last, J4);
    const F4 f = 2.0f * (lod - __builtin_convertvector(l0, F4)) - 0.5f;
    const J4 fine = __builtin_convertvector(w <= texel, J4) | (last == 0.0f);
    const J4 top = l0 >= last_i;
    const J4 up = f >= 1.0f;
    const J4 lv = ~fine & ((top & last_i) | (~top & (l0 - up)));  // up = -1: l0 + 1
    const J4 blend = ~fine & ~top & ~(f <= 0.0f) & ~up;
    const F4 wt = reinterpret_cast<F4>(reinterpret_cast<J4>(f) & blend);
    std::memcpy(level + x, &lv, sizeof(lv));
    std::memcpy(weight + x, &wt, sizeof(wt));
  }
}

// A padded 1 x 1 level of zeros with scales 0: the fetch of lanes without
// a hit (coordinates 0 land on texel (-1, -1), inside the border).
alignas(16) const uint8_t kDummyTexels[9] = {};
const LevelView kDummyLevel{kDummyTexels + 4, 3, 0.0f, 0.0f};

// BilinearView for four lanes: the float operations of the scalar version
// per lane (the integer differences of the texels are exact in float, as
// in the scalar expression ra[1] - ra[0]); the texel loads are scalar.
AMLOC_LANE_INLINE F4 Bilinear4(const LevelView* const* l, F4 fa, F4 fb) {
  const F4 scale_a = {l[0]->scale_a, l[1]->scale_a, l[2]->scale_a, l[3]->scale_a};
  const F4 scale_b = {l[0]->scale_b, l[1]->scale_b, l[2]->scale_b, l[3]->scale_b};
  const F4 x = fa * scale_a - 0.5f;
  const F4 y = fb * scale_b - 0.5f;
  // FloorToInt: truncation, minus one where x < trunc(x).
  const J4 xi = __builtin_convertvector(x, J4), yi = __builtin_convertvector(y, J4);
  const J4 x0 = xi + (x < __builtin_convertvector(xi, F4));
  const J4 y0 = yi + (y < __builtin_convertvector(yi, F4));
  const F4 tx = x - __builtin_convertvector(x0, F4), ty = y - __builtin_convertvector(y0, F4);
  J4 r00, r01, r10, r11;
  for (int k = 0; k < 4; ++k) {
    const uint8_t* ra = l[k]->texels + y0[k] * l[k]->stride + x0[k];
    const uint8_t* rb = ra + l[k]->stride;
    r00[k] = ra[0];
    r01[k] = ra[1];
    r10[k] = rb[0];
    r11[k] = rb[1];
  }
  const F4 top = __builtin_convertvector(r00, F4) + tx * __builtin_convertvector(r01 - r00, F4);
  const F4 bot = __builtin_convertvector(r10, F4) + tx * __builtin_convertvector(r11 - r10, F4);
  return top + ty * (bot - top);
}

AMLOC_LANE_INLINE F4 SelectF4(J4 mask, F4 a, F4 b) {
  return reinterpret_cast<F4>((reinterpret_cast<J4>(a) & mask) | (reinterpret_cast<J4>(b) & ~mask));
}

// Texture fetches and shading of one row after SelectLevels:
// out = round(clamp(shade * texture, 0, 255)), depth = t; four pixels at a
// time (the scalar loop does the last W mod 4).
AMLOC_RENDER_AVX void ShadeRow(const RowHits& h, int W, const int32_t* level, const float* weight,
                               const TextureView* views, const float* shade, uint8_t background,
                               uint8_t* out, float* dout) {
  int x = 0;
  const F4 zero = {0, 0, 0, 0};
  const F4 max_grey = zero + 255.0f;
  for (; x + 4 <= W; x += 4) {
    const I4 si = LoadI4(h.surface + x);
    const J4 hit = __builtin_convertvector(si >= 0, J4);
    if (!(hit[0] | hit[1] | hit[2] | hit[3])) {
      std::memset(out + x, background, 4);
      continue;
    }
    J4 lv;
    std::memcpy(&lv, level + x, sizeof(lv));
    F4 f;
    std::memcpy(&f, weight + x, sizeof(f));
    const J4 blend = hit & (f > 0.0f);
    const LevelView* l0[4];
    const LevelView* l1[4];
    F4 sh;
    for (int k = 0; k < 4; ++k) {
      const LevelView* l = hit[k] ? views[si[k]].levels + lv[k] : &kDummyLevel;
      l0[k] = l;
      l1[k] = blend[k] ? l + 1 : &kDummyLevel;
      sh[k] = hit[k] ? shade[si[k]] : 0.0f;
    }
    const F4 fa = SelectF4(hit, __builtin_convertvector(LoadD4(h.a + x), F4), zero);
    const F4 fb = SelectF4(hit, __builtin_convertvector(LoadD4(h.b + x), F4), zero);
    F4 v = Bilinear4(l0, fa, fb);
    if (blend[0] | blend[1] | blend[2] | blend[3])
      v = SelectF4(blend, v + f * (Bilinear4(l1, fa, fb) - v), v);
    F4 g = sh * v;
    g = SelectF4(g < 0.0f, zero, g);  // std::clamp(g, 0, 255)
    g = SelectF4(max_grey < g, max_grey, g);
    const J4 grey = __builtin_convertvector(g + 0.5f, J4);
    for (int k = 0; k < 4; ++k) out[x + k] = hit[k] ? static_cast<uint8_t>(grey[k]) : background;
    if (dout) {
      const F4 depth = SelectF4(hit, __builtin_convertvector(LoadD4(h.t + x), F4), zero);
      std::memcpy(dout + x, &depth, sizeof(depth));
    }
  }
  for (; x < W; ++x) {
    const int64_t si = h.surface[x];
    if (si < 0) {
      out[x] = background;
      continue;
    }
    const LevelView* l = views[si].levels + level[x];
    const float fa = static_cast<float>(h.a[x]), fb = static_cast<float>(h.b[x]);
    float v = BilinearView(l[0], fa, fb);
    const float f = weight[x];
    if (f > 0.0f) v = v + f * (BilinearView(l[1], fa, fb) - v);
    const float g = shade[si] * v;
    out[x] = static_cast<uint8_t>(std::clamp(g, 0.0f, 255.0f) + 0.5f);
    if (dout) dout[x] = static_cast<float>(h.t[x]);
  }
}

// The scalar kernels (see CpuHasAvx): the same operations per pixel.
void IntersectRowScalar(const RowSurface& s, double near, double* best_t, double* best_a,
                        double* best_b, double* best_nd, int64_t* best_s) {
  for (int x = s.x0; x <= s.x1; ++x) {
    const double nd = s.nd0 + x * s.ndx;
    const double t = s.num / nd;
    if (!(t > near && t < best_t[x])) continue;
    const double a = s.ca + t * (s.ud0 + x * s.udx);
    if (a < 0.0 || a > s.size_u) continue;
    const double b = s.cb + t * (s.vd0 + x * s.vdx);
    if (b < 0.0 || b > s.size_v) continue;
    best_t[x] = t;
    best_a[x] = a;
    best_b[x] = b;
    best_nd[x] = nd;
    best_s[x] = s.index;
  }
}

// BakedTexture::Sample on a TextureView (same operations, same result).
inline float SampleView(const TextureView& t, double a, double b, double footprint) {
  if (t.last == 0) return t.levels[0].texels[0];
  const float fa = static_cast<float>(a), fb = static_cast<float>(b);
  if (footprint <= t.texel) return BilinearView(t.levels[0], fa, fb);
  const float lod =
      std::min(FastLog2(static_cast<float>(footprint / t.texel)), static_cast<float>(t.last));
  const int l0 = static_cast<int>(lod);
  if (l0 >= t.last) return BilinearView(t.levels[t.last], fa, fb);
  const float f = 2.0f * (lod - static_cast<float>(l0)) - 0.5f;
  if (f <= 0.0f) return BilinearView(t.levels[l0], fa, fb);
  if (f >= 1.0f) return BilinearView(t.levels[l0 + 1], fa, fb);
  const float v0 = BilinearView(t.levels[l0], fa, fb);
  return v0 + f * (BilinearView(t.levels[l0 + 1], fa, fb) - v0);
}

// SelectLevels and ShadeRow in one scalar loop.
void ShadeRowScalar(const RowHits& h, int W, const double* d2_x, double yn2, double f_mean,
                    const TextureView* views, const float* shade, uint8_t background, uint8_t* out,
                    float* dout) {
  for (int x = 0; x < W; ++x) {
    const int64_t si = h.surface[x];
    if (si < 0) {
      out[x] = background;
      continue;
    }
    const double t = h.t[x];
    const double d2 = d2_x[x] + yn2;
    const double nd = std::abs(h.nd[x]);
    const double w =
        d2 <= 16.0 * nd * nd ? t * d2 / (f_mean * nd) : 4.0 * t * std::sqrt(d2) / f_mean;
    const float g = shade[si] * SampleView(views[si], h.a[x], h.b[x], w);
    out[x] = static_cast<uint8_t>(std::clamp(g, 0.0f, 255.0f) + 0.5f);
    if (dout) dout[x] = static_cast<float>(t);
  }
}

}  // namespace

struct Renderer::Impl {
  std::vector<BakedTexture> textures;  // one per surface
  std::vector<LevelView> levels;       // every texture's levels, texture by texture
  std::vector<TextureView> views;      // one per surface, into `levels`
  std::vector<double> texel_of;        // views[i].texel
  std::vector<float> last_of;          // views[i].last
};

Renderer::Renderer(const World& world) : world_(world), impl_(std::make_unique<Impl>()) {
  world.Check();
  impl_->textures.resize(world.surfaces.size());
  // Baking is independent per surface.
  tbb::parallel_for(size_t{0}, world.surfaces.size(),
                    [&](size_t i) { impl_->textures[i] = Bake(world, static_cast<int>(i)); });
  size_t num_levels = 0;
  for (const BakedTexture& t : impl_->textures) num_levels += t.levels.size();
  impl_->levels.reserve(num_levels);
  for (const BakedTexture& t : impl_->textures) {
    TextureView v;
    v.levels = impl_->levels.data() + impl_->levels.size();
    v.last = static_cast<int>(t.levels.size()) - 1;
    v.texel = t.texel;
    for (const MipLevel& m : t.levels)
      impl_->levels.push_back({m.texels.data() + m.stride + 1, m.stride, m.scale_a, m.scale_b});
    impl_->views.push_back(v);
    impl_->texel_of.push_back(v.texel);
    impl_->last_of.push_back(static_cast<float>(v.last));
  }
  VLOG(1) << "baked " << world.surfaces.size() << " textures, " << TextureBytes() << " bytes";
}

Renderer::~Renderer() = default;

size_t Renderer::TextureBytes() const {
  size_t n = 0;
  for (const auto& t : impl_->textures) n += t.Bytes();
  return n;
}

double Renderer::SampleTexture(int surface, double a, double b, double footprint) const {
  THROW_CHECK_GE(surface, 0);
  THROW_CHECK_LT(surface, static_cast<int>(impl_->textures.size()));
  return impl_->textures[static_cast<size_t>(surface)].Sample(a, b, footprint) / 255.0;
}

void Renderer::Render(const Camera& camera, const Rigid3d& cam_from_world,
                      const RenderOptions& options, GrayImage* image, DepthImage* depth) const {
  options.Check();
  THROW_CHECK(image != nullptr);
  THROW_CHECK_MSG(!camera.HasDistortion(), "the renderer supports pinhole cameras only");
  const int W = camera.width, H = camera.height;
  THROW_CHECK_GT(W, 0);
  THROW_CHECK_GT(H, 0);
  const double fx = camera.FocalX(), fy = camera.FocalY();
  const double cx = camera.PrincipalX(), cy = camera.PrincipalY();
  const double f_mean = 0.5 * (fx + fy);
  image->width = W;
  image->height = H;
  image->data.assign(static_cast<size_t>(W) * H, 0);
  if (depth) {
    depth->width = W;
    depth->height = H;
    depth->data.assign(static_cast<size_t>(W) * H, 0.0f);
  }
  const Eigen::Matrix3d R_wc = cam_from_world.rotation.inverse().toRotationMatrix();
  const Eigen::Vector3d c = cam_from_world.CentreOfCamFromWorld();

  // Cull and bound every surface in the image.
  std::vector<FrameSurface> active;
  active.reserve(world_.surfaces.size());
  for (size_t i = 0; i < world_.surfaces.size(); ++i) {
    const Surface& s = world_.surfaces[i];
    Eigen::Vector3d corners[4];
    for (int k = 0; k < 4; ++k) {
      // Counter-clockwise order around the rectangle.
      const double a = (k == 1 || k == 2) ? s.size_u : 0.0;
      const double b = (k >= 2) ? s.size_v : 0.0;
      corners[k] = cam_from_world * s.PointAt(a, b);
    }
    // Clip the polygon at z = near (Sutherland-Hodgman, one plane).
    std::vector<Eigen::Vector3d> poly;
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector3d& p = corners[k];
      const Eigen::Vector3d& q = corners[(k + 1) % 4];
      const bool pin = p.z() >= options.near, qin = q.z() >= options.near;
      if (pin) poly.push_back(p);
      if (pin != qin) {
        const double t = (options.near - p.z()) / (q.z() - p.z());
        poly.push_back(p + t * (q - p));
      }
    }
    if (poly.empty()) continue;
    double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
    for (const auto& p : poly) {
      const double px = fx * p.x() / p.z() + cx, py = fy * p.y() / p.z() + cy;
      xmin = std::min(xmin, px);
      xmax = std::max(xmax, px);
      ymin = std::min(ymin, py);
      ymax = std::max(ymax, py);
    }
    FrameSurface fs;
    fs.index = static_cast<int>(i);
    // Pixels whose centre x + 0.5 lies in [xmin, xmax], plus one pixel margin.
    fs.x0 = static_cast<int>(std::max(0.0, std::floor(xmin - 1.5)));
    fs.x1 = static_cast<int>(std::min(W - 1.0, std::ceil(xmax + 0.5)));
    fs.y0 = static_cast<int>(std::max(0.0, std::floor(ymin - 1.5)));
    fs.y1 = static_cast<int>(std::min(H - 1.0, std::ceil(ymax + 0.5)));
    if (fs.x0 > fs.x1 || fs.y0 > fs.y1) continue;
    fs.n = s.normal;
    fs.u = s.u_axis;
    fs.v = s.v_axis;
    fs.num = s.normal.dot(s.origin - c);
    fs.ca = s.u_axis.dot(c - s.origin);
    fs.cb = s.v_axis.dot(c - s.origin);
    active.push_back(fs);
  }

  const Eigen::Vector3d dx = R_wc.col(0) / fx;  // d(x + 1) - d(x)
  std::vector<float> shade(world_.surfaces.size());
  for (size_t i = 0; i < shade.size(); ++i)
    shade[i] = ShadeFactor(world_.surfaces[i].normal, options.shading);
  const uint8_t background = static_cast<uint8_t>(std::lround(options.background));
  // 1 + xn^2 per column, xn = (x + 0.5 - cx) / fx: |d|^2 = 1 + xn^2 + yn^2.
  std::vector<double> d2_x(static_cast<size_t>(W) + 3, 1.0);
  for (int x = 0; x < W; ++x) {
    const double xn = (x + 0.5 - cx) / fx;
    d2_x[static_cast<size_t>(x)] = 1.0 + xn * xn;
  }
  const bool vector_kernels = !options.scalar_kernels && CpuHasAvx();
  auto render_rows = [&](int row_begin, int row_end) {
    // 3 elements of slack for IntersectRow's last 4-pixel step.
    const size_t n = static_cast<size_t>(W) + 3;
    std::vector<double> best_t(n), best_a(n), best_b(n), best_nd(n);
    std::vector<int64_t> best_s(n);
    std::vector<int32_t> level(n);
    std::vector<float> weight(n);
    for (int y = row_begin; y < row_end; ++y) {
      const double yn = (y + 0.5 - cy) / fy;
      const Eigen::Vector3d d0 = R_wc * Eigen::Vector3d((0.5 - cx) / fx, yn, 1.0);
      std::fill(best_t.begin(), best_t.end(), 1e300);
      std::fill(best_s.begin(), best_s.end(), -1);
      for (const FrameSurface& fs : active) {
        if (y < fs.y0 || y > fs.y1) continue;
        // n . d, u . d, v . d are affine in x along the row.
        const Surface& s = world_.surfaces[static_cast<size_t>(fs.index)];
        const RowSurface rs{fs.num,       fs.ca,        fs.cb,        fs.n.dot(d0), fs.n.dot(dx),
                            fs.u.dot(d0), fs.u.dot(dx), fs.v.dot(d0), fs.v.dot(dx), s.size_u,
                            s.size_v,     fs.index,     fs.x0,        fs.x1};
        if (vector_kernels)
          IntersectRow(rs, options.near, best_t.data(), best_a.data(), best_b.data(),
                       best_nd.data(), best_s.data());
        else
          IntersectRowScalar(rs, options.near, best_t.data(), best_a.data(), best_b.data(),
                             best_nd.data(), best_s.data());
      }
      uint8_t* out = image->data.data() + static_cast<size_t>(y) * W;
      float* dout = depth ? depth->data.data() + static_cast<size_t>(y) * W : nullptr;
      const RowHits hits{best_t.data(), best_a.data(), best_b.data(), best_nd.data(),
                         best_s.data()};
      if (vector_kernels) {
        SelectLevels(hits, W, d2_x.data(), yn * yn, f_mean, impl_->texel_of.data(),
                     impl_->last_of.data(), level.data(), weight.data());
        ShadeRow(hits, W, level.data(), weight.data(), impl_->views.data(), shade.data(),
                 background, out, dout);
      } else {
        ShadeRowScalar(hits, W, d2_x.data(), yn * yn, f_mean, impl_->views.data(), shade.data(),
                       background, out, dout);
      }
    }
  };
  if (options.num_threads <= 1) {
    render_rows(0, H);
  } else {
    tbb::task_arena arena(options.num_threads);
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<int>(0, H, 8),
                        [&](const tbb::blocked_range<int>& r) { render_rows(r.begin(), r.end()); });
    });
  }
}

void Renderer::RenderFrame(const Camera& camera, const Rigid3d& cam_from_world_open,
                           const Rigid3d& cam_from_world_close, uint64_t frame_index,
                           const RenderOptions& options, GrayImage* image,
                           DepthImage* depth) const {
  options.Check();
  THROW_CHECK(image != nullptr);
  const int n = options.motion_blur_samples;
  if (n == 1) {
    Render(camera, cam_from_world_close, options, image, depth);
  } else {
    const Rigid3d wc0 = cam_from_world_open.Inverse(), wc1 = cam_from_world_close.Inverse();
    std::vector<float> acc;
    GrayImage sub;
    for (int k = 0; k < n; ++k) {
      const double s = static_cast<double>(k) / (n - 1);
      const Rigid3d world_from_cam(wc0.rotation.slerp(s, wc1.rotation),
                                   (1 - s) * wc0.translation + s * wc1.translation);
      Render(camera, world_from_cam.Inverse(), options, &sub, k == n - 1 ? depth : nullptr);
      if (acc.empty()) acc.assign(sub.data.size(), 0.0f);
      for (size_t i = 0; i < acc.size(); ++i) acc[i] += sub.data[i];
    }
    image->width = sub.width;
    image->height = sub.height;
    image->data.resize(acc.size());
    for (size_t i = 0; i < acc.size(); ++i)
      image->data[i] = static_cast<uint8_t>(std::lround(acc[i] / n));
  }
  if (options.noise_stddev > 0) {
    Rng rng(HashSeed(options.seed, frame_index, 0x6e6f697365ULL));
    std::normal_distribution<float> noise(0.0f, static_cast<float>(options.noise_stddev));
    for (uint8_t& p : image->data)
      p = static_cast<uint8_t>(std::lround(std::clamp(p + noise(rng.engine()), 0.0f, 255.0f)));
  }
}

void WritePng(const std::string& path, const GrayImage& image) {
  THROW_CHECK_EQ(image.data.size(), static_cast<size_t>(image.width) * image.height);
  cv::Mat m(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.data.data()));
  std::vector<uint8_t> buf;
  if (!cv::imencode(".png", m, buf)) throw InputError(path, "", "", "PNG encoding failed");
  WriteFileAtomically(path, std::string(buf.begin(), buf.end()));
}

void WriteDepthPng(const std::string& path, const DepthImage& depth) {
  THROW_CHECK_EQ(depth.data.size(), static_cast<size_t>(depth.width) * depth.height);
  cv::Mat m(depth.height, depth.width, CV_16UC1);
  for (int y = 0; y < depth.height; ++y)
    for (int x = 0; x < depth.width; ++x)
      m.at<uint16_t>(y, x) =
          static_cast<uint16_t>(std::clamp(std::lround(depth.At(x, y) * 1000.0), 0L, 65535L));
  std::vector<uint8_t> buf;
  if (!cv::imencode(".png", m, buf)) throw InputError(path, "", "", "PNG encoding failed");
  WriteFileAtomically(path, std::string(buf.begin(), buf.end()));
}

GrayImage ReadGrayImage(const std::string& path) {
  const cv::Mat m = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (m.empty()) throw InputError(path, "", "", "cannot read image");
  GrayImage img;
  img.width = m.cols;
  img.height = m.rows;
  img.data.resize(static_cast<size_t>(m.cols) * m.rows);
  for (int y = 0; y < m.rows; ++y)
    std::copy(m.ptr<uint8_t>(y), m.ptr<uint8_t>(y) + m.cols,
              img.data.begin() + static_cast<size_t>(y) * m.cols);
  return img;
}

}  // namespace amloc::sim
