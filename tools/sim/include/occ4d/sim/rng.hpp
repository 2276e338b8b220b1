#pragma once
// Seeded random numbers whose sequence is fixed by this file alone: std::mt19937_64 is specified
// bit-exactly by the standard, but std::*_distribution algorithms are left to the library, so the
// distributions are written out here. Same seed, same numbers, on any standard library.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

namespace occ4d::sim {

class Rng {
 public:
  /// One independent stream per (seed, stream), e.g. (user seed, sequence index).
  Rng(uint64_t seed, uint64_t stream) {
    std::seed_seq seq{uint32_t(seed), uint32_t(seed >> 32), uint32_t(stream), uint32_t(stream >> 32),
                      0x0cc4du};
    engine_.seed(seq);
  }
  uint64_t next() { return engine_(); }
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return double(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  /// Uniform integer in [lo, hi].
  int uniformInt(int lo, int hi) { return lo + int(uniform() * double(hi - lo + 1)); }
  bool bernoulli(double p) { return uniform() < p; }
  /// Box-Muller, one value per call (no cached second value, so call order alone fixes the stream).
  double normal(double mean = 0.0, double sd = 1.0) {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return mean + sd * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  /// Knuth's method below 30, a rounded normal above.
  int poisson(double lambda) {
    if (lambda <= 0.0) return 0;
    if (lambda > 30.0) return std::max(0, int(std::lround(normal(lambda, std::sqrt(lambda)))));
    const double l = std::exp(-lambda);
    int k = 0;
    double p = 1.0;
    do {
      ++k;
      p *= uniform();
    } while (p > l);
    return k - 1;
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace occ4d::sim
