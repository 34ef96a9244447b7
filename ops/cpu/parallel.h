// Dynamic scheduling on top of at::parallel_for: threads pull work items from a shared counter,
// so a thread that the OS deschedules (a shared machine) does not leave the others idle at the
// end, as a static split would. Not for: work whose result depends on which thread runs an item
// (every item must write only its own outputs, so results stay bit-identical).
#pragma once

#include <ATen/Parallel.h>

#include <algorithm>
#include <atomic>
#include <cstdint>

namespace limoe::ops::detail {

// Calls fn(i) once for every i in [0, n), in parallel, items handed out in ascending order.
template <typename Fn>
void parallel_items(int64_t n, const Fn& fn) {
  if (n <= 0) return;
  const int64_t threads = std::min<int64_t>(at::get_num_threads(), n);
  if (threads <= 1 || at::in_parallel_region()) {
    for (int64_t i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<int64_t> next{0};
  at::parallel_for(0, threads, 1, [&](int64_t, int64_t) {
    for (int64_t i = next.fetch_add(1, std::memory_order_relaxed); i < n;
         i = next.fetch_add(1, std::memory_order_relaxed))
      fn(i);
  });
}

}  // namespace limoe::ops::detail
