// Autograd kernels of limoe::scatter_reduce and limoe::scatter_max: the forward redispatches to
// the CPU kernel; backward spreads (sum), spreads and scales (mean) or routes to the argmax row
// (max). Argmax is not differentiable.
#include <ATen/ATen.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/library.h>

#include <string>

#include "ops/autograd/dispatch_below.h"
#include "ops/cpu/kernels.h"

namespace limoe::ops {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

std::tuple<at::Tensor, at::Tensor> call_scatter_max(const at::Tensor& src, const at::Tensor& index,
                                                    int64_t size) {
  static const auto op = detail::typed_op<std::tuple<at::Tensor, at::Tensor>(
      const at::Tensor&, const at::Tensor&, int64_t)>("limoe::scatter_max");
  return op.call(src, index, size);
}

class ScatterMaxFunction : public torch::autograd::Function<ScatterMaxFunction> {
 public:
  static variable_list forward(AutogradContext* ctx, const at::Tensor& src,
                               const at::Tensor& index, int64_t size) {
    at::AutoDispatchBelowADInplaceOrView guard;
    auto [out, argmax] = call_scatter_max(src, index, size);
    ctx->save_for_backward({argmax});
    ctx->saved_data["num_rows"] = src.size(0);
    ctx->mark_non_differentiable({argmax});
    return {out, argmax};
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const at::Tensor argmax = ctx->get_saved_variables()[0];
    const int64_t num_rows = ctx->saved_data["num_rows"].toInt();
    at::Tensor grad = cpu::scatter_max_backward_cpu(grads[0], argmax, num_rows);
    return {grad, at::Tensor(), at::Tensor()};
  }
};

class ScatterSumMeanFunction : public torch::autograd::Function<ScatterSumMeanFunction> {
 public:
  static at::Tensor forward(AutogradContext* ctx, const at::Tensor& src, const at::Tensor& index,
                            int64_t size, const std::string& reduce) {
    at::AutoDispatchBelowADInplaceOrView guard;
    static const auto op = detail::typed_op<at::Tensor(const at::Tensor&, const at::Tensor&,
                                                       int64_t, c10::string_view)>(
        "limoe::scatter_reduce");
    at::Tensor out = op.call(src, index, size, c10::string_view(reduce));
    ctx->save_for_backward({index});
    ctx->saved_data["mean"] = reduce == "mean";
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const at::Tensor index = ctx->get_saved_variables()[0];
    const bool mean = ctx->saved_data["mean"].toBool();
    at::Tensor grad = cpu::scatter_mean_backward_cpu(grads[0], index, mean);
    return {grad, at::Tensor(), at::Tensor(), at::Tensor()};
  }
};

at::Tensor scatter_reduce_autograd(const at::Tensor& src, const at::Tensor& index, int64_t size,
                                   c10::string_view reduce) {
  if (reduce == "max") return ScatterMaxFunction::apply(src, index, size)[0];
  // Unknown names reach the CPU kernel, which rejects them with the list of valid ones.
  return ScatterSumMeanFunction::apply(src, index, size, std::string(reduce));
}

std::tuple<at::Tensor, at::Tensor> scatter_max_autograd(const at::Tensor& src,
                                                        const at::Tensor& index, int64_t size) {
  variable_list out = ScatterMaxFunction::apply(src, index, size);
  return {out[0], out[1]};
}

}  // namespace

TORCH_LIBRARY_IMPL(limoe, Autograd, m) {
  m.impl("scatter_reduce", &scatter_reduce_autograd);
  m.impl("scatter_max", &scatter_max_autograd);
}

}  // namespace limoe::ops
