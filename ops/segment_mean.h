// limoe::segment_mean: mean of the rows of each segment (superpixel / superpoint pooling of the
// stage-1 loss). Not for: other reductions (scatter_reduce) or targets that must all be valid.
#pragma once

#include <ATen/core/Tensor.h>

namespace limoe::ops {

// feats [N, C] (or [N]) float32|float64; segment_ids [N] int64 in [-inf, num_segments): ids < 0
// are skipped. Returns [num_segments, C] (or [num_segments]); an empty segment gives 0.
// Differentiable in feats. Bit-identical for any thread count.
at::Tensor segment_mean(const at::Tensor& feats, const at::Tensor& segment_ids,
                        int64_t num_segments);

}  // namespace limoe::ops
