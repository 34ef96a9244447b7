// The open-addressing coordinate table (see coord_hash.h).
#include "ops/hash/coord_hash.h"

#include <algorithm>

namespace limoe::ops::hash {

std::string describe_unpackable(int field, int64_t value) {
  static const char* const kNames[] = {"batch", "x", "y", "z"};
  const int64_t lo = field == 0 ? 0 : kCoordMin;
  const int64_t hi = field == 0 ? kBatchMax : kCoordMax;
  return std::string(kNames[field]) + " = " + std::to_string(value) + " is outside [" +
         std::to_string(lo) + ", " + std::to_string(hi) + "]";
}

namespace {

int capacity_bits(int64_t expected) {
  // At least twice the keys, so linear probes stay short even with column runs.
  int bits = 4;
  while ((int64_t{1} << bits) < 2 * std::max<int64_t>(expected, 1)) ++bits;
  return bits;
}

}  // namespace

int64_t CoordHashTable::capacity_for(int64_t expected) {
  return int64_t{1} << capacity_bits(expected);
}

CoordHashTable::CoordHashTable(int64_t expected, Slot* storage) {
  const int bits = capacity_bits(expected);
  const size_t capacity = size_t{1} << bits;
  if (!storage) {
    own_.resize(capacity);
    storage = own_.data();
  }
  slots_ = storage;
  std::fill(slots_, slots_ + capacity, Slot{kEmptyKey, -1});
  mask_ = capacity - 1;
  shift_ = 64 - bits;
}

int32_t CoordHashTable::insert(uint64_t key, int32_t value) {
  uint64_t i = slot_of(key);
  while (true) {
    Slot& s = slots_[i];
    uint64_t seen = __atomic_load_n(&s.key, __ATOMIC_ACQUIRE);
    if (seen == kEmptyKey) {
      uint64_t expected = kEmptyKey;
      if (__atomic_compare_exchange_n(&s.key, &expected, key, false, __ATOMIC_ACQ_REL,
                                      __ATOMIC_ACQUIRE)) {
        __atomic_store_n(&s.value, value, __ATOMIC_RELEASE);
        return -1;
      }
      seen = expected;
    }
    if (seen == key) {
      const int32_t v = __atomic_load_n(&s.value, __ATOMIC_ACQUIRE);
      return v < 0 ? kPendingValue : v;
    }
    i = (i + 1) & mask_;
  }
}

}  // namespace limoe::ops::hash
