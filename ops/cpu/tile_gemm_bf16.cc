// AVX-512 BF16 tile kernel of tile_dot_bf16 (inference): bf16 A rows and packed bf16 B pairs,
// fp32 accumulators, vdpbf16ps. This file alone is compiled with -mavx512f -mavx512bw
// -mavx512vl -mavx512bf16 and includes no torch header; tile_gemm.cc calls in here only when the
// CPU reports AVX512_BF16 (and AVX-512 F/BW/VL) and the tile ISA in use is avx512.
#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "ops/cpu/tile_gemm.h"
#include "ops/cpu/tile_gemm_impl.h"

namespace limoe::ops::cpu::isa {
namespace {

constexpr int kRows = 12, kVecs = 2;  // as the fp32 AVX-512 kernel: 24 accumulators
constexpr int64_t kPairRow = 2 * kPanelBf16;  // uint16 values per pair row of a panel (64 bytes)

// One pair row q of NV panels into the MR x NV accumulators; `a_of(r)` broadcasts row r's pair.
template <int MR, int NV, typename A>
inline void pair_step(__m512 (&acc)[MR][NV], const uint16_t* bp, int64_t panel_stride,
                      const A& a_of) {
  __m512i bv[NV];
#pragma GCC unroll 4
  for (int v = 0; v < NV; ++v) bv[v] = _mm512_loadu_si512(bp + v * panel_stride);
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r) {
    const __m512i av = a_of(r);
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v)
      acc[r][v] = _mm512_dpbf16_ps(acc[r][v], (__m512bh)av, (__m512bh)bv[v]);
  }
}

template <int MR, int NV>
inline void block(const uint16_t* const* a_rows, const uint16_t* panels, int64_t kdim,
                  int64_t kq, float* const* c_rows, int64_t j, const __mmask16 (&m)[NV]) {
  const int64_t panel_stride = kPairRow * kq;
  __m512 acc[MR][NV];
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) acc[r][v] = _mm512_maskz_loadu_ps(m[v], c_rows[r] + j + v * 16);
  const int64_t full = kdim / 2;  // pairs with both halves in the row
  const uint16_t* bp = panels;
  for (int64_t q = 0; q < full; ++q, bp += kPairRow)
    pair_step<MR, NV>(acc, bp, panel_stride, [&](int r) {
      int32_t w;
      std::memcpy(&w, a_rows[r] + 2 * q, 4);
      return _mm512_set1_epi32(w);
    });
  // Odd kdim: the last value alone, zero in the upper half (never a read past the row).
  if (kdim % 2)
    pair_step<MR, NV>(acc, bp, panel_stride, [&](int r) {
      return _mm512_set1_epi32(static_cast<int32_t>(a_rows[r][kdim - 1]));
    });
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) _mm512_mask_storeu_ps(c_rows[r] + j + v * 16, m[v], acc[r][v]);
}

template <int MR, int NV>
inline void block_rows(int rows, const uint16_t* const* a_rows, const uint16_t* panels,
                       int64_t kdim, int64_t kq, float* const* c_rows, int64_t j,
                       const __mmask16 (&m)[NV]) {
  if constexpr (MR > 0) {
    if (rows == MR)
      block<MR, NV>(a_rows, panels, kdim, kq, c_rows, j, m);
    else
      block_rows<MR - 1, NV>(rows, a_rows, panels, kdim, kq, c_rows, j, m);
  }
}

template <int NV>
void column_block(int64_t rows, const uint16_t* const* a_rows, const uint16_t* panels,
                  int64_t kdim, float* const* c_rows, int64_t j, int64_t width) {
  __mmask16 m[NV];
  for (int v = 0; v < NV; ++v)
    m[v] = static_cast<__mmask16>((1u << std::clamp<int64_t>(width - v * 16, 1, 16)) - 1u);
  const int64_t kq = (kdim + 1) / 2;
  for (int64_t r = 0; r < rows; r += kRows)
    block_rows<kRows, NV>(static_cast<int>(std::min<int64_t>(kRows, rows - r)), a_rows + r,
                          panels, kdim, kq, c_rows + r, j, m);
}

}  // namespace

void tile_dot_bf16_avx512(int64_t rows, const uint16_t* const* a_rows,
                          const uint16_t* packed_b, int64_t kdim, float* const* c_rows,
                          int64_t ncols) {
  static_assert(kVecs == 2, "the column split below assumes two-vector blocks");
  const int64_t kq = (kdim + 1) / 2;
  for (int64_t j0 = 0; j0 < ncols; j0 += kVecs * 16) {
    const uint16_t* panels = packed_b + (j0 / 16) * kPairRow * kq;
    const int64_t width = std::min<int64_t>(kVecs * 16, ncols - j0);
    if (width > 16)
      column_block<2>(rows, a_rows, panels, kdim, c_rows, j0, width);
    else
      column_block<1>(rows, a_rows, panels, kdim, c_rows, j0, width);
  }
}

void round_to_bf16_avx512(const float* src, uint16_t* dst, int64_t n) {
  int64_t i = 0;
  for (; i + 16 <= n; i += 16)
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + i),
                        (__m256i)_mm512_cvtneps_pbh(_mm512_loadu_ps(src + i)));
  if (i < n) {
    const __mmask16 m = static_cast<__mmask16>((1u << (n - i)) - 1u);
    const __m256i h = (__m256i)_mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, src + i));
    _mm256_mask_storeu_epi16(dst + i, m, h);
  }
}

}  // namespace limoe::ops::cpu::isa
