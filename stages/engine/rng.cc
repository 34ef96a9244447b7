// The engine's stream: xoshiro256** seeded through SplitMix64 (limoe/random/xoshiro256.h), and its draws.
#include "stages/engine/rng.h"

#include <ATen/CPUGeneratorImpl.h>

#include <cmath>
#include <stdexcept>

#include "limoe/random/xoshiro256.h"

namespace limoe::stages {

uint64_t mix_seed(uint64_t seed, uint64_t a, uint64_t b) {
  // Chained SplitMix64 steps: each input passes through a full avalanche before the next joins,
  // so (seed, a, b) and (seed, b, a) differ.
  uint64_t x = seed;
  uint64_t h = random::splitmix64(x);
  x = h ^ (a + 0x632be59bd9b4e019ULL);
  h = random::splitmix64(x);
  x = h ^ (b + 0x8cb92ba72f3d8dd7ULL);
  return random::splitmix64(x);
}

Rng::Rng(uint64_t seed) { random::xoshiro256_seed(s_, seed); }

uint64_t Rng::next_u64() { return random::xoshiro256_next(s_); }

double Rng::uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }

bool Rng::bernoulli(double p) {
  // Always draw, so the stream position does not depend on p.
  const double u = uniform();
  return u < p;
}

uint64_t Rng::below(uint64_t n) {
  if (n == 0) throw std::invalid_argument("Rng::below: n must be > 0");
  // Reject the top sliver of the 64-bit range that would bias the modulo.
  const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
  uint64_t x;
  do {
    x = next_u64();
  } while (x >= limit);
  return x % n;
}

double Rng::normal() {
  double u1 = uniform();
  while (u1 <= 0.0) u1 = uniform();
  const double u2 = uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

void Rng::set_state(const State& s) {
  if (s[0] == 0 && s[1] == 0 && s[2] == 0 && s[3] == 0)
    throw std::invalid_argument("Rng::set_state: the all-zero state is invalid for xoshiro256**");
  s_ = s;
}

std::vector<int64_t> random_permutation(int64_t n, Rng& rng) {
  std::vector<int64_t> p(static_cast<size_t>(std::max<int64_t>(n, 0)));
  for (int64_t i = 0; i < n; ++i) p[i] = i;
  for (int64_t i = n - 1; i > 0; --i) {
    const auto j = static_cast<int64_t>(rng.below(static_cast<uint64_t>(i + 1)));
    std::swap(p[i], p[j]);
  }
  return p;
}

at::Generator make_torch_generator(uint64_t seed) { return at::make_generator<at::CPUGeneratorImpl>(seed); }

}  // namespace limoe::stages
