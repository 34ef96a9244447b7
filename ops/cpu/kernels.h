// CPU kernels of the torch.ops.limoe.* schemas, registered under the CPU dispatch key, plus the
// backward kernels the Autograd functions call. Not for: callers outside ops/ (use the public
// wrappers in ops/<op>.h, which go through the dispatcher).
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/util/Optional.h>
#include <c10/util/string_view.h>

#include <tuple>

namespace limoe::ops::cpu {

// The projections of range_project and frnet_project (docs/architecture.md §4 eq. 1).
inline constexpr double kPi = 3.14159265358979323846;

std::tuple<at::Tensor, at::Tensor> voxelize_cpu(const at::Tensor& points_xyz,
                                                const at::Tensor& batch,
                                                at::ArrayRef<double> voxel_size);

std::tuple<at::Tensor, at::Tensor, at::Tensor> range_project_cpu(const at::Tensor& points_xyz,
                                                                 int64_t H, int64_t W,
                                                                 double fov_up_deg,
                                                                 double fov_down_deg);

std::tuple<at::Tensor, at::Tensor> frnet_project_cpu(const at::Tensor& points_xyz, int64_t H, int64_t W,
                                                     double fov_up_deg, double fov_down_deg);
std::tuple<at::Tensor, at::Tensor> range_interpolate_cpu(const at::Tensor& points, const at::Tensor& batch, int64_t H,
                                                         int64_t W, double fov_up_deg, double fov_down_deg);

at::Tensor scatter_reduce_cpu(const at::Tensor& src, const at::Tensor& index, int64_t size,
                              c10::string_view reduce);
std::tuple<at::Tensor, at::Tensor> scatter_max_cpu(const at::Tensor& src, const at::Tensor& index,
                                                   int64_t size);
at::Tensor segment_mean_cpu(const at::Tensor& feats, const at::Tensor& segment_ids,
                            int64_t num_segments);
// grad_src[i] = grad_out[index[i]] / count(index[i]) (0 where index[i] < 0); `scale` false
// drops the division (the sum reduction).
at::Tensor scatter_mean_backward_cpu(const at::Tensor& grad_out, const at::Tensor& index,
                                     bool scale);
// grad_src[argmax[s, c], c] = grad_out[s, c]; rows that were never a maximum get 0.
at::Tensor scatter_max_backward_cpu(const at::Tensor& grad_out, const at::Tensor& argmax,
                                    int64_t num_rows);

// Trilinear devoxelization; the _forward form also returns what backward needs:
// neighbours [N, 8] int32 (voxel row or -1) and weights [N, 8] (dtype of voxel_feats,
// renormalised over the present voxels), corner c = 4 dx + 2 dy + dz.
at::Tensor devoxelize_cpu(const at::Tensor& voxel_feats, const at::Tensor& voxel_coords,
                          const at::Tensor& points, const at::Tensor& batch);
std::tuple<at::Tensor, at::Tensor, at::Tensor> devoxelize_forward_cpu(
    const at::Tensor& voxel_feats, const at::Tensor& voxel_coords, const at::Tensor& points,
    const at::Tensor& batch);
at::Tensor devoxelize_backward_cpu(const at::Tensor& grad_out, const at::Tensor& neighbours,
                                   const at::Tensor& weights, int64_t num_voxels);

std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor> build_kernel_map_cpu(
    const at::Tensor& coords, int64_t kernel, int64_t stride, int64_t dilation, bool transposed,
    const c10::optional<at::Tensor>& out_coords);

at::Tensor sparse_conv3d_mapped_cpu(const at::Tensor& feats, const at::Tensor& weight,
                                    const at::Tensor& in_index, const at::Tensor& out_index,
                                    const at::Tensor& offset_counts, int64_t num_out);
// Gradients of sparse_conv3d_mapped; an undefined result where its mask entry is false.
std::tuple<at::Tensor, at::Tensor> sparse_conv3d_mapped_backward_cpu(
    const at::Tensor& grad_out, const at::Tensor& feats, const at::Tensor& weight,
    const at::Tensor& in_index, const at::Tensor& out_index, const at::Tensor& offset_counts,
    bool need_feats, bool need_weight);

}  // namespace limoe::ops::cpu
