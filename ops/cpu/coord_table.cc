// Filling the coordinate hash table (see coord_table.h).
#include "ops/cpu/coord_table.h"

#include <ATen/Parallel.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <atomic>

namespace limoe::ops::detail {

void clear_parallel(hash::CoordHashTable& table) {
  at::parallel_for(0, table.capacity(), 1 << 16, [&](int64_t begin, int64_t end) {
    table.clear_slots(begin, end);
  });
}

void fill_coord_table(hash::CoordHashTable& table, const int32_t* c, int64_t m, const char* op,
                      const char* name) {
  // Which of two equal rows wins the slot depends on timing, so duplicates are collected and
  // the lowest row that repeats an earlier one is reported after a sequential re-check.
  std::atomic<bool> duplicate{false};
  insert_rows_grouped(
      table, m,
      [&](int64_t r) {
        const int32_t* q = c + 4 * r;
        return hash::pack(q[0], q[1], q[2], q[3]);
      },
      [&](uint64_t key, int64_t r) {
        if (table.insert(key, static_cast<int32_t>(r)) != -1) duplicate.store(true, std::memory_order_relaxed);
      });
  if (!duplicate.load()) return;
  hash::CoordHashTable seen(m);
  for (int64_t r = 0; r < m; ++r) {
    const int32_t* q = c + 4 * r;
    const int32_t first = seen.insert(hash::pack(q[0], q[1], q[2], q[3]), static_cast<int32_t>(r));
    TORCH_CHECK(first == -1, op, ": ", name, " holds voxel (", q[0], ", ", q[1], ", ", q[2], ", ",
                q[3], ") twice (rows ", first, " and ", r, "); coordinates must be unique");
  }
}

}  // namespace limoe::ops::detail
