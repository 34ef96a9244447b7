// AVX-512 (F, BW, VL) tile kernels. This file alone is compiled with -mavx512f -mavx512bw
// -mavx512vl and includes no torch header, so no inline torch function is ever instantiated with
// AVX-512 code; tile_gemm.cc calls in here only when the CPU reports AVX-512 F/BW/VL.
//
// Same contract as the AVX2 and scalar kernels: every C element is one fused multiply-add chain
// in ascending p, started from its value in memory, so the three are bit-identical. Column tails
// use masked loads and stores of C (and, in the outer-product form, of the unpadded B rows);
// the lanes a mask switches off are never stored.
#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <type_traits>

#include "ops/cpu/tile_gemm.h"
#include "ops/cpu/tile_gemm_impl.h"

namespace limoe::ops::cpu::isa {
namespace {

template <typename T>
struct Vec;

template <>
struct Vec<float> {
  using R = __m512;
  using M = __mmask16;
  static constexpr int kWidth = 16;
  static R load(const float* p) { return _mm512_loadu_ps(p); }
  static R load(const float* p, M m) { return _mm512_maskz_loadu_ps(m, p); }
  static void store(float* p, R v, M m) { _mm512_mask_storeu_ps(p, m, v); }
  static R bcast(const float* p) { return _mm512_set1_ps(*p); }
  static R fma(R a, R b, R c) { return _mm512_fmadd_ps(a, b, c); }
  static M mask(int64_t n) { return static_cast<M>((1u << n) - 1u); }  // n in [1, 16]
};

template <>
struct Vec<double> {
  using R = __m512d;
  using M = __mmask8;
  static constexpr int kWidth = 8;
  static R load(const double* p) { return _mm512_loadu_pd(p); }
  static R load(const double* p, M m) { return _mm512_maskz_loadu_pd(m, p); }
  static void store(double* p, R v, M m) { _mm512_mask_storeu_pd(p, m, v); }
  static R bcast(const double* p) { return _mm512_set1_pd(*p); }
  static R fma(R a, R b, R c) { return _mm512_fmadd_pd(a, b, c); }
  static M mask(int64_t n) { return static_cast<M>((1u << n) - 1u); }  // n in [1, 8]
};

// Register tile of the packed form: MR rows x NV vectors (NV consecutive panels of packed B,
// one 64-byte vector each), accumulators live for the whole kdim loop. 32 zmm registers: the
// tile keeps MR * NV accumulators + NV B vectors + 1 broadcast.

template <typename T, int MR, int NV, bool kUnitStep>
inline void block(const T* const* a_rows, int64_t a_step, const T* panels, int64_t kdim,
                  T* const* c_rows, int64_t j, const typename Vec<T>::M (&m)[NV]) {
  using V = Vec<T>;
  using R = typename V::R;
  constexpr int W = V::kWidth;
  constexpr int64_t P = kPanel<T>;
  static_assert(P == W, "one panel is one zmm vector");
  const int64_t panel_stride = P * kdim;
  R acc[MR][NV];
  const T* ap[MR];
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r) {
    ap[r] = a_rows[r];
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) acc[r][v] = V::load(c_rows[r] + j + v * W, m[v]);
  }
  const T* bp = panels;
  for (int64_t p = 0; p < kdim; ++p) {
    R bv[NV];
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) bv[v] = V::load(bp + v * panel_stride);
    bp += P;
#pragma GCC unroll 16
    for (int r = 0; r < MR; ++r) {
      const R av = V::bcast(kUnitStep ? ap[r] + p : ap[r] + p * a_step);
#pragma GCC unroll 4
      for (int v = 0; v < NV; ++v) acc[r][v] = V::fma(av, bv[v], acc[r][v]);
    }
  }
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) V::store(c_rows[r] + j + v * W, acc[r][v], m[v]);
}

// rows in [1, MR]: the block with exactly that many rows.
template <typename T, int MR, int NV, bool kUnitStep>
inline void block_rows(int rows, const T* const* a_rows, int64_t a_step, const T* panels,
                       int64_t kdim, T* const* c_rows, int64_t j,
                       const typename Vec<T>::M (&m)[NV]) {
  with_row_count<MR>(rows, [&](auto mr) {
    block<T, decltype(mr)::value, NV, kUnitStep>(a_rows, a_step, panels, kdim, c_rows, j, m);
  });
}

