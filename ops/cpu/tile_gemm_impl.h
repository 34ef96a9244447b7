// Internal to tile_gemm*.cc: signatures of the per-ISA tile kernels. Not for: other callers (use
// tile_gemm.h).
#pragma once

#include <cstdint>

namespace limoe::ops::cpu::isa {

void tile_fma_avx2(int64_t rows, const float* const* a_rows, int64_t a_step,
                   const float* packed_b, int64_t kdim, float* const* c_rows, int64_t ncols);
void tile_fma_avx2(int64_t rows, const double* const* a_rows, int64_t a_step,
                   const double* packed_b, int64_t kdim, double* const* c_rows, int64_t ncols);

void tile_fma_outer_avx2(int64_t rows, int64_t ncols, int64_t kdim, const float* const* a_ptrs,
                         const float* const* b_ptrs, float* const* c_rows);
void tile_fma_outer_avx2(int64_t rows, int64_t ncols, int64_t kdim, const double* const* a_ptrs,
                         const double* const* b_ptrs, double* const* c_rows);

void tile_fma_avx512(int64_t rows, const float* const* a_rows, int64_t a_step,
                     const float* packed_b, int64_t kdim, float* const* c_rows, int64_t ncols);
void tile_fma_avx512(int64_t rows, const double* const* a_rows, int64_t a_step,
                     const double* packed_b, int64_t kdim, double* const* c_rows, int64_t ncols);

void tile_fma_outer_avx512(int64_t rows, int64_t ncols, int64_t kdim, const float* const* a_ptrs,
                           const float* const* b_ptrs, float* const* c_rows);
void tile_fma_outer_avx512(int64_t rows, int64_t ncols, int64_t kdim,
                           const double* const* a_ptrs, const double* const* b_ptrs,
                           double* const* c_rows);

// tile_dot_bf16 with vdpbf16ps (tile_gemm_bf16.cc, AVX512_BF16).
void tile_dot_bf16_avx512(int64_t rows, const uint16_t* const* a_rows,
                          const uint16_t* packed_b, int64_t kdim, float* const* c_rows,
                          int64_t ncols);
// round_to_bf16 with vcvtneps2bf16.
void round_to_bf16_avx512(const float* src, uint16_t* dst, int64_t n);

}  // namespace limoe::ops::cpu::isa
