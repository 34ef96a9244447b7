// Autograd kernel of limoe::segment_mean: backward gives each kept row its segment's gradient
// divided by the segment size; skipped rows (id < 0) get 0.
#include <ATen/ATen.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/library.h>

#include "ops/autograd/dispatch_below.h"
#include "ops/cpu/kernels.h"

namespace limoe::ops {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

class SegmentMeanFunction : public torch::autograd::Function<SegmentMeanFunction> {
 public:
  static at::Tensor forward(AutogradContext* ctx, const at::Tensor& feats,
                            const at::Tensor& segment_ids, int64_t num_segments) {
    at::AutoDispatchBelowADInplaceOrView guard;
    static const auto op =
        detail::typed_op<at::Tensor(const at::Tensor&, const at::Tensor&, int64_t)>(
            "limoe::segment_mean");
    at::Tensor out = op.call(feats, segment_ids, num_segments);
    ctx->save_for_backward({segment_ids});
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const at::Tensor ids = ctx->get_saved_variables()[0];
    return {cpu::scatter_mean_backward_cpu(grads[0], ids, true), at::Tensor(), at::Tensor()};
  }
};

at::Tensor segment_mean_autograd(const at::Tensor& feats, const at::Tensor& segment_ids,
                                 int64_t num_segments) {
  return SegmentMeanFunction::apply(feats, segment_ids, num_segments);
}

}  // namespace

TORCH_LIBRARY_IMPL(limoe, Autograd, m) { m.impl("segment_mean", &segment_mean_autograd); }

}  // namespace limoe::ops
