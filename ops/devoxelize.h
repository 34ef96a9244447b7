// limoe::devoxelize: trilinear interpolation of voxel features at points (SPVCNN's voxel ->
// point path). Not for: nearest-voxel gathers (index voxel features with voxelize's inverse).
#pragma once

#include <ATen/core/Tensor.h>

namespace limoe::ops {

// voxel_feats [M, C] float32|float64; voxel_coords [M, 4] int32 (b, x, y, z), unique; points
// [N, 3] float32|float64 in voxel units (the voxel at integer c sits at position c); batch [N]
// int64. Each point interpolates among the voxels of its batch at floor(p) + {0, 1}^3 with
// trilinear weights; absent voxels (and zero weights) drop out and the rest is renormalised to
// sum 1; no present neighbour gives 0. Returns [N, C] (dtype of voxel_feats). Differentiable in
// voxel_feats. Bit-identical for any thread count.
at::Tensor devoxelize(const at::Tensor& voxel_feats, const at::Tensor& voxel_coords,
                      const at::Tensor& points, const at::Tensor& batch);

}  // namespace limoe::ops
