// Packed 64-bit voxel keys (batch + three coordinates) and our own open-addressing hash table on
// them; the kernel maps, voxelize and devoxelize look coordinates up here. Not for: tensors (this
// folder is plain C++ with no torch), nor for general key types.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::ops::hash {

// Key layout, most significant first: 1 reserved zero bit | batch (12 bits) | x | y | z (17 bits
// each, stored as value - kCoordMin). Numeric key order is lexicographic (b, x, y, z) order, so
// sorting keys sorts voxels; the zero top bit keeps every key below kEmptyKey.
constexpr int kCoordBits = 17;
constexpr int kBatchBits = 12;
constexpr int64_t kCoordMin = -(int64_t{1} << (kCoordBits - 1));     // -65536
constexpr int64_t kCoordMax = (int64_t{1} << (kCoordBits - 1)) - 1;   //  65535
constexpr int64_t kBatchMax = (int64_t{1} << kBatchBits) - 1;         //   4095
constexpr uint64_t kEmptyKey = ~uint64_t{0};

inline bool coord_fits(int64_t v) { return v >= kCoordMin && v <= kCoordMax; }
inline bool batch_fits(int64_t b) { return b >= 0 && b <= kBatchMax; }

// Packs a voxel; the caller guarantees batch_fits(b) and coord_fits(x|y|z).
inline uint64_t pack(int64_t b, int64_t x, int64_t y, int64_t z) {
  constexpr uint64_t kMask = (uint64_t{1} << kCoordBits) - 1;
  return (static_cast<uint64_t>(b) << (3 * kCoordBits)) |
         ((static_cast<uint64_t>(x - kCoordMin) & kMask) << (2 * kCoordBits)) |
         ((static_cast<uint64_t>(y - kCoordMin) & kMask) << kCoordBits) |
         (static_cast<uint64_t>(z - kCoordMin) & kMask);
}

// Inverse of pack() for one field: 0 = batch, 1 = x, 2 = y, 3 = z.
inline int64_t unpack(uint64_t key, int field) {
  constexpr uint64_t kMask = (uint64_t{1} << kCoordBits) - 1;
  if (field == 0) return static_cast<int64_t>(key >> (3 * kCoordBits));
  const int shift = (3 - field) * kCoordBits;
  return static_cast<int64_t>((key >> shift) & kMask) + kCoordMin;
}

// "x = 70000 is outside [-65536, 65535]"-style text for a value that does not fit its field
// (field 0 = batch, 1..3 = x, y, z); the ops prefix it with the argument name and row.
std::string describe_unpackable(int field, int64_t value);

// Open addressing with linear probing over a power-of-two table (load factor <= 1/2). The slot
// of a key hashes (batch, x, y) and adds z, so the voxels of one vertical column sit in adjacent
// slots: the 3 z-neighbours of a kernel lookup share cache lines. Keys and values live in
// separate arrays: most kernel-map lookups miss (only ~10% of the K^3 candidates of a LiDAR
// voxel exist), and a miss then scans 8 keys per cache line without touching the values. Values
// are row indices (int32: maps hold < 2^31 rows).
class CoordHashTable {
 public:
  // Raw storage for a table of `capacity_for(expected)` slots.
  static size_t storage_bytes(int64_t expected);

  CoordHashTable() = default;
  // Room for `expected` distinct keys. `storage`, when given, holds storage_bytes(expected)
  // bytes (64-byte aligned) that the caller keeps between calls (fresh pages are slow to fault
  // in on these VMs); else the table owns its memory. With cleared = false the slots are left
  // as they are and the caller must clear_slots() every range of [0, capacity()) before use
  // (so that a threaded caller can clear in parallel).
  explicit CoordHashTable(int64_t expected, void* storage = nullptr, bool cleared = true);

  // Marks slots [begin, end) free. Disjoint ranges may be cleared from several threads.
  void clear_slots(int64_t begin, int64_t end);
  CoordHashTable(const CoordHashTable&) = delete;
  CoordHashTable& operator=(const CoordHashTable&) = delete;

  static int64_t capacity_for(int64_t expected);

  // Inserts key -> value unless the key is present. Returns -1 when inserted, else the value
  // already stored. Safe to call from several threads at once (a compare-and-swap claims the
  // slot); find() must not run concurrently with inserts. When two threads insert the same key
  // at once, the loser may see kPendingValue instead of the winner's value.
  int32_t insert(uint64_t key, int32_t value);

  // Overwrites the value of a present key (returns false if absent). Distinct keys may be
  // assigned from several threads at once.
  bool assign(uint64_t key, int32_t value) {
    for (uint64_t i = slot_of(key);; i = (i + 1) & mask_) {
      if (keys_[i] == key) {
        values_[i] = value;
        return true;
      }
      if (keys_[i] == kEmptyKey) return false;
    }
  }

  // Value stored for key, or -1.
  int32_t find(uint64_t key) const {
    for (uint64_t i = slot_of(key);; i = (i + 1) & mask_) {
      const uint64_t k = keys_[i];
      if (k == key) return values_[i];
      if (k == kEmptyKey) return -1;
    }
  }

  // Batched lookups: prefetch() the home slots of many keys first, then find() them, so that
  // their cache misses overlap instead of waiting one after another behind each probe's branch.
  void prefetch(uint64_t key) const { __builtin_prefetch(&keys_[slot_of(key)]); }

  int64_t capacity() const { return static_cast<int64_t>(mask_ + 1); }
  // Key of slot i (kEmptyKey when free), for walking all keys.
  uint64_t key_at(int64_t i) const { return keys_[i]; }

  static constexpr int32_t kPendingValue = -2;

 private:
  uint64_t slot_of(uint64_t key) const {
    // Fibonacci hashing of the (batch, x, y) part; z added afterwards keeps columns contiguous.
    const uint64_t column = key >> kCoordBits;
    const uint64_t z = key & ((uint64_t{1} << kCoordBits) - 1);
    return (((column * 0x9E3779B97F4A7C15ull) >> shift_) + z) & mask_;
  }

  std::vector<uint64_t> own_;
  uint64_t* keys_ = nullptr;
  int32_t* values_ = nullptr;
  uint64_t mask_ = 0;
  int shift_ = 63;
};

}  // namespace limoe::ops::hash