template <typename T, int TR, int NV, bool kUnitStep>
void column_block(int64_t rows, const T* const* a_rows, int64_t a_step, const T* panels,
                  int64_t kdim, T* const* c_rows, int64_t j, int64_t width) {
  using V = Vec<T>;
  constexpr int W = V::kWidth;
  typename V::M m[NV];
  for (int v = 0; v < NV; ++v) m[v] = V::mask(std::clamp<int64_t>(width - v * W, 1, W));
  for (int64_t r = 0; r < rows; r += TR)
    block_rows<T, TR, NV, kUnitStep>(static_cast<int>(std::min<int64_t>(TR, rows - r)),
                                        a_rows + r, a_step, panels, kdim, c_rows + r, j, m);
}

// Column blocks of TV panels outermost: their panels (kdim x 64 bytes each, contiguous)
// serve every row tile (TR rows) of the call from L1. The last block has 1..TV vectors, its last one
// masked to the columns that exist.
template <typename T, int TR, int TV, bool kUnitStep>
void gemm_rows(int64_t rows, const T* const* a_rows, int64_t a_step, const T* packed_b,
               int64_t kdim, T* const* c_rows, int64_t ncols) {
  constexpr int W = Vec<T>::kWidth;
  for (int64_t j0 = 0; j0 < ncols; j0 += TV * W) {
    const T* panels = packed_b + (j0 / W) * W * kdim;
    const int64_t width = std::min<int64_t>(TV * W, ncols - j0);
    const int64_t nv = (width + W - 1) / W;
    auto run = [&](auto nv_c) {
      column_block<T, TR, decltype(nv_c)::value, kUnitStep>(rows, a_rows, a_step, panels,
                                                               kdim, c_rows, j0, width);
    };
    if (nv == TV) {
      run(std::integral_constant<int, TV>());
    } else if (nv == 1) {
      run(std::integral_constant<int, 1>());
    } else if (nv == 2) {
      if constexpr (TV > 2) run(std::integral_constant<int, 2>());
    } else if (nv == 3) {
      if constexpr (TV > 3) run(std::integral_constant<int, 3>());
    }
  }
}

template <typename T, int MR, int NV>
void tile_fma_shape(int64_t rows, const T* const* a_rows, int64_t a_step, const T* packed_b,
                    int64_t kdim, T* const* c_rows, int64_t ncols) {
  if (a_step == 1)
    gemm_rows<T, MR, NV, true>(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
  else
    gemm_rows<T, MR, NV, false>(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
}

// The tile shapes, chosen by measurement on Zen 5 (limoe_bench_ops, docs/benchmarks.md "AVX-512
// and BF16"): 12 rows x 2 vectors (32 floats) for both forms; 8x2, 10x2, 14x2, 6x4 and 8x3 were
// no faster, and 6x4 / 8x3 waste vectors at C = 32.
constexpr int kRows = 12, kVecs = 2;
constexpr int kOuterRows = 12, kOuterVecs = 2;

template <typename T>
void tile_fma_512(int64_t rows, const T* const* a_rows, int64_t a_step, const T* packed_b,
                  int64_t kdim, T* const* c_rows, int64_t ncols) {
  tile_fma_shape<T, kRows, kVecs>(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
}

// Outer-product form: MR rows (a_ptrs[p][r0 .. r0+MR)) x NV vectors (b_ptrs[p][j ..]). kTail:
// the last vector is masked (B rows are not padded, so the load must not read past them).

template <typename T, int MR, int NV, bool kTail>
inline void outer_block(int64_t r0, int64_t j, int64_t kdim, const T* const* a_ptrs,
                        const T* const* b_ptrs, T* const* c_rows,
                        const typename Vec<T>::M (&m)[NV]) {
  using V = Vec<T>;
  using R = typename V::R;
  constexpr int W = V::kWidth;
  R acc[MR][NV];
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) acc[r][v] = V::load(c_rows[r0 + r] + j + v * W, m[v]);
  for (int64_t p = 0; p < kdim; ++p) {
    const T* a = a_ptrs[p] + r0;
    const T* b = b_ptrs[p] + j;
    R bv[NV];
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v)
      bv[v] = (kTail && v == NV - 1) ? V::load(b + v * W, m[v]) : V::load(b + v * W);
#pragma GCC unroll 16
    for (int r = 0; r < MR; ++r) {
      const R av = V::bcast(a + r);
#pragma GCC unroll 4
      for (int v = 0; v < NV; ++v) acc[r][v] = V::fma(av, bv[v], acc[r][v]);
    }
  }
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) V::store(c_rows[r0 + r] + j + v * W, acc[r][v], m[v]);
}

