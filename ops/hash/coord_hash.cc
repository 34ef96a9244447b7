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
  // At least two slots per key: with 8 keys per cache line an unsuccessful search (the common
  // case in kernel maps) usually ends within the line of its home slot.
  int bits = 4;
  while ((int64_t{1} << bits) < 2 * std::max<int64_t>(expected, 1)) ++bits;
  return bits;
}

}  // namespace

int64_t CoordHashTable::capacity_for(int64_t expected) {
  return int64_t{1} << capacity_bits(expected);
}

size_t CoordHashTable::storage_bytes(int64_t expected) {
  return static_cast<size_t>(capacity_for(expected)) * (sizeof(uint64_t) + sizeof(int32_t));
}

CoordHashTable::CoordHashTable(int64_t expected, void* storage, bool cleared) {
  const int bits = capacity_bits(expected);
  const size_t capacity = size_t{1} << bits;
  if (!storage) {
    own_.resize((storage_bytes(expected) + sizeof(uint64_t) - 1) / sizeof(uint64_t));
    storage = own_.data();
  }
  keys_ = static_cast<uint64_t*>(storage);
  values_ = reinterpret_cast<int32_t*>(keys_ + capacity);
  mask_ = capacity - 1;
  shift_ = 64 - bits;
  if (cleared) clear_slots(0, static_cast<int64_t>(capacity));
}

void CoordHashTable::clear_slots(int64_t begin, int64_t end) {
  std::fill(keys_ + begin, keys_ + end, kEmptyKey);
  std::fill(values_ + begin, values_ + end, -1);
}

int32_t CoordHashTable::insert(uint64_t key, int32_t value) {
  for (uint64_t i = slot_of(key);; i = (i + 1) & mask_) {
    uint64_t seen = __atomic_load_n(&keys_[i], __ATOMIC_ACQUIRE);
    if (seen == kEmptyKey) {
      uint64_t expected = kEmptyKey;
      if (__atomic_compare_exchange_n(&keys_[i], &expected, key, false, __ATOMIC_ACQ_REL,
                                      __ATOMIC_ACQUIRE)) {
        __atomic_store_n(&values_[i], value, __ATOMIC_RELEASE);
        return -1;
      }
      seen = expected;
    }
    if (seen == key) {
      // The winner of a concurrent insert stores its value right after its CAS.
      const int32_t v = __atomic_load_n(&values_[i], __ATOMIC_ACQUIRE);
      return v < 0 ? kPendingValue : v;
    }
  }
}

}  // namespace limoe::ops::hash
