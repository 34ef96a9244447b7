// ops/hash: packed keys round-trip and sort like (b, x, y, z); the open-addressing table agrees
// with std::unordered_map; the radix sort agrees with std::sort.
#include <algorithm>
#include <random>
#include <tuple>
#include <unordered_map>

#include "ops/hash/coord_hash.h"
#include "ops/hash/sort_keys.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace hash = limoe::ops::hash;

TEST_CASE("packed keys round-trip and order lexicographically", "[ops][hash]") {
  std::mt19937_64 rng(1);
  std::uniform_int_distribution<int64_t> coord(hash::kCoordMin, hash::kCoordMax);
  std::uniform_int_distribution<int64_t> batch(0, hash::kBatchMax);
  std::vector<std::array<int64_t, 4>> v;
  for (int i = 0; i < 2000; ++i) v.push_back({batch(rng), coord(rng), coord(rng), coord(rng)});
  v.push_back({0, hash::kCoordMin, hash::kCoordMin, hash::kCoordMin});
  v.push_back({hash::kBatchMax, hash::kCoordMax, hash::kCoordMax, hash::kCoordMax});
  v.push_back({3, -1, 0, 1});
  for (const auto& a : v) {
    const uint64_t k = hash::pack(a[0], a[1], a[2], a[3]);
    CHECK(k < hash::kEmptyKey);
    for (int f = 0; f < 4; ++f) CHECK(hash::unpack(k, f) == a[f]);
  }
  for (size_t i = 0; i + 1 < v.size(); ++i) {
    const auto& a = v[i];
    const auto& b = v[i + 1];
    CHECK((hash::pack(a[0], a[1], a[2], a[3]) < hash::pack(b[0], b[1], b[2], b[3])) == (a < b));
  }
  CHECK(hash::describe_unpackable(1, 70000) == "x = 70000 is outside [-65536, 65535]");
  CHECK(hash::describe_unpackable(0, -1) == "batch = -1 is outside [0, 4095]");
}

TEST_CASE("coordinate table agrees with std::unordered_map", "[ops][hash]") {
  std::mt19937_64 rng(2);
  // Dense columns (the layout the slot function favours) and scattered keys.
  std::vector<uint64_t> keys;
  for (int x = -20; x < 20; ++x)
    for (int z = -5; z < 30; ++z) keys.push_back(hash::pack(1, x, x * 3, z));
  std::uniform_int_distribution<int64_t> coord(-3000, 3000);
  for (int i = 0; i < 3000; ++i) keys.push_back(hash::pack(i % 4, coord(rng), coord(rng), coord(rng)));
  hash::sort_unique_keys(keys);
  std::shuffle(keys.begin(), keys.end(), rng);
  hash::CoordHashTable table(static_cast<int64_t>(keys.size()));
  std::unordered_map<uint64_t, int32_t> ref;
  for (size_t i = 0; i < keys.size(); ++i) {
    CHECK(table.insert(keys[i], static_cast<int32_t>(i)) == -1);
    ref[keys[i]] = static_cast<int32_t>(i);
  }
  CHECK(table.insert(keys[7], 99) == 7);  // present: returns the stored value, keeps it
  CHECK(table.find(keys[7]) == 7);
  CHECK(table.assign(keys[8], 1234));
  ref[keys[8]] = 1234;
  CHECK_FALSE(table.assign(hash::pack(9, 9, 9, 9), 1));
  for (const auto& [k, v] : ref) CHECK(table.find(k) == v);
  for (int i = 0; i < 2000; ++i) {
    const uint64_t probe = hash::pack(5, coord(rng), coord(rng), coord(rng));
    CHECK(table.find(probe) == (ref.count(probe) ? ref[probe] : -1));
  }
}

TEST_CASE("radix key sort agrees with std::sort", "[ops][hash]") {
  std::mt19937_64 rng(3);
  for (size_t n : {0, 1, 100, 255, 256, 10000}) {
    std::vector<uint64_t> a(n);
    for (auto& k : a) k = rng() >> 1;
    if (n > 10) a[3] = a[5];  // duplicates
    std::vector<uint64_t> b = a;
    hash::sort_keys(a);
    std::sort(b.begin(), b.end());
    CHECK(a == b);
    hash::sort_unique_keys(a);
    b.erase(std::unique(b.begin(), b.end()), b.end());
    CHECK(a == b);
  }
}
