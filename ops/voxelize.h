// limoe::voxelize: unique voxels of a batch of point clouds and the point -> voxel map.
// Not for: voxel features (average them with scatter_reduce / segment_mean over `inverse`).
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <tuple>

namespace limoe::ops {

// points_xyz [N, 3] float32|float64: positions (any frame; cylindrical callers pass (rho, phi,
//   z)); batch [N] int64: scan of each point, in [0, 4095]; voxel_size: edge per axis, > 0.
// Returns coords [M, 4] int32 (b, floor(x/sx), floor(y/sy), floor(z/sz)) unique and sorted by
// (b, x, y, z), and inverse [N] int64: row of coords holding each point. The floor is taken in
// double. Non-finite points or voxel coordinates outside [-65536, 65535] raise an error.
std::tuple<at::Tensor, at::Tensor> voxelize(const at::Tensor& points_xyz, const at::Tensor& batch,
                                            std::array<double, 3> voxel_size);

}  // namespace limoe::ops
