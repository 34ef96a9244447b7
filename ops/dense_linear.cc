// Schema and dispatcher wrapper of limoe::dense_linear (kernel: cpu/dense_linear_kernel.cc; the
// Autograd key only refuses gradients: autograd/dense_linear_autograd.cc).
#include "ops/dense_linear.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace limoe::ops {

TORCH_LIBRARY_FRAGMENT(limoe, m) {
  m.def("dense_linear(Tensor[] inputs, Tensor weight, Tensor? bias) -> Tensor");
}

at::Tensor dense_linear(const std::vector<at::Tensor>& inputs, const at::Tensor& weight,
                        const c10::optional<at::Tensor>& bias) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("limoe::dense_linear", "")
          .typed<at::Tensor(at::TensorList, const at::Tensor&, const c10::optional<at::Tensor>&)>();
  return op.call(inputs, weight, bias);
}

}  // namespace limoe::ops
