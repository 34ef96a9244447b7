// The fp32 rate floors benches compare against: this CPU's real dense fp32 GEMM rate, measured
// with our own packed register-tile kernel (ops/cpu/tile_gemm.h, the widest ISA the CPU has), and
// torch::mm_out's rate on the same problem (OpenBLAS, limited to AVX2 by OPENBLAS_CORETYPE=Haswell
// in this environment). Not for: correctness (bench only; it never fails on time).
#pragma once

#include <cstdint>
#include <string>

namespace limoe::bench {

struct DenseRate {
  double gflops_2t = 0;   // wall clock, 2 ATen threads (ours) / OpenBLAS's own threads (mm_out)
  double gflops_1t = 0;   // thread CPU time, 1 thread (OpenBLAS set to 1 thread too for mm_out)
  std::string what;       // e.g. "tile_fma avx512 8192x256x256"
};

// C[m, n] = A[m, k] B[k, n], contiguous, B packed once outside the timing; C zeroed and
// accumulated by tile_fma in blocks of rows, at::parallel_for over the blocks. Best of `reps`
// after a warm-up, at 2 threads (wall) and 1 thread (CPU time). Forces the widest ISA for the
// measurement and restores the previous one.
DenseRate tile_gemm_rate(int64_t m = 8192, int64_t k = 256, int64_t n = 256, int reps = 5);

// torch::mm_out on the same problem (preallocated output), same two figures.
DenseRate mm_out_rate(int64_t m = 8192, int64_t k = 256, int64_t n = 256, int reps = 5);

}  // namespace limoe::bench
