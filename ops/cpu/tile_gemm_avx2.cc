// AVX2 + FMA tile kernels (this file alone is compiled with -mavx2 -mfma and includes no torch
// header, so no inline torch function is ever instantiated with AVX2 code; tile_gemm.cc calls in
// here only when the CPU reports both features).
#include <immintrin.h>

#include <algorithm>
#include <cmath>

#include "ops/cpu/tile_gemm.h"
#include "ops/cpu/tile_gemm_impl.h"

namespace limoe::ops::cpu::isa {
namespace {

template <typename T>
struct Vec;

template <>
struct Vec<float> {
  using R = __m256;
  static constexpr int kWidth = 8;
  static R load(const float* p) { return _mm256_loadu_ps(p); }
  static void store(float* p, R v) { _mm256_storeu_ps(p, v); }
  static R bcast(const float* p) { return _mm256_broadcast_ss(p); }
  static R fma(R a, R b, R c) { return _mm256_fmadd_ps(a, b, c); }
};

template <>
struct Vec<double> {
  using R = __m256d;
  static constexpr int kWidth = 4;
  static R load(const double* p) { return _mm256_loadu_pd(p); }
  static void store(double* p, R v) { _mm256_storeu_pd(p, v); }
  static R bcast(const double* p) { return _mm256_broadcast_sd(p); }
  static R fma(R a, R b, R c) { return _mm256_fmadd_pd(a, b, c); }
};

// MR rows x NV vectors of one panel starting at column j of C; the accumulators stay in
// registers for the whole kdim loop (MR = 6, NV = 2: 12 + 2 + 1 of the 16 ymm registers). The
// unroll pragmas make GCC scalarise the accumulator array instead of spilling it every step.
template <typename T, int MR, int NV>
inline void block(const T* const* a_rows, int64_t a_step, const T* panel, int64_t kdim,
                  T* const* c_rows, int64_t j) {
  using V = Vec<T>;
  using R = typename V::R;
  constexpr int W = V::kWidth;
  constexpr int64_t P = kPanel<T>;
  R acc[MR][NV];
  const T* ap[MR];
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r) {
    ap[r] = a_rows[r];
#pragma GCC unroll 2
    for (int v = 0; v < NV; ++v) acc[r][v] = V::load(c_rows[r] + j + v * W);
  }
  const T* bp = panel;
  for (int64_t p = 0; p < kdim; ++p) {
    R bv[NV];
#pragma GCC unroll 2
    for (int v = 0; v < NV; ++v) bv[v] = V::load(bp + v * W);
    bp += P;
#pragma GCC unroll 8
    for (int r = 0; r < MR; ++r) {
      const R av = V::bcast(ap[r]);
      ap[r] += a_step;
#pragma GCC unroll 2
      for (int v = 0; v < NV; ++v) acc[r][v] = V::fma(av, bv[v], acc[r][v]);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 2
    for (int v = 0; v < NV; ++v) V::store(c_rows[r] + j + v * W, acc[r][v]);
}

template <typename T, int NV>
void block_rows(int rows, const T* const* a_rows, int64_t a_step, const T* panel, int64_t kdim,
                T* const* c_rows, int64_t j) {
  with_row_count<6>(rows, [&](auto mr) {
    block<T, decltype(mr)::value, NV>(a_rows, a_step, panel, kdim, c_rows, j);
  });
}

// Panels outermost: one panel (kdim x 64 bytes, contiguous) serves every row tile of the call.
template <typename T>
void gemm_rows(int64_t rows, const T* const* a_rows, int64_t a_step, const T* packed_b,
               int64_t kdim, T* const* c_rows, int64_t ncols) {
  constexpr int W = Vec<T>::kWidth;
  constexpr int64_t P = kPanel<T>;
  static_assert(P == 2 * W, "a panel is two vectors");
  for (int64_t j0 = 0; j0 < ncols; j0 += P) {
    const T* panel = packed_b + (j0 / P) * P * kdim;
    const int64_t w = std::min(P, ncols - j0);
    int64_t done = 0;
    if (w == P) {
      for (int64_t r = 0; r < rows; r += 6)
        block_rows<T, 2>(static_cast<int>(std::min<int64_t>(6, rows - r)), a_rows + r, a_step,
                         panel, kdim, c_rows + r, j0);
      done = P;
    } else if (w >= W) {
      for (int64_t r = 0; r < rows; r += 6)
        block_rows<T, 1>(static_cast<int>(std::min<int64_t>(6, rows - r)), a_rows + r, a_step,
                         panel, kdim, c_rows + r, j0);
      done = W;
    }
    for (int64_t jj = done; jj < w; ++jj) {
      for (int64_t r = 0; r < rows; ++r) {
        T acc = c_rows[r][j0 + jj];
        const T* a = a_rows[r];
        for (int64_t p = 0; p < kdim; ++p) acc = std::fma(a[p * a_step], panel[p * P + jj], acc);
        c_rows[r][j0 + jj] = acc;
      }
    }
  }
}

// Outer-product form: MR rows (a_ptrs[p][r0 .. r0+MR)) x NV vectors (b_ptrs[p][j ..]).
template <typename T, int MR, int NV>
inline void outer_block(int64_t r0, int64_t j, int64_t kdim, const T* const* a_ptrs,
                        const T* const* b_ptrs, T* const* c_rows) {
  using V = Vec<T>;
  using R = typename V::R;
  constexpr int W = V::kWidth;
  R acc[MR][NV];
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 2
    for (int v = 0; v < NV; ++v) acc[r][v] = V::load(c_rows[r0 + r] + j + v * W);
  for (int64_t p = 0; p < kdim; ++p) {
    const T* a = a_ptrs[p] + r0;
    const T* b = b_ptrs[p] + j;
    R bv[NV];
#pragma GCC unroll 2
    for (int v = 0; v < NV; ++v) bv[v] = V::load(b + v * W);
#pragma GCC unroll 8
    for (int r = 0; r < MR; ++r) {
      const R av = V::bcast(a + r);
#pragma GCC unroll 2
      for (int v = 0; v < NV; ++v) acc[r][v] = V::fma(av, bv[v], acc[r][v]);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 2
    for (int v = 0; v < NV; ++v) V::store(c_rows[r0 + r] + j + v * W, acc[r][v]);
}

template <typename T, int NV>
void outer_rows(int rows, int64_t r0, int64_t j, int64_t kdim, const T* const* a_ptrs,
                const T* const* b_ptrs, T* const* c_rows) {
  with_row_count<6>(rows, [&](auto mr) {
    outer_block<T, decltype(mr)::value, NV>(r0, j, kdim, a_ptrs, b_ptrs, c_rows);
  });
}

template <typename T>
void outer_all(int64_t rows, int64_t ncols, int64_t kdim, const T* const* a_ptrs,
               const T* const* b_ptrs, T* const* c_rows) {
  constexpr int W = Vec<T>::kWidth;
  int64_t j = 0;
  for (; j + 2 * W <= ncols; j += 2 * W)
    for (int64_t r = 0; r < rows; r += 6)
      outer_rows<T, 2>(static_cast<int>(std::min<int64_t>(6, rows - r)), r, j, kdim, a_ptrs,
                       b_ptrs, c_rows);
  for (; j + W <= ncols; j += W)
    for (int64_t r = 0; r < rows; r += 6)
      outer_rows<T, 1>(static_cast<int>(std::min<int64_t>(6, rows - r)), r, j, kdim, a_ptrs,
                       b_ptrs, c_rows);
  for (; j < ncols; ++j)
    for (int64_t r = 0; r < rows; ++r) {
      T acc = c_rows[r][j];
      for (int64_t p = 0; p < kdim; ++p) acc = std::fma(a_ptrs[p][r], b_ptrs[p][j], acc);
      c_rows[r][j] = acc;
    }
}

}  // namespace

void tile_fma_outer_avx2(int64_t rows, int64_t ncols, int64_t kdim, const float* const* a_ptrs,
                         const float* const* b_ptrs, float* const* c_rows) {
  outer_all(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows);
}

void tile_fma_outer_avx2(int64_t rows, int64_t ncols, int64_t kdim, const double* const* a_ptrs,
                         const double* const* b_ptrs, double* const* c_rows) {
  outer_all(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows);
}

void tile_fma_avx2(int64_t rows, const float* const* a_rows, int64_t a_step,
                   const float* packed_b, int64_t kdim, float* const* c_rows, int64_t ncols) {
  gemm_rows(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
}

void tile_fma_avx2(int64_t rows, const double* const* a_rows, int64_t a_step,
                   const double* packed_b, int64_t kdim, double* const* c_rows, int64_t ncols) {
  gemm_rows(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
}

}  // namespace limoe::ops::cpu::isa
