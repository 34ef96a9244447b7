// Autograd kernel of limoe::sparse_conv3d_mapped: forward redispatches to the CPU kernel and
// keeps the map; backward computes the feature and weight gradients with the same fused
// gather-GEMM-scatter kernels (see cpu/sparse_conv_kernel.cc). sparse_conv3d is composite and
// gets its gradient through this op.
#include <ATen/ATen.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/library.h>

#include "ops/autograd/dispatch_below.h"
#include "ops/cpu/kernels.h"

namespace limoe::ops {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

class SparseConvMappedFunction : public torch::autograd::Function<SparseConvMappedFunction> {
 public:
  static at::Tensor forward(AutogradContext* ctx, const at::Tensor& feats,
                            const at::Tensor& weight, const at::Tensor& in_index,
                            const at::Tensor& out_index, const at::Tensor& offset_counts,
                            int64_t num_out) {
    at::AutoDispatchBelowADInplaceOrView guard;
    static const auto op = detail::typed_op<at::Tensor(
        const at::Tensor&, const at::Tensor&, const at::Tensor&, const at::Tensor&,
        const at::Tensor&, int64_t)>("limoe::sparse_conv3d_mapped");
    at::Tensor out = op.call(feats, weight, in_index, out_index, offset_counts, num_out);
    ctx->save_for_backward({feats, weight, in_index, out_index, offset_counts});
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const variable_list s = ctx->get_saved_variables();
    const bool need_feats = ctx->needs_input_grad(0);
    const bool need_weight = ctx->needs_input_grad(1);
    auto [grad_feats, grad_weight] = cpu::sparse_conv3d_mapped_backward_cpu(
        grads[0], s[0], s[1], s[2], s[3], s[4], need_feats, need_weight);
    return {grad_feats, grad_weight, at::Tensor(), at::Tensor(), at::Tensor(), at::Tensor()};
  }
};

at::Tensor sparse_conv3d_mapped_autograd(const at::Tensor& feats, const at::Tensor& weight,
                                         const at::Tensor& in_index, const at::Tensor& out_index,
                                         const at::Tensor& offset_counts, int64_t num_out) {
  if (feats.scalar_type() == at::kBFloat16 || weight.scalar_type() == at::kBFloat16)
    TORCH_CHECK(!at::GradMode::is_enabled() || (!feats.requires_grad() && !weight.requires_grad()),
                "limoe::sparse_conv3d_mapped: bfloat16 is inference only (no gradients); run it "
                "under torch::NoGradGuard or with feats and weight that do not require grad");
  return SparseConvMappedFunction::apply(feats, weight, in_index, out_index, offset_counts,
                                         num_out);
}

}  // namespace

TORCH_LIBRARY_IMPL(limoe, Autograd, m) {
  m.impl("sparse_conv3d_mapped", &sparse_conv3d_mapped_autograd);
}

}  // namespace limoe::ops
