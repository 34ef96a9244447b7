// Seeded, counter-based random numbers for the synthetic world (same bits on every platform).
// Not for: training-time randomness (augmentation uses torch generators); not cryptographic.
#pragma once

#include <cmath>
#include <cstdint>

namespace limoe::data::synthetic {

// SplitMix64 finaliser: a bijective 64-bit mixer. Used both as the stream step and to derive
// independent seeds from (seed, purpose, index...) tuples.
inline uint64_t mix64(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Order-sensitive combination of a seed with one more key.
inline uint64_t hash_combine(uint64_t seed, uint64_t key) { return mix64(seed ^ mix64(key)); }

inline uint64_t hash_keys(uint64_t a, uint64_t b) { return hash_combine(a, b); }
inline uint64_t hash_keys(uint64_t a, uint64_t b, uint64_t c) { return hash_combine(hash_combine(a, b), c); }
inline uint64_t hash_keys(uint64_t a, uint64_t b, uint64_t c, uint64_t d) {
  return hash_combine(hash_keys(a, b, c), d);
}

// Uniform double in [0, 1) from the top 53 bits of a hash.
inline double unit_from_bits(uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }

// A small sequential generator (SplitMix64). Every draw is defined by our own arithmetic, so a
// seed gives the same scene with libstdc++, libc++ or MSVC (std:: distributions do not).
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}

  uint64_t next_u64() {
    state_ += 0x9E3779B97F4A7C15ull;
    uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return unit_from_bits(next_u64()); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Integer in [lo, hi] (inclusive); the modulo bias is irrelevant at these ranges.
  int64_t integer(int64_t lo, int64_t hi) {
    return lo + static_cast<int64_t>(next_u64() % static_cast<uint64_t>(hi - lo + 1));
  }
  bool chance(double p) { return uniform() < p; }
  // Standard normal by Box-Muller (one value per call; the pair's twin is discarded so the
  // stream position never depends on call history).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  double normal(double mean, double sigma) { return mean + sigma * normal(); }

 private:
  uint64_t state_;
};

}  // namespace limoe::data::synthetic
