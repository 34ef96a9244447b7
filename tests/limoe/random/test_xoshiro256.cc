// The generator core against xoshiro256** + SplitMix64 seeding written from the published
// definition (a pure-Python reimplementation gave the expected words), and through the corruptions'
// Rng built on it (the engine's Rng: tests/stages/test_data_loader.cc).
#include <array>
#include <cstdint>
#include <utility>

#include "limoe/corrupt/random.h"
#include "limoe/random/xoshiro256.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

// First four outputs after seeding with SplitMix64(seed), from
//   x += 0x9E3779B97F4A7C15; z = x; z = (z ^ z>>30) * 0xBF58476D1CE4E5B9; ... (4 words)
//   result = rotl(s1 * 5, 7) * 9; t = s1 << 17; s2 ^= s0; s3 ^= s1; s1 ^= s2; s0 ^= s3; s2 ^= t; s3 = rotl(s3, 45)
// evaluated in Python integers modulo 2^64.
constexpr uint64_t kSeed0[4] = {0x99ec5f36cb75f2b4ull, 0xbf6e1f784956452aull, 0x1a5f849d4933e6e0ull,
                                0x6aa594f1262d2d2cull};
constexpr uint64_t kSeed42[4] = {0x15780b2e0c2ec716ull, 0x6104d9866d113a7eull, 0xae17533239e499a1ull,
                                 0xecb8ad4703b360a1ull};

}  // namespace

TEST_CASE("xoshiro256**: published sequence from SplitMix64 seeding", "[limoe][random]") {
  for (const auto& [seed, expected] : {std::pair<uint64_t, const uint64_t*>{0, kSeed0}, {42, kSeed42}}) {
    std::array<uint64_t, 4> s{};
    limoe::random::xoshiro256_seed(s, seed);
    limoe::corrupt::Rng corrupt_rng(seed);
    for (int i = 0; i < 4; ++i) {
      CAPTURE(seed, i);
      CHECK(limoe::random::xoshiro256_next(s) == expected[i]);
      CHECK(corrupt_rng.next_u64() == expected[i]);
    }
  }
}

TEST_CASE("splitmix64: advances its state by the golden gamma", "[limoe][random]") {
  uint64_t state = 0;
  const uint64_t first = limoe::random::splitmix64(state);
  CHECK(state == 0x9E3779B97F4A7C15ull);
  // SplitMix64's first output from state 0 (Vigna's reference splitmix64.c).
  CHECK(first == 0xe220a8397b1dcdafull);
}
