// Autograd kernel of limoe::devoxelize: the forward keeps the interpolation weights so backward
// only scatters (grouped by voxel, fixed order). Differentiable in voxel_feats only: positions
// move the weights, but the contract does not ask for that gradient.
#include <ATen/ATen.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/library.h>

#include "ops/cpu/kernels.h"

namespace limoe::ops {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

class DevoxelizeFunction : public torch::autograd::Function<DevoxelizeFunction> {
 public:
  static at::Tensor forward(AutogradContext* ctx, const at::Tensor& voxel_feats,
                            const at::Tensor& voxel_coords, const at::Tensor& points,
                            const at::Tensor& batch) {
    at::AutoDispatchBelowADInplaceOrView guard;
    // CPU is the only backend; calling the kernel directly (not through the dispatcher) lets
    // it hand back the weights as well as the output.
    auto [out, neighbours, weights] =
        cpu::devoxelize_forward_cpu(voxel_feats, voxel_coords, points, batch);
    ctx->save_for_backward({neighbours, weights});
    ctx->saved_data["num_voxels"] = voxel_feats.size(0);
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const variable_list saved = ctx->get_saved_variables();
    const int64_t num_voxels = ctx->saved_data["num_voxels"].toInt();
    at::Tensor grad = cpu::devoxelize_backward_cpu(grads[0], saved[0], saved[1], num_voxels);
    return {grad, at::Tensor(), at::Tensor(), at::Tensor()};
  }
};

at::Tensor devoxelize_autograd(const at::Tensor& voxel_feats, const at::Tensor& voxel_coords,
                               const at::Tensor& points, const at::Tensor& batch) {
  return DevoxelizeFunction::apply(voxel_feats, voxel_coords, points, batch);
}

}  // namespace

TORCH_LIBRARY_IMPL(limoe, Autograd, m) { m.impl("devoxelize", &devoxelize_autograd); }

}  // namespace limoe::ops
