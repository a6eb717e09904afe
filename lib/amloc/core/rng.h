// Seeded random numbers. Every random choice in the library takes a seed from
// its Options and draws from an Rng; the same seed gives the same sequence on
// one machine (std::mt19937_64 is fully specified; the distributions are
// libstdc++'s).
#pragma once

#include <cstdint>
#include <random>

#include <Eigen/Core>

namespace amloc {

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}

  // Uniform in [lo, hi).
  double Uniform(double lo = 0.0, double hi = 1.0) {
    return std::uniform_real_distribution<double>(lo, hi)(engine_);
  }
  // Uniform integer in [lo, hi] (both inclusive).
  int64_t UniformInt(int64_t lo, int64_t hi) {
    return std::uniform_int_distribution<int64_t>(lo, hi)(engine_);
  }
  double Normal(double mean = 0.0, double stddev = 1.0) {
    return std::normal_distribution<double>(mean, stddev)(engine_);
  }
  bool Bernoulli(double p) { return Uniform() < p; }
  Eigen::Vector3d NormalVector3(double stddev) {
    return {Normal(0, stddev), Normal(0, stddev), Normal(0, stddev)};
  }
  Eigen::Vector2d NormalVector2(double stddev) {
    return {Normal(0, stddev), Normal(0, stddev)};
  }
  std::mt19937_64& engine() { return engine_; }

 private:
  std::mt19937_64 engine_;
};

}  // namespace amloc
