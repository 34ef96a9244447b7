// limoe::sparse_conv3d: one-call sparse convolution (builds its kernel map on every call).
// Not for: networks that run several convs on the same coordinates (build the map once with
// ops/kernel_map.h and call sparse_conv3d_mapped).
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/util/Optional.h>

#include <tuple>

namespace limoe::ops {

// feats [N, Cin] float32|float64: features of the rows of coords; coords [N, 4] int32 (b, x, y,
// z), unique; weight [K^3, Cin, Cout] (offset order of docs/architecture.md §5); kernel, stride, dilation,
// transposed and out_coords as in build_kernel_map. Returns (out_feats [M_out, Cout], out_coords
// [M_out, 4] int32). Equals dense conv3d (stride s, padding (K-1)/2 [K odd], dilation d) or
// conv_transpose3d read at out_coords. Differentiable in feats and weight.
std::tuple<at::Tensor, at::Tensor> sparse_conv3d(const at::Tensor& feats, const at::Tensor& coords,
                                                 const at::Tensor& weight, int64_t kernel,
                                                 int64_t stride, int64_t dilation,
                                                 bool transposed,
                                                 const c10::optional<at::Tensor>& out_coords);

}  // namespace limoe::ops
