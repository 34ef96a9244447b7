// Filling the coordinate hash table from an [M, 4] int32 coordinate tensor, in parallel, with a
// clear error for repeated voxels. Not for: the table itself (ops/hash/coord_hash.h).
#pragma once

#include <ATen/Parallel.h>

#include <algorithm>
#include <cstdint>

#include "ops/hash/coord_hash.h"

namespace limoe::ops::detail {

// For every row r < m, in parallel: insert(key_of(r), r), where insert calls table.insert. Rows go in
// groups of 16 whose keys are hashed and their home slots prefetched before any insert probes (the
// misses of a group overlap). The table must be large enough for every key.
template <typename KeyOf, typename Insert>
void insert_rows_grouped(hash::CoordHashTable& table, int64_t m, KeyOf&& key_of, Insert&& insert) {
  at::parallel_for(0, m, 4096, [&](int64_t begin, int64_t end) {
    constexpr int64_t kGroup = 16;
    uint64_t keys[kGroup];
    for (int64_t r0 = begin; r0 < end; r0 += kGroup) {
      const int64_t n = std::min(kGroup, end - r0);
      for (int64_t i = 0; i < n; ++i) {
        keys[i] = key_of(r0 + i);
        table.prefetch(keys[i]);
      }
      for (int64_t i = 0; i < n; ++i) insert(keys[i], r0 + i);
    }
  });
}

// Clears every slot of a table constructed with cleared = false, in parallel.
void clear_parallel(hash::CoordHashTable& table);

// Inserts row r of coords (range-checked by the caller) as key -> r. A voxel present twice is an
// error naming op, argument, the voxel and the lowest repeating row.
void fill_coord_table(hash::CoordHashTable& table, const int32_t* coords, int64_t m,
                      const char* op, const char* name);

}  // namespace limoe::ops::detail
