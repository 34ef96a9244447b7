// Runs a function under a temporary process-wide setting and restores the previous one, even when
// the function throws: the ATen thread count, the tile kernels' instruction set. For tests and
// benches that compare settings; not for the ops themselves (they never change either).
#pragma once

#include <ATen/Parallel.h>

#include <string>
#include <utility>

#include "ops/cpu/tile_gemm.h"

namespace limoe::ops::cpu {

// Runs fn with `threads` ATen threads and restores the previous count.
template <typename Fn>
auto with_threads(int threads, Fn&& fn) {
  const int before = at::get_num_threads();
  at::set_num_threads(threads);
  struct Restore {
    int n;
    ~Restore() { at::set_num_threads(n); }
  } restore{before};
  return std::forward<Fn>(fn)();
}

// Runs fn with the tile kernels forced to `isa` (set_tile_isa) and restores the previous one.
template <typename Fn>
auto with_tile_isa(const std::string& isa, Fn&& fn) {
  struct Restore {
    std::string isa;
    ~Restore() { set_tile_isa(isa); }
  } restore{set_tile_isa(isa)};
  return std::forward<Fn>(fn)();
}

}  // namespace limoe::ops::cpu
