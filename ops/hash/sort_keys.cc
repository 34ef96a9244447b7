// LSD radix sort of 64-bit keys, 8 bits per pass (see sort_keys.h).
#include "ops/hash/sort_keys.h"

#include <algorithm>
#include <array>

namespace limoe::ops::hash {

void sort_keys(std::vector<uint64_t>& keys) { sort_keys(keys.data(), keys.size()); }

void sort_keys(uint64_t* keys, size_t n) {
  if (n < 2) return;
  if (n < 256) {
    std::sort(keys, keys + n);
    return;
  }
  uint64_t all_or = 0, all_and = ~uint64_t{0};
  for (size_t i = 0; i < n; ++i) {
    all_or |= keys[i];
    all_and &= keys[i];
  }
  const uint64_t varying = all_or ^ all_and;  // bits that differ between some keys
  std::vector<uint64_t> tmp(n);
  uint64_t* src = keys;
  uint64_t* dst = tmp.data();
  for (int shift = 0; shift < 64; shift += 8) {
    if (((varying >> shift) & 0xFF) == 0) continue;
    std::array<size_t, 256> count{};
    for (size_t i = 0; i < n; ++i) ++count[(src[i] >> shift) & 0xFF];
    size_t sum = 0;
    for (auto& c : count) {
      const size_t c0 = c;
      c = sum;
      sum += c0;
    }
    for (size_t i = 0; i < n; ++i) dst[count[(src[i] >> shift) & 0xFF]++] = src[i];
    std::swap(src, dst);
  }
  if (src != keys) std::copy(src, src + n, keys);
}

void sort_unique_keys(std::vector<uint64_t>& keys) {
  sort_keys(keys);
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
}

}  // namespace limoe::ops::hash
