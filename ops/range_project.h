// limoe::range_project: the range-view pixel of every point (docs/architecture.md §4 eq. 1).
// Not for: building the range image itself (scatter point features into [B, C, H, W] with the
// returned rows/cols).
#pragma once

#include <ATen/core/Tensor.h>

#include <tuple>

namespace limoe::ops {

// points_xyz [N, 3] float32|float64: LiDAR-frame positions. With d = |xyz|,
//   u = 0.5 (1 - atan2(y, x) / pi) W,   v = (1 - (asin(z / d) + |fov_down|) / fov) H,
// fov = |fov_up| + |fov_down| (degrees in, fov_down usually negative); floor, clamp to the
// image. Returns rows [N] int64 (from v), cols [N] int64 (from u), depth [N] (dtype of input) = d.
// A point at the origin gets pitch 0. Non-finite points raise an error.
std::tuple<at::Tensor, at::Tensor, at::Tensor> range_project(const at::Tensor& points_xyz,
                                                             int64_t H, int64_t W,
                                                             double fov_up_deg,
                                                             double fov_down_deg);

}  // namespace limoe::ops
