#include "amloc/sim/texture.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/rng.h"

namespace amloc::sim {

uint64_t HashSeed(uint64_t seed, uint64_t a, uint64_t b, uint64_t c) {
  auto mix = [](uint64_t z) {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  uint64_t h = mix(seed);
  h = mix(h ^ a);
  h = mix(h ^ (b * 0x632be59bd9b4e019ULL));
  h = mix(h ^ (c * 0x8cb92ba72f3d8dd7ULL));
  return h;
}

std::vector<Blob> GenerateBlobs(const TextureSpec& spec, const Surface& surface,
                                int surface_index) {
  std::vector<Blob> blobs;
  if (spec.type == TextureType::kMarks) {
    const double level = spec.base > 0.5 ? spec.base - spec.contrast : spec.base + spec.contrast;
    for (const Eigen::Vector3d& m : spec.marks) {
      Blob b;
      b.a = m.x();
      b.b = m.y();
      b.radius = m.z();
      b.intensity = std::clamp(level, 0.0, 1.0);
      blobs.push_back(b);
    }
    return blobs;
  }
  if (spec.type != TextureType::kBlobs) return blobs;
  Rng rng(HashSeed(spec.seed, static_cast<uint64_t>(surface_index)));
  const auto n = static_cast<int64_t>(std::llround(spec.density * surface.Area()));
  blobs.reserve(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    Blob b;
    b.a = rng.Uniform(0.0, surface.size_u);
    b.b = rng.Uniform(0.0, surface.size_v);
    b.radius = spec.radius_max > spec.radius_min ? rng.Uniform(spec.radius_min, spec.radius_max)
                                                 : spec.radius_min;
    b.angle = rng.Uniform(0.0, M_PI / 2);
    const bool coin = rng.Bernoulli(0.5);
    b.square = spec.shapes == BlobShapes::kSquares ||
               (spec.shapes == BlobShapes::kMixed && coin);
    const double amp = spec.contrast * rng.Uniform(0.5, 1.0);
    const double sign = rng.Bernoulli(0.5) ? 1.0 : -1.0;
    b.intensity = std::clamp(spec.base + sign * amp, 0.0, 1.0);
    blobs.push_back(b);
  }
  return blobs;
}

double BlobCoverage(const Blob& blob, double a0, double b0, double wa, double wb) {
  constexpr int kS = 4;
  const double c = std::cos(blob.angle), s = std::sin(blob.angle);
  const double r2 = blob.radius * blob.radius;
  int inside = 0;
  for (int i = 0; i < kS; ++i) {
    for (int j = 0; j < kS; ++j) {
      const double da = a0 + (i + 0.5) * wa / kS - blob.a;
      const double db = b0 + (j + 0.5) * wb / kS - blob.b;
      if (blob.square) {
        const double x = c * da + s * db, y = -s * da + c * db;
        inside += (std::abs(x) <= blob.radius && std::abs(y) <= blob.radius) ? 1 : 0;
      } else {
        inside += (da * da + db * db <= r2) ? 1 : 0;
      }
    }
  }
  return static_cast<double>(inside) / (kS * kS);
}

namespace {
// Integral of the square wave sq(x) = (-1)^floor(x) from 0 to x: a triangle
// wave of period 2 rising from 0 to 1 on [0, 1] and back to 0 on [1, 2].
double SquareWaveIntegral(double x) {
  const double m = x - 2.0 * std::floor(x / 2.0);
  return m <= 1.0 ? m : 2.0 - m;
}
double FilteredSquare(double x, double h) {  // mean of sq over [x - h, x + h]
  if (h < 1e-9) return (static_cast<int64_t>(std::floor(x)) & 1) ? -1.0 : 1.0;
  return (SquareWaveIntegral(x + h) - SquareWaveIntegral(x - h)) / (2 * h);
}
}  // namespace

double FilteredChecker(double a, double b, double cell, double w) {
  const double h = 0.5 * w / cell;
  return FilteredSquare(a / cell, h) * FilteredSquare(b / cell, h);
}

double FractalNoise(uint64_t seed, double a, double b, double cell, double min_cell) {
  double sum = 0.0, norm = 0.0, amp = 1.0;
  for (int k = 0; k < 16 && cell >= min_cell; ++k, cell *= 0.5, amp *= 0.5) {
    const double x = a / cell, y = b / cell;
    const double fx = std::floor(x), fy = std::floor(y);
    const auto ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
    auto lattice = [&](int64_t i, int64_t j) {
      const uint64_t h = HashSeed(seed, static_cast<uint64_t>(k), static_cast<uint64_t>(i),
                                  static_cast<uint64_t>(j));
      return static_cast<double>(h >> 11) * (2.0 / 9007199254740992.0) - 1.0;
    };
    double tx = x - fx, ty = y - fy;
    tx = tx * tx * (3 - 2 * tx);
    ty = ty * ty * (3 - 2 * ty);
    const double v0 = lattice(ix, iy) + tx * (lattice(ix + 1, iy) - lattice(ix, iy));
    const double v1 = lattice(ix, iy + 1) + tx * (lattice(ix + 1, iy + 1) - lattice(ix, iy + 1));
    sum += amp * (v0 + ty * (v1 - v0));
    norm += amp;
  }
  return norm > 0 ? sum / norm : 0.0;
}

}  // namespace amloc::sim
