// Schema and dispatcher wrapper of limoe::devoxelize (kernels: cpu/devoxelize_kernel.cc,
// autograd/devoxelize_autograd.cc).
#include "ops/devoxelize.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace limoe::ops {

TORCH_LIBRARY_FRAGMENT(limoe, m) {
  m.def("devoxelize(Tensor voxel_feats, Tensor voxel_coords, Tensor points, Tensor batch) -> Tensor");
}

at::Tensor devoxelize(const at::Tensor& voxel_feats, const at::Tensor& voxel_coords,
                      const at::Tensor& points, const at::Tensor& batch) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("limoe::devoxelize", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&,
                                               const at::Tensor&, const at::Tensor&)>();
  return op.call(voxel_feats, voxel_coords, points, batch);
}

}  // namespace limoe::ops
