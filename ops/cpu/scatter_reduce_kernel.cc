// CPU kernels of limoe::scatter_reduce (sum | mean | max) and limoe::scatter_max (max with the
// argmax row, ties to the lowest row), and their backward kernels. Parallel over targets; each
// target reads its rows in ascending order, so results are the same for any thread count.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <cmath>
#include <string>

#include "ops/cpu/checks.h"
#include "ops/cpu/kernels.h"
#include "ops/cpu/segments.h"

namespace limoe::ops::cpu {
namespace {

constexpr const char* kScatterReduceOp = "limoe::scatter_reduce";
constexpr const char* kMaxOp = "limoe::scatter_max";

void check_scatter_args(const at::Tensor& src, const at::Tensor& index, int64_t size,
                        const char* op) {
  TORCH_CHECK(src.defined() && (src.dim() == 1 || src.dim() == 2), op,
              ": src must have shape [N] or [N, C], got ", detail::describe(src));
  TORCH_CHECK(src.device().is_cpu(), op, ": src must be a CPU tensor, got ",
              detail::describe(src));
  detail::check_floating(src, op, "src");
  detail::check_shape(index, op, "index", {src.size(0)});
  detail::check_dtype(index, op, "index", at::kLong);
  TORCH_CHECK(size >= 0, op, ": size must be >= 0, got ", size);
}

}  // namespace

std::tuple<at::Tensor, at::Tensor> scatter_max_cpu(const at::Tensor& src, const at::Tensor& index,
                                                   int64_t size) {
  check_scatter_args(src, index, size, kMaxOp);
  const at::Tensor src2 = detail::as_matrix(src);
  const int64_t c = src2.size(1);
  const detail::RowGroups g = detail::group_rows(index, size, false, kMaxOp, "index");
  at::Tensor out = at::zeros({size, c}, src2.options());
  at::Tensor arg = at::full({size, c}, -1, at::kLong);
  AT_DISPATCH_FLOATING_TYPES(src2.scalar_type(), "scatter_max", [&] {
    const scalar_t* s = src2.data_ptr<scalar_t>();
    scalar_t* o = out.data_ptr<scalar_t>();
    int64_t* a = arg.data_ptr<int64_t>();
    at::parallel_for(0, size, 256, [&](int64_t begin, int64_t end) {
      for (int64_t t = begin; t < end; ++t) {
        const int64_t lo = g.offsets[t], hi = g.offsets[t + 1];
        if (lo == hi) continue;
        scalar_t* best = o + t * c;
        int64_t* best_row = a + t * c;
        const int64_t first = g.rows[lo];
        for (int64_t j = 0; j < c; ++j) {
          best[j] = s[first * c + j];
          best_row[j] = first;
        }
        for (int64_t k = lo + 1; k < hi; ++k) {
          const int64_t r = g.rows[k];
          const scalar_t* row = s + r * c;
          for (int64_t j = 0; j < c; ++j) {
            // Strictly greater keeps the lowest row on ties; NaN wins once and then stays.
            if (!std::isnan(best[j]) && (row[j] > best[j] || std::isnan(row[j]))) {
              best[j] = row[j];
              best_row[j] = r;
            }
          }
        }
      }
    });
  });
  if (src.dim() == 1) return {out.squeeze(1), arg.squeeze(1)};
  return {out, arg};
}

at::Tensor scatter_reduce_cpu(const at::Tensor& src, const at::Tensor& index, int64_t size,
                              c10::string_view reduce) {
  check_scatter_args(src, index, size, kScatterReduceOp);
  if (reduce == "max") return std::get<0>(scatter_max_cpu(src, index, size));
  TORCH_CHECK(reduce == "sum" || reduce == "mean", kScatterReduceOp,
              ": reduce must be \"sum\", \"mean\" or \"max\", got \"", std::string(reduce), "\"");
  const at::Tensor src2 = detail::as_matrix(src);
  const detail::RowGroups g = detail::group_rows(index, size, false, kScatterReduceOp, "index");
  at::Tensor out = detail::grouped_sum(src2, g, size, reduce == "mean");
  return src.dim() == 1 ? out.squeeze(1) : out;
}

at::Tensor scatter_mean_backward_cpu(const at::Tensor& grad_out, const at::Tensor& index,
                                     bool scale) {
  const at::Tensor g2 = detail::as_matrix(grad_out);
  const at::Tensor idx = index.contiguous();
  const int64_t n = idx.numel(), size = g2.size(0), c = g2.size(1);
  const int64_t* t = idx.data_ptr<int64_t>();
  std::vector<int64_t> count(size, 0);
  if (scale)
    for (int64_t i = 0; i < n; ++i)
      if (t[i] >= 0) ++count[t[i]];
  at::Tensor grad = at::zeros({n, c}, g2.options());
  AT_DISPATCH_FLOATING_TYPES(g2.scalar_type(), "scatter_mean_backward", [&] {
    const scalar_t* go = g2.data_ptr<scalar_t>();
    scalar_t* gs = grad.data_ptr<scalar_t>();
    at::parallel_for(0, n, 1024, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        if (t[i] < 0) continue;
        const scalar_t* src = go + t[i] * c;
        scalar_t* dst = gs + i * c;
        if (scale) {
          const scalar_t cnt = static_cast<scalar_t>(count[t[i]]);
          for (int64_t j = 0; j < c; ++j) dst[j] = src[j] / cnt;
        } else {
          for (int64_t j = 0; j < c; ++j) dst[j] = src[j];
        }
      }
    });
  });
  return grad_out.dim() == 1 ? grad.squeeze(1) : grad;
}

at::Tensor scatter_max_backward_cpu(const at::Tensor& grad_out, const at::Tensor& argmax,
                                    int64_t num_rows) {
  const at::Tensor g2 = detail::as_matrix(grad_out);
  const at::Tensor a2 = detail::as_matrix(argmax);
  const int64_t size = g2.size(0), c = g2.size(1);
  at::Tensor grad = at::zeros({num_rows, c}, g2.options());
  AT_DISPATCH_FLOATING_TYPES(g2.scalar_type(), "scatter_max_backward", [&] {
    const scalar_t* go = g2.data_ptr<scalar_t>();
    const int64_t* a = a2.data_ptr<int64_t>();
    scalar_t* gs = grad.data_ptr<scalar_t>();
    // A row belongs to one target, so no two targets write the same (row, channel).
    at::parallel_for(0, size, 256, [&](int64_t begin, int64_t end) {
      for (int64_t t = begin; t < end; ++t)
        for (int64_t j = 0; j < c; ++j) {
          const int64_t r = a[t * c + j];
          if (r >= 0) gs[r * c + j] = go[t * c + j];
        }
    });
  });
  return grad_out.dim() == 1 ? grad.squeeze(1) : grad;
}

TORCH_LIBRARY_IMPL(limoe, CPU, m) {
  m.impl("scatter_reduce", &scatter_reduce_cpu);
  m.impl("scatter_max", &scatter_max_cpu);
}

}  // namespace limoe::ops::cpu
