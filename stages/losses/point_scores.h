// Shared input handling of the per-point losses: class scores [N, C] or [B, C, *] with labels
// [N] or [B, *] flattened to rows, and label checks. Not for: any loss formula.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>

namespace limoe::stages::losses {

struct PointScores {
  at::Tensor scores;  // [M, C] floating: one row per point (pixel), classes along dim 1
  at::Tensor labels;  // [M] int64
};

// scores: [N, C] or [B, C, d1, ...] floating; labels: [N] or [B, d1, ...] integral with the
// shape of scores without dim 1. Every label must be in [0, C) or equal ignore_index (which may
// lie inside or outside [0, C)); anything else throws naming `what` and the bad value.
PointScores flatten_point_scores(const at::Tensor& scores, const at::Tensor& labels,
                                 int64_t ignore_index, const std::string& what);

// Rows whose label is not ignore_index.
PointScores drop_ignored(const PointScores& in, int64_t ignore_index);

// A zero scalar that is still connected to `x` in the graph, so backward() on a loss with no
// counted points works and gives zero gradients instead of an error.
at::Tensor connected_zero(const at::Tensor& x);

}  // namespace limoe::stages::losses
