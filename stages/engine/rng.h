// Our own seeded random numbers for data order and augmentation (xoshiro256** with SplitMix64
// seeding), with a state that checkpoints save. Not for: tensor-valued randomness inside models
// (dropout, MoE noise), which uses torch's generator and is checkpointed as such.
#pragma once

#include <ATen/core/Generator.h>

#include <array>
#include <cstdint>
#include <vector>

namespace limoe::stages {

// Stateless derivation of a child seed: the same (seed, a, b) always gives the same value, and
// nearby inputs give unrelated outputs. Item i of epoch e is built from mix_seed(seed, e, i), so
// the data stream does not depend on which worker thread builds it, or when.
uint64_t mix_seed(uint64_t seed, uint64_t a, uint64_t b = 0);

class Rng {
 public:
  using State = std::array<uint64_t, 4>;

  explicit Rng(uint64_t seed = 0);

  uint64_t next_u64();
  // Uniform in [0, 1) with 53 random bits.
  double uniform();
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // True with probability p (p <= 0: never, p >= 1: always).
  bool bernoulli(double p);
  // Uniform integer in [0, n), unbiased (rejection); n must be > 0.
  uint64_t below(uint64_t n);
  // Standard normal (Box-Muller, one value per call so the stream has no hidden cache).
  double normal();

  const State& state() const { return s_; }
  void set_state(const State& s);

 private:
  State s_;
};

// A random permutation of [0, n) (Fisher-Yates driven by rng).
std::vector<int64_t> random_permutation(int64_t n, Rng& rng);

// A fresh torch CPU generator seeded with `seed`, for code that must draw tensors (torch::randn)
// on a loader thread without touching torch's global generator.
at::Generator make_torch_generator(uint64_t seed);

}  // namespace limoe::stages
