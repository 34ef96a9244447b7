// Schemas and dispatcher wrappers of limoe::frnet_project and limoe::range_interpolate
// (kernels: cpu/frnet_range_kernel.cc).
#include "ops/frnet_range.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace limoe::ops {

TORCH_LIBRARY_FRAGMENT(limoe, m) {
  m.def("frnet_project(Tensor points_xyz, int H, int W, float fov_up_deg, float fov_down_deg) -> (Tensor rows, Tensor cols)");
  m.def(
      "range_interpolate(Tensor points, Tensor batch, int H, int W, float fov_up_deg, float fov_down_deg) -> "
      "(Tensor points, Tensor batch)");
}

std::tuple<at::Tensor, at::Tensor> frnet_project(const at::Tensor& points_xyz, int64_t H, int64_t W,
                                                 double fov_up_deg, double fov_down_deg) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("limoe::frnet_project", "")
                             .typed<std::tuple<at::Tensor, at::Tensor>(const at::Tensor&, int64_t, int64_t, double, double)>();
  return op.call(points_xyz, H, W, fov_up_deg, fov_down_deg);
}

std::tuple<at::Tensor, at::Tensor> range_interpolate(const at::Tensor& points, const at::Tensor& batch, int64_t H,
                                                     int64_t W, double fov_up_deg, double fov_down_deg) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("limoe::range_interpolate", "")
          .typed<std::tuple<at::Tensor, at::Tensor>(const at::Tensor&, const at::Tensor&, int64_t, int64_t, double, double)>();
  return op.call(points, batch, H, W, fov_up_deg, fov_down_deg);
}

}  // namespace limoe::ops
