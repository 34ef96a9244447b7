// tile_fma(): picks the AVX2+FMA kernel when the CPU has it, else a scalar loop that computes
// the very same fused multiply-add chains (std::fma rounds once, like the vector instruction).
// Also the B packers, which are plain copies.
#include "ops/cpu/tile_gemm.h"

#include <algorithm>
#include <cmath>

#include "ops/cpu/tile_gemm_impl.h"

namespace limoe::ops::cpu {
namespace {

template <typename T>
void tile_fma_scalar(int64_t rows, const T* const* a_rows, int64_t a_step, const T* packed_b,
                     int64_t kdim, T* const* c_rows, int64_t ncols) {
  constexpr int64_t P = kPanel<T>;
  for (int64_t r = 0; r < rows; ++r) {
    T* c = c_rows[r];
    const T* a = a_rows[r];
    for (int64_t j = 0; j < ncols; ++j) {
      const T* b = packed_b + (j / P) * P * kdim + (j % P);
      T acc = c[j];
      for (int64_t p = 0; p < kdim; ++p) acc = std::fma(a[p * a_step], b[p * P], acc);
      c[j] = acc;
    }
  }
}

template <typename T>
void tile_fma_outer_scalar(int64_t rows, int64_t ncols, int64_t kdim, const T* const* a_ptrs,
                           const T* const* b_ptrs, T* const* c_rows) {
  for (int64_t r = 0; r < rows; ++r)
    for (int64_t j = 0; j < ncols; ++j) {
      T acc = c_rows[r][j];
      for (int64_t p = 0; p < kdim; ++p) acc = std::fma(a_ptrs[p][r], b_ptrs[p][j], acc);
      c_rows[r][j] = acc;
    }
}

// B(p, j) = get(p, j); zero padding after the last column.
template <typename T, typename Get>
void pack_panels(int64_t kdim, int64_t ncols, T* packed, Get get) {
  constexpr int64_t P = kPanel<T>;
  for (int64_t j0 = 0; j0 < ncols; j0 += P) {
    const int64_t w = std::min(P, ncols - j0);
    for (int64_t p = 0; p < kdim; ++p) {
      T* dst = packed + p * P;
      for (int64_t j = 0; j < w; ++j) dst[j] = get(p, j0 + j);
      for (int64_t j = w; j < P; ++j) dst[j] = T(0);
    }
    packed += P * kdim;
  }
}

bool cpu_has_avx2_fma() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}

const bool kUseAvx2 = cpu_has_avx2_fma();

template <typename T>
void tile_fma_any(int64_t rows, const T* const* a_rows, int64_t a_step, const T* packed_b,
                  int64_t kdim, T* const* c_rows, int64_t ncols) {
  if (rows <= 0 || ncols <= 0) return;
  if (kUseAvx2)
    detail::tile_fma_avx2(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
  else
    tile_fma_scalar(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
}

template <typename T>
void tile_fma_outer_any(int64_t rows, int64_t ncols, int64_t kdim, const T* const* a_ptrs,
                        const T* const* b_ptrs, T* const* c_rows) {
  if (rows <= 0 || ncols <= 0) return;
  if (kUseAvx2)
    detail::tile_fma_outer_avx2(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows);
  else
    tile_fma_outer_scalar(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows);
}

}  // namespace

void tile_fma_outer(int64_t rows, int64_t ncols, int64_t kdim, const float* const* a_ptrs,
                    const float* const* b_ptrs, float* const* c_rows) {
  tile_fma_outer_any(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows);
}
void tile_fma_outer(int64_t rows, int64_t ncols, int64_t kdim, const double* const* a_ptrs,
                    const double* const* b_ptrs, double* const* c_rows) {
  tile_fma_outer_any(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows);
}

void pack_b(const float* b, int64_t ldb, int64_t kdim, int64_t ncols, float* packed) {
  pack_panels<float>(kdim, ncols, packed, [&](int64_t p, int64_t j) { return b[p * ldb + j]; });
}
void pack_b(const double* b, int64_t ldb, int64_t kdim, int64_t ncols, double* packed) {
  pack_panels<double>(kdim, ncols, packed, [&](int64_t p, int64_t j) { return b[p * ldb + j]; });
}
void pack_b_transposed(const float* b, int64_t ldb, int64_t kdim, int64_t ncols, float* packed) {
  pack_panels<float>(kdim, ncols, packed, [&](int64_t p, int64_t j) { return b[j * ldb + p]; });
}
void pack_b_transposed(const double* b, int64_t ldb, int64_t kdim, int64_t ncols,
                       double* packed) {
  pack_panels<double>(kdim, ncols, packed, [&](int64_t p, int64_t j) { return b[j * ldb + p]; });
}

void tile_fma(int64_t rows, const float* const* a_rows, int64_t a_step, const float* packed_b,
              int64_t kdim, float* const* c_rows, int64_t ncols) {
  tile_fma_any(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
}
void tile_fma(int64_t rows, const double* const* a_rows, int64_t a_step, const double* packed_b,
              int64_t kdim, double* const* c_rows, int64_t ncols) {
  tile_fma_any(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
}

const char* tile_fma_isa() { return kUseAvx2 ? "avx2" : "scalar"; }

}  // namespace limoe::ops::cpu
