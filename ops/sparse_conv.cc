// Schema, dispatcher wrapper and kernel of limoe::sparse_conv3d. The kernel is registered as
// CompositeImplicitAutograd: it calls build_kernel_map and sparse_conv3d_mapped through the
// dispatcher, so autograd comes from sparse_conv3d_mapped's Autograd kernel and every backend of
// those two ops serves this one as well.
#include "ops/sparse_conv.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

#include "ops/kernel_map.h"

namespace limoe::ops {
namespace {

std::tuple<at::Tensor, at::Tensor> sparse_conv3d_composite(
    const at::Tensor& feats, const at::Tensor& coords, const at::Tensor& weight, int64_t kernel,
    int64_t stride, int64_t dilation, bool transposed,
    const c10::optional<at::Tensor>& out_coords) {
  constexpr const char* kOp = "limoe::sparse_conv3d";
  TORCH_CHECK(feats.defined() && coords.defined() && weight.defined(), kOp,
              ": feats, coords and weight must be defined");
  TORCH_CHECK(feats.dim() == 2 && coords.dim() == 2 && feats.size(0) == coords.size(0), kOp,
              ": feats [N, Cin] and coords [N, 4] must have the same N, got ", feats.sizes(),
              " and ", coords.sizes());
  TORCH_CHECK(kernel >= 1 && kernel <= 15, kOp, ": kernel must be in [1, 15], got ", kernel);
  TORCH_CHECK(weight.dim() == 3 && weight.size(0) == kernel * kernel * kernel, kOp,
              ": weight must be [K^3 = ", kernel * kernel * kernel, ", Cin, Cout], got ",
              weight.sizes());
  KernelMap map = build_kernel_map(coords, kernel, stride, dilation, transposed, out_coords);
  at::Tensor out = sparse_conv3d_mapped(feats, weight, map);
  return {out, map.out_coords};
}

}  // namespace

TORCH_LIBRARY_FRAGMENT(limoe, m) {
  m.def(
      "sparse_conv3d(Tensor feats, Tensor coords, Tensor weight, int kernel, int stride, int "
      "dilation, bool transposed, Tensor? out_coords) -> (Tensor out_feats, Tensor out_coords)");
}

TORCH_LIBRARY_IMPL(limoe, CompositeImplicitAutograd, m) {
  m.impl("sparse_conv3d", &sparse_conv3d_composite);
}

std::tuple<at::Tensor, at::Tensor> sparse_conv3d(const at::Tensor& feats, const at::Tensor& coords,
                                                 const at::Tensor& weight, int64_t kernel,
                                                 int64_t stride, int64_t dilation,
                                                 bool transposed,
                                                 const c10::optional<at::Tensor>& out_coords) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("limoe::sparse_conv3d", "")
                             .typed<std::tuple<at::Tensor, at::Tensor>(
                                 const at::Tensor&, const at::Tensor&, const at::Tensor&, int64_t,
                                 int64_t, int64_t, bool, const c10::optional<at::Tensor>&)>();
  return op.call(feats, coords, weight, kernel, stride, dilation, transposed, out_coords);
}

}  // namespace limoe::ops
