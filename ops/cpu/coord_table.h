// Filling the coordinate hash table from an [M, 4] int32 coordinate tensor, in parallel, with a
// clear error for repeated voxels. Not for: the table itself (ops/hash/coord_hash.h).
#pragma once

#include <cstdint>

#include "ops/hash/coord_hash.h"

namespace limoe::ops::detail {

// Clears every slot of a table constructed with cleared = false, in parallel.
void clear_parallel(hash::CoordHashTable& table);

// Inserts row r of coords (range-checked by the caller) as key -> r. A voxel present twice is an
// error naming op, argument, the voxel and the lowest repeating row.
void fill_coord_table(hash::CoordHashTable& table, const int32_t* coords, int64_t m,
                      const char* op, const char* name);

}  // namespace limoe::ops::detail
