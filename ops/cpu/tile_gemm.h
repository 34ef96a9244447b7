// The register-tile GEMM under sparse convolution: C rows += A rows x B where rows of A and C are
// reached through pointers, so the gather and the scatter happen inside the GEMM. Not for: dense
// matrix products in the networks (torch::mm; bench/peak_rate.cc runs one densely only to
// measure the CPU's fp32 peak) nor anything that needs torch (plain C++).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace limoe::ops::cpu {

// B is handed to tile_fma() packed: columns cut into panels of kPanel<T> (one 64-byte cache line
// per row of a panel), each panel stored as [kdim][kPanel] with zero padding after the last
// column. A panel is then contiguous, so it stays in L1 whatever the row stride of the original
// matrix (an unpacked 128-column float B maps every panel row to the same 8 cache sets).
template <typename T>
constexpr int64_t kPanel = 64 / static_cast<int64_t>(sizeof(T));

template <typename T>
constexpr int64_t packed_b_size(int64_t kdim, int64_t ncols) {
  return (ncols + kPanel<T> - 1) / kPanel<T> * kPanel<T> * kdim;
}

// Packs B(p, j) = b[p * ldb + j] (p < kdim, j < ncols) into `packed` (packed_b_size elements).
void pack_b(const float* b, int64_t ldb, int64_t kdim, int64_t ncols, float* packed);
void pack_b(const double* b, int64_t ldb, int64_t kdim, int64_t ncols, double* packed);
// Same for the transpose: B(p, j) = b[j * ldb + p].
void pack_b_transposed(const float* b, int64_t ldb, int64_t kdim, int64_t ncols, float* packed);
void pack_b_transposed(const double* b, int64_t ldb, int64_t kdim, int64_t ncols,
                       double* packed);

// For r < rows, j < ncols and p = 0, 1, ..., kdim-1 in this order:
//   C(r, j) = fma(A(r, p), B(p, j), C(r, j)),
// with A(r, p) = a_rows[r][p * a_step], B packed by pack_b*, C(r, j) = c_rows[r][j].
// Every element is one fused multiply-add chain in ascending p, whatever the vector width or the
// tile a row falls in, so results do not depend on how callers split rows across threads.
// The C rows must not alias each other.
void tile_fma(int64_t rows, const float* const* a_rows, int64_t a_step, const float* packed_b,
              int64_t kdim, float* const* c_rows, int64_t ncols);
void tile_fma(int64_t rows, const double* const* a_rows, int64_t a_step, const double* packed_b,
              int64_t kdim, double* const* c_rows, int64_t ncols);

// The weight-gradient form, with both operands gathered and nothing packed: for r < rows,
// j < ncols and p = 0, 1, ..., kdim-1 in this order
//   C(r, j) = fma(a_ptrs[p][r], b_ptrs[p][j], C(r, j)),   C(r, j) = c_rows[r][j].
// (A sum over pairs p of outer products of a gathered feature row and a gathered gradient row.)
// Same determinism guarantee as tile_fma().
void tile_fma_outer(int64_t rows, int64_t ncols, int64_t kdim, const float* const* a_ptrs,
                    const float* const* b_ptrs, float* const* c_rows);
void tile_fma_outer(int64_t rows, int64_t ncols, int64_t kdim, const double* const* a_ptrs,
                    const double* const* b_ptrs, double* const* c_rows);

// ---- BF16 (inference only) ----
// bf16 values are passed as their raw 16 bits (uint16_t, the upper half of the fp32 pattern;
// c10::BFloat16's storage). B for tile_dot_bf16 is packed in panels of kPanelBf16 columns; row q
// of a panel holds the pairs (B(2q, j), B(2q+1, j)) of its 16 columns, 64 bytes, which is the
// operand layout of vdpbf16ps; zero padding after the last column and, for odd kdim, in the
// second half of the last pair row.
constexpr int64_t kPanelBf16 = 16;

constexpr int64_t packed_b_bf16_size(int64_t kdim, int64_t ncols) {
  return (ncols + kPanelBf16 - 1) / kPanelBf16 * kPanelBf16 * 2 * ((kdim + 1) / 2);
}

// Packs B(p, j) = b[p * ldb + j] (p < kdim, j < ncols) into `packed` (packed_b_bf16_size values).
void pack_b_bf16(const uint16_t* b, int64_t ldb, int64_t kdim, int64_t ncols, uint16_t* packed);

// For r < rows, j < ncols, fp32 C(r, j) = c_rows[r][j] and bf16 A(r, p) = a_rows[r][p]
// (contiguous rows): for each pair q = 0, 1, ... of p = (2q, 2q+1) in this order
//   C(r, j) += A(r, 2q+1) B(2q+1, j);  C(r, j) += A(r, 2q) B(2q, j)
// with the products of bf16 values exact in fp32 and each add rounded (vdpbf16ps; its
// denormal handling may differ from the scalar fallback's, so the two agree to rounding, not
// bit for bit). Bit-identical for any split of the rows. C rows must not alias each other.
void tile_dot_bf16(int64_t rows, const uint16_t* const* a_rows, const uint16_t* packed_b,
                   int64_t kdim, float* const* c_rows, int64_t ncols);

// dst[i] = src[i] rounded to bf16, nearest even (NaN stays NaN). vcvtneps2bf16 where
// tile_dot_bf16 uses avx512bf16; it treats denormal inputs as zero, the scalar loop does not.
void round_to_bf16(const float* src, uint16_t* dst, int64_t n);

// Whether this CPU has AVX512_BF16 (with AVX-512 F/BW/VL): callers can refuse bf16 inference
// with a clear message instead of running the slow scalar fallback.
bool cpu_has_bf16();
// The kernel tile_dot_bf16 uses now: "avx512bf16" (the CPU has it and the tile ISA in use is
// avx512) or "scalar".
const char* tile_dot_bf16_isa();

// Instruction sets of the tile kernels (tile_fma, tile_fma_outer): "scalar", "avx2" (AVX2 +
// FMA, 6 x 16 float tiles) and "avx512" (AVX-512 F/BW/VL, 12 x 32 float tiles). All three compute
// the same FMA chains, so their results are bit-identical. The default is the widest one the CPU
// reports (cpuid via __builtin_cpu_supports; OPENBLAS_CORETYPE plays no part). The environment
// variable LIMOE_ISA=scalar|avx2|avx512, read once at the first use, forces one; an unknown or
// unsupported value makes that first use throw std::invalid_argument naming LIMOE_ISA and the
// allowed and available values.

// The one in use now.
const char* tile_fma_isa();
// Forces `isa` for every later call (all threads) and returns the one in use before, so a test
// can restore it. Throws std::invalid_argument for an unknown name or one this CPU lacks.
std::string set_tile_isa(const std::string& isa);
// The instruction sets this CPU can run, narrowest first ("scalar" is always there).
std::vector<std::string> available_tile_isas();
// What LIMOE_ISA=`value` selects (nullptr or "" = the default): the name, or
// std::invalid_argument as described above. Exposed for tests of the message.
std::string resolve_tile_isa(const char* value);

}  // namespace limoe::ops::cpu
