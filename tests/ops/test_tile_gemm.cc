// The register-tile kernels of ops/cpu/tile_gemm.h under every instruction set this CPU has
// (scalar, avx2, avx512): bit-identical to each other (the same FMA chains) and within rounding
// of a double-precision reference, on ragged sizes (rows not a multiple of any tile, columns not a
// multiple of 16, kdim 1..300, gathered and strided A rows); the LIMOE_ISA switch and its errors.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "ops/cpu/tile_gemm.h"

#include <catch2/catch.hpp>

namespace {

namespace cpu = limoe::ops::cpu;

// Forces an ISA for the scope.
struct IsaScope {
  explicit IsaScope(const std::string& isa) : before(cpu::set_tile_isa(isa)) {}
  ~IsaScope() { cpu::set_tile_isa(before); }
  std::string before;
};

template <typename T>
std::vector<T> random_values(size_t n, uint32_t seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> d(0.0, 1.0);
  std::vector<T> v(n);
  for (auto& x : v) x = static_cast<T>(d(gen));
  return v;
}

// One tile_fma problem: C rows (a permutation of the rows of a [rows, ncols] matrix, so they do
// not follow each other in memory) += A rows (gathered from a [arows, kdim * a_step] matrix) x B.
template <typename T>
struct Problem {
  int64_t rows, ncols, kdim, a_step;
  std::vector<T> a, b, c0, packed;
  std::vector<int64_t> a_pick, c_pick;

  Problem(int64_t rows_, int64_t ncols_, int64_t kdim_, int64_t a_step_, uint32_t seed)
      : rows(rows_), ncols(ncols_), kdim(kdim_), a_step(a_step_) {
    const int64_t arows = rows + 3;
    a = random_values<T>(arows * kdim * a_step, seed);
    b = random_values<T>(kdim * ncols, seed + 1);
    c0 = random_values<T>(rows * ncols, seed + 2);
    packed.assign(cpu::packed_b_size<T>(kdim, ncols), T(-7));
    cpu::pack_b(b.data(), ncols, kdim, ncols, packed.data());
    std::mt19937 gen(seed + 3);
    for (int64_t r = 0; r < rows; ++r) {
      a_pick.push_back(static_cast<int64_t>(gen() % arows));
      c_pick.push_back((r * 7 + 3) % rows);  // a permutation when gcd(7, rows) = 1 ...
    }
    std::vector<char> used(rows, 0);  // ... and otherwise made into one
    for (int64_t r = 0; r < rows; ++r) {
      while (used[c_pick[r]]) c_pick[r] = (c_pick[r] + 1) % rows;
      used[c_pick[r]] = 1;
    }
  }

  std::vector<T> run() const {
    std::vector<T> c = c0;
    std::vector<const T*> ar(rows);
    std::vector<T*> cr(rows);
    for (int64_t r = 0; r < rows; ++r) {
      ar[r] = a.data() + a_pick[r] * kdim * a_step;
      cr[r] = c.data() + c_pick[r] * ncols;
    }
    cpu::tile_fma(rows, ar.data(), a_step, packed.data(), kdim, cr.data(), ncols);
    return c;
  }

