// Internal to tile_gemm*.cc: signatures of the per-ISA tile kernels. Not for: other callers (use
// tile_gemm.h).
#pragma once

#include <cstdint>
#include <type_traits>
#include <utility>

namespace limoe::ops::cpu::isa {

// Calls f(std::integral_constant<int, rows>()) for rows in [1, MaxRows]: a tile's row count as the
// compile-time constant its register block is instantiated for (nothing for rows outside). Runs
// once per tile, outside the kdim loop.
template <int MaxRows, typename F>
inline void with_row_count(int rows, F&& f) {
  if constexpr (MaxRows > 0) {
    if (rows == MaxRows)
      f(std::integral_constant<int, MaxRows>());
    else
      with_row_count<MaxRows - 1>(rows, std::forward<F>(f));
  }
}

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
