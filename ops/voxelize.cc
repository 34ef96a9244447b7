// Schema and dispatcher wrapper of limoe::voxelize (kernel: cpu/voxelize_kernel.cc).
#include "ops/voxelize.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace limoe::ops {

TORCH_LIBRARY_FRAGMENT(limoe, m) {
  m.def("voxelize(Tensor points_xyz, Tensor batch, float[3] voxel_size) -> (Tensor, Tensor)");
}

std::tuple<at::Tensor, at::Tensor> voxelize(const at::Tensor& points_xyz, const at::Tensor& batch,
                                            std::array<double, 3> voxel_size) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("limoe::voxelize", "")
          .typed<std::tuple<at::Tensor, at::Tensor>(const at::Tensor&, const at::Tensor&,
                                                    at::ArrayRef<double>)>();
  return op.call(points_xyz, batch, at::ArrayRef<double>(voxel_size.data(), 3));
}

}  // namespace limoe::ops
