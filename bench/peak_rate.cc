// Dense fp32 rate floors for the benches (see peak_rate.h).
#include "bench/peak_rate.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <dlfcn.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <vector>

#include "ops/cpu/tile_gemm.h"

namespace limoe::bench {
namespace {

double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

double wall_ms() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// Best of `reps` after one warm-up, with the given clock.
double best_ms(int reps, double (*clock)(), const std::function<void()>& fn) {
  fn();
  double best = 1e300;
  for (int r = 0; r < reps; ++r) {
    const double t0 = clock();
    fn();
    best = std::min(best, clock() - t0);
  }
  return best;
}

// OpenBLAS's own thread count (it ignores at::set_num_threads); -1 / no-op for other BLAS.
int blas_threads() {
  using Fn = int (*)();
  auto fn = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  return fn ? fn() : -1;
}
void set_blas_threads(int n) {
  using Fn = void (*)(int);
  if (auto fn = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) fn(n);
}

// Runs fn at `threads` ATen threads, with >= 50 ms of untimed warm-up after the switch (a fresh
// pool spins on the other core for milliseconds, docs/toolchain.md §8), and restores the count.
template <typename Fn>
auto at_threads(int threads, Fn&& fn) {
  const int before = at::get_num_threads();
  at::set_num_threads(threads);
  struct Restore {
    int n;
    ~Restore() { at::set_num_threads(n); }
  } restore{before};
  return fn();
}

}  // namespace

DenseRate tile_gemm_rate(int64_t m, int64_t k, int64_t n, int reps) {
  namespace cpu = limoe::ops::cpu;
  const std::string widest = cpu::available_tile_isas().back();
  struct IsaScope {
    std::string before;
    ~IsaScope() { cpu::set_tile_isa(before); }
  } scope{cpu::set_tile_isa(widest)};
  at::Tensor a = at::randn({m, k}), b = at::randn({k, n}), c = at::empty({m, n});
  std::vector<float> packed(cpu::packed_b_size<float>(k, n));
  cpu::pack_b(b.data_ptr<float>(), n, k, n, packed.data());
  const float* ap = a.data_ptr<float>();
  float* cp = c.data_ptr<float>();
  constexpr int64_t kBlock = 96;  // rows per task: a multiple of every tile height (6, 12)
  auto gemm = [&] {
    at::parallel_for(0, (m + kBlock - 1) / kBlock, 1, [&](int64_t b0, int64_t b1) {
      const float* a_rows[kBlock];
      float* c_rows[kBlock];
      for (int64_t blk = b0; blk < b1; ++blk) {
        const int64_t r0 = blk * kBlock, rows = std::min(kBlock, m - r0);
        std::fill(cp + r0 * n, cp + (r0 + rows) * n, 0.0f);
        for (int64_t r = 0; r < rows; ++r) {
          a_rows[r] = ap + (r0 + r) * k;
          c_rows[r] = cp + (r0 + r) * n;
        }
        cpu::tile_fma(rows, a_rows, 1, packed.data(), k, c_rows, n);
      }
    });
  };
  const double flops = 2.0 * m * n * k;
  DenseRate out;
  out.what = "tile_fma " + widest + " " + std::to_string(m) + "x" + std::to_string(k) + "x" +
             std::to_string(n);
  out.gflops_2t = flops / (at_threads(2, [&] {
                             const double w0 = wall_ms();
                             while (wall_ms() - w0 < 50) gemm();
                             return best_ms(reps, wall_ms, gemm);
                           }) * 1e6);
  out.gflops_1t = flops / (at_threads(1, [&] { return best_ms(reps, thread_cpu_ms, gemm); }) * 1e6);
  return out;
}

DenseRate mm_out_rate(int64_t m, int64_t k, int64_t n, int reps) {
  at::Tensor a = at::randn({m, k}), b = at::randn({k, n}), c = at::empty({m, n});
  auto mm = [&] { at::mm_out(c, a, b); };
  const double flops = 2.0 * m * n * k;
  DenseRate out;
  out.what = "torch::mm_out " + std::to_string(m) + "x" + std::to_string(k) + "x" +
             std::to_string(n);
  out.gflops_2t = flops / (best_ms(reps, wall_ms, mm) * 1e6);
  const int before = blas_threads();
  set_blas_threads(1);
  out.gflops_1t = flops / (at_threads(1, [&] { return best_ms(reps, thread_cpu_ms, mm); }) * 1e6);
  if (before > 0) set_blas_threads(before);
  return out;
}

}  // namespace limoe::bench
