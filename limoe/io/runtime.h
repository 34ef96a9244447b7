// Process-wide runtime setup and facts: thread ownership, which BLAS is loaded, library versions.
// Not for: per-op threading decisions (ops use at::parallel_for and never call BLAS inside it).
#pragma once

#include <string>

namespace limoe::io {

// Sets ATen's intra-op threads and OpenBLAS's own pthreads to `threads` (<= 0: all cores).
// Debian's LibTorch starts with 1 thread; OpenBLAS ignores at::set_num_threads.
void configure_threads(int threads);

// Real path of the library that provides sgemm_ (e.g. .../openblas-pthread/libblas.so.3).
std::string blas_library_path();

// True when that library is OpenBLAS (not the netlib reference BLAS).
bool blas_is_openblas();

// One line per fact: versions of limoe, liblimoe_ops, LibTorch, BLAS, threads.
std::string runtime_summary();

}  // namespace limoe::io
