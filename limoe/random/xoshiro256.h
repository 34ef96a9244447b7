// The one xoshiro256** step and SplitMix64 (Blackman & Vigna) every random stream here is built
// on: the corruptions' Rng (limoe/corrupt/random.h) and the training engine's (stages/engine/rng.h).
// Not for: draws (uniform, normal, below ...), which each stream defines to keep its own sequence.
#pragma once

#include <cstdint>

namespace limoe::random {

// One SplitMix64 step: a bijective 64-bit mixer, used to derive seeds and to seed the stream.
inline uint64_t splitmix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

inline uint64_t rotl64(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

// Fills the four state words from `seed` through SplitMix64, as the authors recommend. `State` is
// any container of four uint64_t (a C array, std::array).
template <typename State>
void xoshiro256_seed(State& s, uint64_t seed) {
  for (auto& word : s) word = splitmix64(seed);
}

// Advances the state and returns the next 64-bit output.
template <typename State>
uint64_t xoshiro256_next(State& s) {
  const uint64_t result = rotl64(s[1] * 5, 7) * 9;
  const uint64_t t = s[1] << 17;
  s[2] ^= s[0];
  s[3] ^= s[1];
  s[1] ^= s[2];
  s[0] ^= s[3];
  s[2] ^= t;
  s[3] = rotl64(s[3], 45);
  return result;
}

}  // namespace limoe::random
