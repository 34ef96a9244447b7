// Schema and dispatcher wrapper of limoe::range_project (kernel: cpu/range_project_kernel.cc).
#include "ops/range_project.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace limoe::ops {

TORCH_LIBRARY_FRAGMENT(limoe, m) {
  m.def(
      "range_project(Tensor points_xyz, int H, int W, float fov_up_deg, float fov_down_deg) -> "
      "(Tensor rows, Tensor cols, Tensor depth)");
}

std::tuple<at::Tensor, at::Tensor, at::Tensor> range_project(const at::Tensor& points_xyz,
                                                             int64_t H, int64_t W,
                                                             double fov_up_deg,
                                                             double fov_down_deg) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("limoe::range_project", "")
          .typed<std::tuple<at::Tensor, at::Tensor, at::Tensor>(const at::Tensor&, int64_t,
                                                                int64_t, double, double)>();
  return op.call(points_xyz, H, W, fov_up_deg, fov_down_deg);
}

}  // namespace limoe::ops