  // Largest |got - exact| / (|c0| + sum |a b|) over the elements, exact in long double.
  double worst_error(const std::vector<T>& got) const {
    double worst = 0;
    for (int64_t r = 0; r < rows; ++r)
      for (int64_t j = 0; j < ncols; ++j) {
        const T* ar = a.data() + a_pick[r] * kdim * a_step;
        const int64_t e = c_pick[r] * ncols + j;
        long double exact = c0[e], scale = std::fabs(static_cast<long double>(c0[e]));
        for (int64_t p = 0; p < kdim; ++p) {
          const long double t = static_cast<long double>(ar[p * a_step]) * b[p * ncols + j];
          exact += t;
          scale += std::fabs(t);
        }
        worst = std::max(worst, static_cast<double>(std::fabs(got[e] - exact) / scale));
      }
    return worst;
  }
};

template <typename T>
bool same_bits(const std::vector<T>& x, const std::vector<T>& y) {
  return x.size() == y.size() && std::memcmp(x.data(), y.data(), x.size() * sizeof(T)) == 0;
}

template <typename T>
void check_tile_fma_all_isas() {
  const auto isas = cpu::available_tile_isas();
  const double eps = std::numeric_limits<T>::epsilon();
  uint32_t seed = 1;
  for (int64_t rows : {1, 5, 7, 12, 13, 25, 37})
    for (int64_t ncols : {1, 3, 8, 15, 16, 17, 31, 32, 33, 40, 64, 65, 100})
      for (int64_t kdim : {1, 2, 7, 16, 63, 130, 300})
        for (int64_t a_step : {1, 3}) {
          if (a_step == 3 && kdim > 130) continue;
          Problem<T> pb(rows, ncols, kdim, a_step, seed += 5);
          std::vector<std::vector<T>> out;
          for (const auto& isa : isas) {
            IsaScope scope(isa);
            out.push_back(pb.run());
          }
          INFO(sizeof(T) * 8 << "-bit rows " << rows << " ncols " << ncols << " kdim " << kdim
                             << " a_step " << a_step);
          for (size_t i = 1; i < isas.size(); ++i) {
            INFO(isas[i] << " vs " << isas[0]);
            CHECK(same_bits(out[i], out[0]));
          }
          // Each term and each add rounds once: |error| <= (kdim + 1) eps (|c0| + sum |a b|).
          CHECK(pb.worst_error(out.back()) <= (kdim + 1) * eps);
        }
}

// tile_fma_outer: C(r, j) += sum_p a_ptrs[p][r] b_ptrs[p][j] with gathered rows of two matrices.
template <typename T>
void check_outer_all_isas() {
  const auto isas = cpu::available_tile_isas();
  const double eps = std::numeric_limits<T>::epsilon();
  uint32_t seed = 1000;
  for (int64_t rows : {1, 5, 12, 13, 30})
    for (int64_t ncols : {1, 7, 16, 17, 32, 33, 48, 70})
      for (int64_t kdim : {1, 3, 64, 257}) {
        seed += 7;
        // Rows of exactly rows / ncols elements, each its own allocation, so a read past the
        // end of a B row would be a real out-of-bounds read (ASan / page boundary) not padding.
        std::vector<std::vector<T>> fa, fb;
        for (int64_t p = 0; p < kdim; ++p) {
          fa.push_back(random_values<T>(rows, seed + 2 * p));
          fb.push_back(random_values<T>(ncols, seed + 2 * p + 1));
        }
        std::vector<const T*> ap(kdim), bp(kdim);
        for (int64_t p = 0; p < kdim; ++p) {
          ap[p] = fa[(p * 5) % kdim].data();
          bp[p] = fb[(p * 3 + 1) % kdim].data();
        }
        const std::vector<T> c0 = random_values<T>(rows * ncols, seed + 99999);
        std::vector<std::vector<T>> out;
        for (const auto& isa : isas) {
          IsaScope scope(isa);
          std::vector<T> c = c0;
          std::vector<T*> cr(rows);
          for (int64_t r = 0; r < rows; ++r) cr[r] = c.data() + (rows - 1 - r) * ncols;
          cpu::tile_fma_outer(rows, ncols, kdim, ap.data(), bp.data(), cr.data());
          out.push_back(c);
        }
        INFO(sizeof(T) * 8 << "-bit outer rows " << rows << " ncols " << ncols << " kdim "
                           << kdim);
        for (size_t i = 1; i < isas.size(); ++i) {
          INFO(isas[i] << " vs " << isas[0]);
          CHECK(same_bits(out[i], out[0]));
        }
        double worst = 0;
        for (int64_t r = 0; r < rows; ++r)
          for (int64_t j = 0; j < ncols; ++j) {
            const int64_t e = (rows - 1 - r) * ncols + j;
            long double exact = c0[e], scale = std::fabs(static_cast<long double>(c0[e]));
            for (int64_t p = 0; p < kdim; ++p) {
              const long double t = static_cast<long double>(ap[p][r]) * bp[p][j];
              exact += t;
              scale += std::fabs(t);
            }
            worst = std::max(worst, static_cast<double>(std::fabs(out.back()[e] - exact) / scale));
          }
        CHECK(worst <= (kdim + 1) * eps);
      }
}

}  // namespace

TEST_CASE("tile_fma: every ISA bit-identical and within rounding of an exact reference",
          "[ops][tile_gemm]") {
  INFO("available: " << cpu::available_tile_isas().size() << " ISAs, default "
                     << cpu::tile_fma_isa());
  check_tile_fma_all_isas<float>();
  check_tile_fma_all_isas<double>();
}