template <typename T, int MR, int NV, bool kTail>
inline void outer_rows(int rows, int64_t r0, int64_t j, int64_t kdim, const T* const* a_ptrs,
                       const T* const* b_ptrs, T* const* c_rows,
                       const typename Vec<T>::M (&m)[NV]) {
  with_row_count<MR>(rows, [&](auto mr) {
    outer_block<T, decltype(mr)::value, NV, kTail>(r0, j, kdim, a_ptrs, b_ptrs, c_rows, m);
  });
}

template <typename T, int TR, int NV, bool kTail>
void outer_columns(int64_t rows, int64_t j, int64_t width, int64_t kdim, const T* const* a_ptrs,
                   const T* const* b_ptrs, T* const* c_rows) {
  using V = Vec<T>;
  constexpr int W = V::kWidth;
  typename V::M m[NV];
  for (int v = 0; v < NV; ++v) m[v] = V::mask(std::clamp<int64_t>(width - v * W, 1, W));
  for (int64_t r = 0; r < rows; r += TR)
    outer_rows<T, TR, NV, kTail>(static_cast<int>(std::min<int64_t>(TR, rows - r)),
                                         r, j, kdim, a_ptrs, b_ptrs, c_rows, m);
}

template <typename T, int MR, int NV>
void outer_shape(int64_t rows, int64_t ncols, int64_t kdim, const T* const* a_ptrs,
                 const T* const* b_ptrs, T* const* c_rows) {
  constexpr int W = Vec<T>::kWidth;
  int64_t j = 0;
  for (; j + NV * W <= ncols; j += NV * W)
    outer_columns<T, MR, NV, false>(rows, j, NV * W, kdim, a_ptrs, b_ptrs, c_rows);
  const int64_t rest = ncols - j;
  if (rest == 0) return;
  const int64_t nv = (rest + W - 1) / W;
  const bool tail = rest % W != 0;
  auto run = [&](auto nv_c, auto tail_c) {
    outer_columns<T, MR, decltype(nv_c)::value, decltype(tail_c)::value>(rows, j, rest, kdim,
                                                                          a_ptrs, b_ptrs, c_rows);
  };
  using F = std::false_type;
  using Tr = std::true_type;
  switch (nv) {
    case 1: tail ? run(std::integral_constant<int, 1>(), Tr()) : run(std::integral_constant<int, 1>(), F()); break;
    case 2: tail ? run(std::integral_constant<int, 2>(), Tr()) : run(std::integral_constant<int, 2>(), F()); break;
    case 3: tail ? run(std::integral_constant<int, 3>(), Tr()) : run(std::integral_constant<int, 3>(), F()); break;
    default: break;
  }
}

template <typename T>
void outer_all(int64_t rows, int64_t ncols, int64_t kdim, const T* const* a_ptrs,
               const T* const* b_ptrs, T* const* c_rows) {
  outer_shape<T, kOuterRows, kOuterVecs>(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows);
}

}  // namespace

void tile_fma_avx512(int64_t rows, const float* const* a_rows, int64_t a_step,
                     const float* packed_b, int64_t kdim, float* const* c_rows, int64_t ncols) {
  tile_fma_512(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
}
void tile_fma_avx512(int64_t rows, const double* const* a_rows, int64_t a_step,
                     const double* packed_b, int64_t kdim, double* const* c_rows,
                     int64_t ncols) {
  tile_fma_512(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
}

void tile_fma_outer_avx512(int64_t rows, int64_t ncols, int64_t kdim, const float* const* a_ptrs,
                           const float* const* b_ptrs, float* const* c_rows) {
  outer_all(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows);
}
void tile_fma_outer_avx512(int64_t rows, int64_t ncols, int64_t kdim,
                           const double* const* a_ptrs, const double* const* b_ptrs,
                           double* const* c_rows) {
  outer_all(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows);
}

}  // namespace limoe::ops::cpu::isa
