// CPU kernel of limoe::segment_mean: mean of the rows of each segment (superpixel / superpoint
// pooling); ids < 0 are skipped. Its backward is scatter_mean_backward_cpu.
#include <ATen/ATen.h>
#include <torch/library.h>

#include "ops/cpu/checks.h"
#include "ops/cpu/kernels.h"
#include "ops/cpu/segments.h"

namespace limoe::ops::cpu {

at::Tensor segment_mean_cpu(const at::Tensor& feats, const at::Tensor& segment_ids,
                            int64_t num_segments) {
  constexpr const char* kSegOp = "limoe::segment_mean";
  TORCH_CHECK(feats.defined() && (feats.dim() == 1 || feats.dim() == 2), kSegOp,
              ": feats must have shape [N] or [N, C], got ", detail::describe(feats));
  TORCH_CHECK(feats.device().is_cpu(), kSegOp, ": feats must be a CPU tensor");
  detail::check_floating(feats, kSegOp, "feats");
  detail::check_shape(segment_ids, kSegOp, "segment_ids", {feats.size(0)});
  detail::check_dtype(segment_ids, kSegOp, "segment_ids", at::kLong);
  TORCH_CHECK(num_segments >= 0, kSegOp, ": num_segments must be >= 0, got ", num_segments);
  const at::Tensor f2 = detail::as_matrix(feats);
  const detail::RowGroups g =
      detail::group_rows(segment_ids, num_segments, true, kSegOp, "segment_ids");
  at::Tensor out = detail::grouped_sum(f2, g, num_segments, true);
  return feats.dim() == 1 ? out.squeeze(1) : out;
}

TORCH_LIBRARY_IMPL(limoe, CPU, m) { m.impl("segment_mean", &segment_mean_cpu); }

}  // namespace limoe::ops::cpu
