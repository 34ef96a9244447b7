// What every LiMoE-cpp executable does first thing in main(): idle OpenMP threads sleep instead
// of spin (openmp_wait.h), and freed memory is kept for reuse instead of going back to the
// kernel. Not for: thread counts (runtime.h).
#pragma once

#include <malloc.h>

#include <cstdlib>

#include "limoe/io/openmp_wait.h"

namespace limoe::io {

// Why: glibc serves every block above its mmap threshold (at most 32 MiB) with a fresh mmap and
// unmaps it on free, so each forward pass of a paper-size net faults in its large activations
// page by page again (on these VMs ~10 % of FRNet's SemanticKITTI forward was page faults and
// page clearing; docs/benchmarks.md). With mmap off and trimming off, freed blocks stay in the
// heap and the next scan reuses them; the cost is that the peak stays resident (a few hundred
// MiB more at paper size). LIMOE_KEEP_MALLOC=1 keeps glibc's defaults.
inline void keep_freed_memory() {
  if (std::getenv("LIMOE_KEEP_MALLOC") != nullptr) return;
  mallopt(M_MMAP_MAX, 0);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);  // the largest the int argument allows
}

inline void prepare_process(char** argv) {
  ensure_passive_openmp_wait(argv);
  keep_freed_memory();
}

}  // namespace limoe::io
