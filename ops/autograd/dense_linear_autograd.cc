// Autograd kernel of limoe::dense_linear: there is no backward (the op serves inference), so a
// call that would need one is refused with a message instead of silently cutting the graph.
#include <ATen/ATen.h>
#include <torch/library.h>

#include "ops/autograd/dispatch_below.h"

namespace limoe::ops {
namespace {

at::Tensor dense_linear_autograd(at::TensorList inputs, const at::Tensor& weight,
                                 const c10::optional<at::Tensor>& bias) {
  if (at::GradMode::is_enabled()) {
    bool wants = weight.requires_grad() || (bias && bias->defined() && bias->requires_grad());
    for (const at::Tensor& x : inputs) wants = wants || x.requires_grad();
    TORCH_CHECK(!wants, "limoe::dense_linear: inference only (no gradients); run it under "
                        "torch::NoGradGuard or with tensors that do not require grad (training uses "
                        "torch::nn::Linear)");
  }
  at::AutoDispatchBelowADInplaceOrView guard;
  static const auto op = detail::typed_op<at::Tensor(at::TensorList, const at::Tensor&,
                                                     const c10::optional<at::Tensor>&)>("limoe::dense_linear");
  return op.call(inputs, weight, bias);
}

}  // namespace

TORCH_LIBRARY_IMPL(limoe, Autograd, m) { m.impl("dense_linear", &dense_linear_autograd); }

}  // namespace limoe::ops
