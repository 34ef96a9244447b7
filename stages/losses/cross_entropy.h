// Cross-entropy with an ignore index and optional class weights (every view's CE term in SMS,
// fine-tuning and probing). Not for: contrastive losses (contrastive_loss.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace limoe::stages::losses {

// logits: [N, C] or [B, C, d1, ...] floating: unnormalised class scores.
// labels: [N] or [B, d1, ...] integral: class ids in [0, C), or ignore_index (skipped).
// class_weights: undefined, or [C] floating: w_c.
// Returns the scalar  sum_i w_{y_i} * (-log softmax(logits_i)[y_i]) / sum_i w_{y_i}  over the
// non-ignored points (w = 1 without weights, i.e. the plain mean), as torch's CrossEntropyLoss
// with reduction "mean". No counted point (or a zero weight sum) gives 0, connected to the graph,
// never NaN. A label outside [0, C) that is not ignore_index throws.
at::Tensor cross_entropy(const at::Tensor& logits, const at::Tensor& labels, int64_t ignore_index,
                         const at::Tensor& class_weights = at::Tensor());

// The same sum with the denominator of mmdet's CrossEntropyLoss(avg_non_ignore=False), which FRNet's
// frustum heads use: the number of ALL label entries, ignored ones included (they add 0), i.e.
// sum_i w_{y_i} * nll_i / N over the non-ignored i, N = labels.numel() (w = 1 without weights; the
// weights are NOT in the denominator). No entry gives 0, connected to the graph.
at::Tensor cross_entropy_over_all(const at::Tensor& logits, const at::Tensor& labels,
                                  int64_t ignore_index,
                                  const at::Tensor& class_weights = at::Tensor());

}  // namespace limoe::stages::losses
