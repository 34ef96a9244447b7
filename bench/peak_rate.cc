// Dense fp32 rate floors for the benches (see peak_rate.h).
#include "bench/peak_rate.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <algorithm>
#include <vector>

#include "bench/measure.h"
#include "ops/cpu/scoped_settings.h"
#include "ops/cpu/tile_gemm.h"

namespace limoe::bench {
namespace cpu = limoe::ops::cpu;

DenseRate tile_gemm_rate(int64_t m, int64_t k, int64_t n, int reps) {
  const std::string widest = cpu::available_tile_isas().back();
  return cpu::with_tile_isa(widest, [&] {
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
    out.gflops_2t = flops / (cpu::with_threads(2, [&] {
                               const double w0 = wall_ms();
                               while (wall_ms() - w0 < 50) gemm();
                               return best_ms(reps, wall_ms, gemm);
                             }) * 1e6);
    out.gflops_1t = flops / (cpu::with_threads(1, [&] { return best_ms(reps, thread_cpu_ms, gemm); }) * 1e6);
    return out;
  });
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
  out.gflops_1t = flops / (cpu::with_threads(1, [&] { return best_ms(reps, thread_cpu_ms, mm); }) * 1e6);
  if (before > 0) set_blas_threads(before);
  return out;
}

}  // namespace limoe::bench
