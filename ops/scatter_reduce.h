// limoe::scatter_reduce (sum | mean | max of rows into targets) and limoe::scatter_max (max with
// its argmax, for FRNet's per-frustum pooling). Not for: segments with ids < 0 to skip (use
// segment_mean) or sorted-segment reductions of other kinds.
#pragma once

#include <ATen/core/Tensor.h>

#include <string>
#include <tuple>

namespace limoe::ops {

// src [N, C] (or [N]) float32|float64; index [N] int64 in [0, size): target row of each row.
// Returns [size, C] (or [size]): the sum, mean or max (reduce = "sum" | "mean" | "max") of the
// rows of each target; a target with no row gives 0. Differentiable in src: sum/mean spread the
// gradient back, max routes it to the argmax row (ties: lowest row). Bit-identical for any
// thread count.
at::Tensor scatter_reduce(const at::Tensor& src, const at::Tensor& index, int64_t size,
                          const std::string& reduce);

// As scatter_reduce(..., "max"), plus argmax [size, C] (or [size]) int64: the row that gave
// each maximum (lowest row on ties, the first NaN if any), -1 for an empty target.
std::tuple<at::Tensor, at::Tensor> scatter_max(const at::Tensor& src, const at::Tensor& index,
                                               int64_t size);

}  // namespace limoe::ops
