#include "stages/losses/lovasz_softmax.h"

#include "stages/losses/point_scores.h"

#include <ATen/ATen.h>

namespace limoe::stages::losses {

at::Tensor lovasz_grad(const at::Tensor& gt_sorted) {
  TORCH_CHECK(gt_sorted.dim() == 1 || gt_sorted.dim() == 2,
              "lovasz_grad: gt_sorted must be [M] or [M, K], got ", gt_sorted.sizes());
  if (gt_sorted.size(0) == 0) return gt_sorted.clone();
  const at::Tensor total = gt_sorted.sum(0, /*keepdim=*/true);
  const at::Tensor inter = total - gt_sorted.cumsum(0);
  // union >= 1 everywhere: either the class has a point (total >= 1) or cumsum(1 - g)_k = k.
  const at::Tensor uni = total + (1.0 - gt_sorted).cumsum(0);
  const at::Tensor jac = 1.0 - inter / uni;
  const int64_t m = gt_sorted.size(0);
  if (m == 1) return jac;
  return at::cat({jac.narrow(0, 0, 1), jac.narrow(0, 1, m - 1) - jac.narrow(0, 0, m - 1)}, 0);
}

at::Tensor lovasz_softmax_from_probs(const at::Tensor& probs, const at::Tensor& labels,
                                     int64_t ignore_index) {
  const PointScores pts = drop_ignored(
      flatten_point_scores(probs, labels, ignore_index, "lovasz_softmax"), ignore_index);
  if (pts.labels.numel() == 0) return connected_zero(probs);
  const int64_t c = pts.scores.size(1);
  // All classes at once, one column each; absent classes are dropped at the end.
  const at::Tensor fg = at::one_hot(pts.labels, c).to(pts.scores.scalar_type());
  const at::Tensor err = (fg - pts.scores).abs();
  const at::Tensor perm = std::get<1>(at::sort(err.detach(), 0, /*descending=*/true));
  const at::Tensor err_sorted = err.gather(0, perm);
  const at::Tensor fg_sorted = fg.gather(0, perm);
  const at::Tensor per_class = (err_sorted * lovasz_grad(fg_sorted)).sum(0);
  const at::Tensor present = (fg.sum(0) > 0).nonzero().squeeze(1);
  return per_class.index_select(0, present).mean();
}

at::Tensor lovasz_softmax(const at::Tensor& logits, const at::Tensor& labels, int64_t ignore_index) {
  TORCH_CHECK(logits.dim() >= 2, "lovasz_softmax: logits must be [N, C] or [B, C, ...], got ",
              logits.sizes());
  return lovasz_softmax_from_probs(at::softmax(logits, 1), labels, ignore_index);
}

}  // namespace limoe::stages::losses
