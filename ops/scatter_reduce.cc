// Schemas and dispatcher wrappers of limoe::scatter_reduce and limoe::scatter_max (kernels:
// cpu/scatter_reduce_kernel.cc, autograd/scatter_reduce_autograd.cc).
#include "ops/scatter_reduce.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace limoe::ops {

TORCH_LIBRARY_FRAGMENT(limoe, m) {
  m.def("scatter_reduce(Tensor src, Tensor index, int size, str reduce) -> Tensor");
  m.def("scatter_max(Tensor src, Tensor index, int size) -> (Tensor out, Tensor argmax)");
}

at::Tensor scatter_reduce(const at::Tensor& src, const at::Tensor& index, int64_t size,
                          const std::string& reduce) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("limoe::scatter_reduce", "")
          .typed<at::Tensor(const at::Tensor&, const at::Tensor&, int64_t, c10::string_view)>();
  return op.call(src, index, size, c10::string_view(reduce));
}

std::tuple<at::Tensor, at::Tensor> scatter_max(const at::Tensor& src, const at::Tensor& index,
                                               int64_t size) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("limoe::scatter_max", "")
                             .typed<std::tuple<at::Tensor, at::Tensor>(
                                 const at::Tensor&, const at::Tensor&, int64_t)>();
  return op.call(src, index, size);
}

}  // namespace limoe::ops
