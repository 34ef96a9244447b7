// Lovasz-Softmax loss (Berman et al., CVPR 2018) over the classes present in the labels, as the
// range and voxel terms of SMS use it. Not for: the boundary loss (boundary_loss.h) or CE.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace limoe::stages::losses {

// probs: [N, C] or [B, C, d1, ...] floating: class probabilities (softmax over dim 1).
// labels: [N] or [B, d1, ...] integral: class ids in [0, C) or ignore_index.
// All points of the batch are pooled (no per-image mean). Ignored points are removed; for every
// class c present among the remaining labels: e_i = |[y_i = c] - p_i(c)|, sorted descending with
// the indicator g permuted alike, G = sum g, J_k = 1 - (G - cumsum(g)_k) / (G + cumsum(1-g)_k),
// w_1 = J_1, w_k = J_k - J_{k-1}, loss_c = sum_k e_k w_k. Returns the mean over present classes;
// 0 (connected to the graph) when no point is counted. Differentiable in probs (the sorted order
// is treated as a constant, which is exact almost everywhere).
at::Tensor lovasz_softmax_from_probs(const at::Tensor& probs, const at::Tensor& labels,
                                     int64_t ignore_index);

// The same on logits: softmax over dim 1 first (what a caller holding raw head outputs wants).
at::Tensor lovasz_softmax(const at::Tensor& logits, const at::Tensor& labels, int64_t ignore_index);

// The gradient weights w of sorted indicators: gt_sorted [M] or [K, M] floating (each row
// sorted by its errors, descending) -> same shape. Exposed for tests.
at::Tensor lovasz_grad(const at::Tensor& gt_sorted);

}  // namespace limoe::stages::losses