TEST_CASE("tile_fma_outer: every ISA bit-identical and within rounding of an exact reference",
          "[ops][tile_gemm]") {
  check_outer_all_isas<float>();
  check_outer_all_isas<double>();
}

TEST_CASE("tile ISA switch: LIMOE_ISA values, set_tile_isa and its errors", "[ops][tile_gemm]") {
  const auto isas = cpu::available_tile_isas();
  REQUIRE(!isas.empty());
  CHECK(isas.front() == "scalar");
  // The default is the widest the CPU has (this test runs with LIMOE_ISA unset or valid).
  CHECK(cpu::resolve_tile_isa(nullptr) == isas.back());
  CHECK(cpu::resolve_tile_isa("") == isas.back());
  for (const auto& isa : isas) CHECK(cpu::resolve_tile_isa(isa.c_str()) == isa);
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512vl"))
    CHECK(isas.back() == "avx512");
  for (const char* bad : {"bogus", "AVX2", "avx512bf16"}) {
    INFO(bad);
    try {
      (void)cpu::resolve_tile_isa(bad);
      FAIL("no error");
    } catch (const std::invalid_argument& e) {
      const std::string msg = e.what();
      CHECK(msg.find(std::string("LIMOE_ISA=") + bad) != std::string::npos);
      CHECK(msg.find("scalar, avx2, avx512") != std::string::npos);
      CHECK(msg.find("available here: scalar") != std::string::npos);
    }
    CHECK_THROWS_AS(cpu::set_tile_isa(bad), std::invalid_argument);
  }
  for (const char* name : {"avx2", "avx512"}) {
    bool have = false;
    for (const auto& isa : isas) have = have || isa == name;
    if (have) continue;
    try {
      (void)cpu::resolve_tile_isa(name);
      FAIL("no error");
    } catch (const std::invalid_argument& e) {
      CHECK(std::string(e.what()).find("does not support") != std::string::npos);
    }
  }
  // set_tile_isa returns the previous one, and tile_fma_isa reports the forced one.
  const std::string start = cpu::tile_fma_isa();
  for (const auto& isa : isas) {
    const std::string before = cpu::set_tile_isa(isa);
    CHECK(cpu::tile_fma_isa() == isa);
    CHECK(cpu::set_tile_isa(before) == isa);
    CHECK(cpu::tile_fma_isa() == before);
  }
  CHECK(cpu::tile_fma_isa() == start);
}

