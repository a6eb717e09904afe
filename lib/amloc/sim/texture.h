// Procedural texture patterns shared by the renderer (which bakes them) and
// the feature-level mode (whose landmarks are the patterns' marks), so both
// modes see the same world.
#pragma once

#include <cstdint>
#include <vector>

#include "amloc/sim/world.h"

namespace amloc::sim {

// One mark of a blobs/marks texture, in the surface's texture frame (m).
struct Blob {
  double a = 0.0, b = 0.0;  // centre
  double radius = 0.0;      // disc radius, or half the side of the square
  double angle = 0.0;       // rotation of a square (rad)
  bool square = false;
  double intensity = 0.0;   // grey level of the mark in [0, 1]
};

// Mixes a seed with up to three integers (SplitMix64 finaliser): the
// per-surface, per-octave seeds of the patterns.
uint64_t HashSeed(uint64_t seed, uint64_t a, uint64_t b = 0, uint64_t c = 0);

// The marks of texture `spec` on surface `surface_index` (of size size_u x
// size_v): for kBlobs, round(density * area) marks with centres uniform on
// the surface, radius uniform in [radius_min, radius_max], shape by
// spec.shapes (kMixed: each a square with probability 1/2), angle uniform in
// [0, pi/2), intensity clamp(base +/- contrast * U[0.5, 1], 0, 1) with a
// random sign; for kMarks, the listed discs with intensity base - contrast
// when base > 0.5 (dark marks on a bright ground), else base + contrast.
// Empty for other textures. Seeded by HashSeed(spec.seed, surface_index).
std::vector<Blob> GenerateBlobs(const TextureSpec& spec, const Surface& surface,
                                int surface_index);

// Fraction of the axis-aligned texel [a0, a0 + wa] x [b0, b0 + wb] covered
// by the blob, by 4 x 4 supersampling.
double BlobCoverage(const Blob& blob, double a0, double b0, double wa, double wb);

// Box-filtered checker: the mean over [a - w/2, a + w/2] x [b - w/2, b + w/2]
// of sq(a / cell) * sq(b / cell), sq(x) = (-1)^floor(x), computed exactly from
// the integral of the square wave (a triangle wave). In [-1, 1].
double FilteredChecker(double a, double b, double cell, double w);

// Fractal value noise in [-1, 1] at (a, b): sum over octaves k of 2^-k times
// bilinearly interpolated (smoothstep) lattice values of cell size
// cell / 2^k, for every octave whose cell is at least `min_cell`; normalised
// by the sum of the amplitudes.
double FractalNoise(uint64_t seed, double a, double b, double cell, double min_cell);

}  // namespace amloc::sim
