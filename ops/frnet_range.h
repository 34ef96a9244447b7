// FRNet's own float32 range view (docs/interop.md): limoe::frnet_project, the pixel of every
// point as FRNet's preprocessor computes it, and limoe::range_interpolate, FRNet's
// RangeInterpolation (new points in the holes of a finer range image). Not for: our own range
// view in double precision (range_project.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <tuple>

namespace limoe::ops {

// points_xyz [N, 3] float32. In float32, op by op as FRNet does it:
//   d = |xyz|, yaw = -atan2(y, x), pitch = asin(z / d),
//   col = floor(0.5 (yaw / pi + 1) W), row = floor((1 - (pitch + |fov_down|) / fov) H),
// fov = |fov_up| + |fov_down| in radians, each clamped to the image. Returns rows, cols [N] int64.
// A point at the origin (d = 0) or a non-finite point raises an error naming its row.
std::tuple<at::Tensor, at::Tensor> frnet_project(const at::Tensor& points_xyz, int64_t H, int64_t W,
                                                 double fov_up_deg, double fov_down_deg);

// points [N, C >= 3] float32, batch [N] int64 (scan of each point). Per scan: every point is
// projected (frnet_project) onto an H x W image; the nearest point owns its pixel (ties: the lower
// index); as in FRNet, the pixel owned by the scan's first point counts as empty. Each empty pixel
// whose left and right neighbours (same row, no wrap) are owned gets a new point: the float32 mean
// of the two owners' rows (all C columns). Returns (points [N + M, C], batch [N + M]): the input
// rows unchanged first, then the new points scan by scan in row-major pixel order.
std::tuple<at::Tensor, at::Tensor> range_interpolate(const at::Tensor& points, const at::Tensor& batch, int64_t H,
                                                     int64_t W, double fov_up_deg, double fov_down_deg);

}  // namespace limoe::ops