namespace {

uint16_t to_bf16(float f) {  // round to nearest even (finite inputs)
  uint32_t u;
  std::memcpy(&u, &f, 4);
  u += 0x7fffu + ((u >> 16) & 1u);
  return static_cast<uint16_t>(u >> 16);
}
double from_bf16(uint16_t h) {
  const uint32_t u = static_cast<uint32_t>(h) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

}  // namespace

TEST_CASE("tile_dot_bf16: both kernels within fp32 rounding of an exact reference, row-split "
          "invariant", "[ops][tile_gemm][bf16]") {
  // "avx512bf16" runs when the CPU has it and the tile ISA is avx512; scalar otherwise.
  std::vector<std::string> isas = {"scalar"};
  if (cpu::cpu_has_bf16()) isas.push_back("avx512");
  __builtin_cpu_init();
  CHECK(cpu::cpu_has_bf16() == (__builtin_cpu_supports("avx512bf16") &&
                                __builtin_cpu_supports("avx512f") &&
                                __builtin_cpu_supports("avx512bw") &&
                                __builtin_cpu_supports("avx512vl")));
  const double eps = std::numeric_limits<float>::epsilon();
  uint32_t seed = 77;
  for (int64_t rows : {1, 7, 12, 13, 30})
    for (int64_t ncols : {1, 15, 16, 17, 32, 33, 64, 70})
      for (int64_t kdim : {1, 2, 3, 16, 63, 64, 301}) {
        seed += 3;
        std::vector<uint16_t> a, b;
        for (float x : random_values<float>((rows + 2) * kdim, seed)) a.push_back(to_bf16(x));
        for (float x : random_values<float>(kdim * ncols, seed + 1)) b.push_back(to_bf16(x));
        const std::vector<float> c0 = random_values<float>(rows * ncols, seed + 2);
        std::vector<uint16_t> packed(cpu::packed_b_bf16_size(kdim, ncols), 0xffff);
        cpu::pack_b_bf16(b.data(), ncols, kdim, ncols, packed.data());
        std::vector<const uint16_t*> ar(rows);
        for (int64_t r = 0; r < rows; ++r) ar[r] = a.data() + ((r * 5) % (rows + 2)) * kdim;
        for (const auto& isa : isas) {
          IsaScope scope(isa);
          INFO("bf16 " << cpu::tile_dot_bf16_isa() << " rows " << rows << " ncols " << ncols
                       << " kdim " << kdim);
          if (isa == "avx512") CHECK(std::string(cpu::tile_dot_bf16_isa()) == "avx512bf16");
          auto run = [&](int64_t split) {
            std::vector<float> c = c0;
            std::vector<float*> cr(rows);
            for (int64_t r = 0; r < rows; ++r) cr[r] = c.data() + r * ncols;
            for (int64_t r0 = 0; r0 < rows; r0 += split)
              cpu::tile_dot_bf16(std::min(split, rows - r0), ar.data() + r0, packed.data(), kdim,
                                 cr.data() + r0, ncols);
            return c;
          };
          const std::vector<float> c = run(rows);
          CHECK(same_bits(c, run(5)));  // any split of the rows (threads) gives the same bits
          double worst = 0;
          for (int64_t r = 0; r < rows; ++r)
            for (int64_t j = 0; j < ncols; ++j) {
              long double exact = c0[r * ncols + j], scale = std::fabs(exact);
              for (int64_t p = 0; p < kdim; ++p) {
                const long double t =
                    static_cast<long double>(from_bf16(ar[r][p])) * from_bf16(b[p * ncols + j]);
                exact += t;
                scale += std::fabs(t);
              }
              worst = std::max(worst, static_cast<double>(
                                          std::fabs(c[r * ncols + j] - exact) / scale));
            }
          CHECK(worst <= (kdim + 1) * eps);
        }
      }
}

TEST_CASE("round_to_bf16: nearest even, NaN and infinities, both kernels", "[ops][tile_gemm][bf16]") {
  std::vector<std::string> isas = {"scalar"};
  if (cpu::cpu_has_bf16()) isas.push_back("avx512");
  std::vector<float> src = random_values<float>(1000, 5);
  for (float& x : src) x *= 1000.0f;
  const float inf = std::numeric_limits<float>::infinity();
  // Ties: 1 + 2^-8 lies halfway between 1 and 1 + 2^-7 (-> 1, the even one); 1 + 3 * 2^-8
  // halfway between 1 + 2^-7 and 1 + 2^-6 (-> 1 + 2^-6).
  const std::vector<float> special = {1.0f + std::ldexp(1.0f, -8), 1.0f + 3 * std::ldexp(1.0f, -8),
                                      -0.0f, inf, -inf, std::numeric_limits<float>::quiet_NaN(),
                                      3.0e38f};
  const std::vector<uint16_t> want_special = {0x3f80, 0x3f82, 0x8000, 0x7f80, 0xff80};
  src.insert(src.end(), special.begin(), special.end());
  for (const auto& isa : isas) {
    IsaScope scope(isa);
    INFO(isa);
    for (int64_t n : {int64_t(1), int64_t(15), int64_t(16), int64_t(17),
                      static_cast<int64_t>(src.size())}) {
      const int64_t off = static_cast<int64_t>(src.size()) - n;  // the specials are at the end
      std::vector<uint16_t> dst(n + 1, 0xabcd);
      cpu::round_to_bf16(src.data() + off, dst.data(), n);
      CHECK(dst[n] == 0xabcd);  // nothing written past n
      for (int64_t i = 0; i < n; ++i) {
        const float x = src[off + i];
        if (std::isnan(x)) {
          CHECK(std::isnan(from_bf16(dst[i])));
        } else {
          INFO(x);
          CHECK(dst[i] == to_bf16(x));
        }
      }
    }
    std::vector<uint16_t> dst(special.size());
    cpu::round_to_bf16(special.data(), dst.data(), static_cast<int64_t>(special.size()));
    for (size_t i = 0; i < want_special.size(); ++i) CHECK(dst[i] == want_special[i]);
  }
}
