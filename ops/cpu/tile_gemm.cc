// tile_fma() / tile_fma_outer(): dispatch to the AVX-512 or AVX2+FMA kernel by what the CPU
// reports (or what LIMOE_ISA / set_tile_isa force), else a scalar loop that computes the very
// same fused multiply-add chains (std::fma rounds once, like the vector instructions). Also the
// B packers, which are plain copies.
#include "ops/cpu/tile_gemm.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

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

inline float bf16_to_float(uint16_t h) {
  const uint32_t u = static_cast<uint32_t>(h) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

// The scalar form of vdpbf16ps (tile_gemm.h): per pair, the odd product then the even one, each
// exact in fp32 and added with one rounding.
void tile_dot_bf16_scalar(int64_t rows, const uint16_t* const* a_rows, const uint16_t* packed_b,
                          int64_t kdim, float* const* c_rows, int64_t ncols) {
  const int64_t kq = (kdim + 1) / 2;
  for (int64_t r = 0; r < rows; ++r) {
    const uint16_t* a = a_rows[r];
    for (int64_t j = 0; j < ncols; ++j) {
      const uint16_t* b = packed_b + (j / kPanelBf16) * 2 * kPanelBf16 * kq + 2 * (j % kPanelBf16);
      float acc = c_rows[r][j];
      for (int64_t q = 0; q < kq; ++q, b += 2 * kPanelBf16) {
        const float a0 = bf16_to_float(a[2 * q]);
        const float a1 = 2 * q + 1 < kdim ? bf16_to_float(a[2 * q + 1]) : 0.0f;
        acc = std::fma(a1, bf16_to_float(b[1]), acc);
        acc = std::fma(a0, bf16_to_float(b[0]), acc);
      }
      c_rows[r][j] = acc;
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

enum Isa : int { kScalar = 0, kAvx2 = 1, kAvx512 = 2, kIsaCount = 3 };
constexpr const char* kIsaNames[kIsaCount] = {"scalar", "avx2", "avx512"};

bool cpu_supports(Isa isa) {
  __builtin_cpu_init();
  switch (isa) {
    case kScalar: return true;
    case kAvx2: return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case kAvx512:
      return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
             __builtin_cpu_supports("avx512vl");
    default: return false;
  }
}

Isa widest_supported() {
  for (int i = kIsaCount - 1; i > 0; --i)
    if (cpu_supports(static_cast<Isa>(i))) return static_cast<Isa>(i);
  return kScalar;
}

std::string join_available() {
  std::string out;
  for (int i = 0; i < kIsaCount; ++i)
    if (cpu_supports(static_cast<Isa>(i))) out += std::string(out.empty() ? "" : ", ") + kIsaNames[i];
  return out;
}

// The named ISA, or invalid_argument; `what` says where the name came from.
Isa parse_isa(const std::string& name, const std::string& what) {
  for (int i = 0; i < kIsaCount; ++i) {
    if (name != kIsaNames[i]) continue;
    if (!cpu_supports(static_cast<Isa>(i)))
      throw std::invalid_argument(what + ": this CPU does not support " + name +
                                  "; available here: " + join_available());
    return static_cast<Isa>(i);
  }
  throw std::invalid_argument(what + ": unknown instruction set \"" + name +
                              "\"; allowed values: scalar, avx2, avx512 (available here: " +
                              join_available() + ")");
}

Isa isa_from_env_value(const char* value) {
  if (value == nullptr || *value == '\0') return widest_supported();
  return parse_isa(value, std::string("LIMOE_ISA=") + value);
}

// -1 until the first use reads LIMOE_ISA (an invalid value leaves it at -1, so every use
// reports the error again).
std::atomic<int> g_isa{-1};

Isa active_isa() {
  int v = g_isa.load(std::memory_order_relaxed);
  if (v >= 0) return static_cast<Isa>(v);
  int expected = -1;
  g_isa.compare_exchange_strong(expected, isa_from_env_value(std::getenv("LIMOE_ISA")));
  return static_cast<Isa>(g_isa.load());
}

template <typename T>
void tile_fma_any(int64_t rows, const T* const* a_rows, int64_t a_step, const T* packed_b,
                  int64_t kdim, T* const* c_rows, int64_t ncols) {
  if (rows <= 0 || ncols <= 0) return;
  switch (active_isa()) {
    case kAvx512:
      isa::tile_fma_avx512(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols);
      break;
    case kAvx2: isa::tile_fma_avx2(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols); break;
    default: tile_fma_scalar(rows, a_rows, a_step, packed_b, kdim, c_rows, ncols); break;
  }
}

template <typename T>
void tile_fma_outer_any(int64_t rows, int64_t ncols, int64_t kdim, const T* const* a_ptrs,
                        const T* const* b_ptrs, T* const* c_rows) {
  if (rows <= 0 || ncols <= 0) return;
  switch (active_isa()) {
    case kAvx512: isa::tile_fma_outer_avx512(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows); break;
    case kAvx2: isa::tile_fma_outer_avx2(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows); break;
    default: tile_fma_outer_scalar(rows, ncols, kdim, a_ptrs, b_ptrs, c_rows); break;
  }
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

void pack_b_bf16(const uint16_t* b, int64_t ldb, int64_t kdim, int64_t ncols, uint16_t* packed) {
  const int64_t kq = (kdim + 1) / 2;
  for (int64_t j0 = 0; j0 < ncols; j0 += kPanelBf16) {
    const int64_t w = std::min(kPanelBf16, ncols - j0);
    for (int64_t q = 0; q < kq; ++q) {
      uint16_t* dst = packed + q * 2 * kPanelBf16;
      for (int64_t j = 0; j < kPanelBf16; ++j)
        for (int64_t h = 0; h < 2; ++h) {
          const int64_t p = 2 * q + h;
          dst[2 * j + h] = j < w && p < kdim ? b[p * ldb + j0 + j] : uint16_t(0);
        }
    }
    packed += 2 * kPanelBf16 * kq;
  }
}

bool cpu_has_bf16() {
  static const bool has = cpu_supports(kAvx512) && __builtin_cpu_supports("avx512bf16");
  return has;
}

const char* tile_dot_bf16_isa() {
  return cpu_has_bf16() && active_isa() == kAvx512 ? "avx512bf16" : "scalar";
}

void tile_dot_bf16(int64_t rows, const uint16_t* const* a_rows, const uint16_t* packed_b,
                   int64_t kdim, float* const* c_rows, int64_t ncols) {
  if (rows <= 0 || ncols <= 0) return;
  if (cpu_has_bf16() && active_isa() == kAvx512)
    isa::tile_dot_bf16_avx512(rows, a_rows, packed_b, kdim, c_rows, ncols);
  else
    tile_dot_bf16_scalar(rows, a_rows, packed_b, kdim, c_rows, ncols);
}

void round_to_bf16(const float* src, uint16_t* dst, int64_t n) {
  if (cpu_has_bf16() && active_isa() == kAvx512) {
    isa::round_to_bf16_avx512(src, dst, n);
    return;
  }
  for (int64_t i = 0; i < n; ++i) {
    uint32_t u;
    std::memcpy(&u, src + i, 4);
    if ((u & 0x7fffffffu) > 0x7f800000u) {
      dst[i] = static_cast<uint16_t>((u >> 16) | 0x0040u);  // quiet NaN, sign kept
      continue;
    }
    u += 0x7fffu + ((u >> 16) & 1u);
    dst[i] = static_cast<uint16_t>(u >> 16);
  }
}

const char* tile_fma_isa() { return kIsaNames[active_isa()]; }

std::string set_tile_isa(const std::string& isa) {
  const Isa want = parse_isa(isa, "set_tile_isa(\"" + isa + "\")");
  const std::string before = kIsaNames[active_isa()];
  g_isa.store(want);
  return before;
}

std::vector<std::string> available_tile_isas() {
  std::vector<std::string> out;
  for (int i = 0; i < kIsaCount; ++i)
    if (cpu_supports(static_cast<Isa>(i))) out.emplace_back(kIsaNames[i]);
  return out;
}

std::string resolve_tile_isa(const char* value) { return kIsaNames[isa_from_env_value(value)]; }

}  // namespace limoe::ops::cpu
