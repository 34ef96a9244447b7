#include "stages/losses/lovasz_softmax.h"

#include "stages/losses/point_scores.h"

#include <ATen/ATen.h>

namespace limoe::stages::losses {

at::Tensor lovasz_grad(const at::Tensor& gt_sorted) {
  TORCH_CHECK(gt_sorted.dim() == 1 || gt_sorted.dim() == 2,
              "lovasz_grad: gt_sorted must be [M] or [K, M], got ", gt_sorted.sizes());
  const int64_t m = gt_sorted.size(-1);
  if (m == 0) return gt_sorted.clone();
  const at::Tensor total = gt_sorted.sum(-1, /*keepdim=*/true);
  const at::Tensor inter = total - gt_sorted.cumsum(-1);
  // union >= 1 everywhere: either the class has a point (total >= 1) or cumsum(1 - g)_k = k.
  const at::Tensor uni = total + (1.0 - gt_sorted).cumsum(-1);
  const at::Tensor jac = 1.0 - inter / uni;
  if (m == 1) return jac;
  return at::cat({jac.narrow(-1, 0, 1), jac.narrow(-1, 1, m - 1) - jac.narrow(-1, 0, m - 1)}, -1);
}

at::Tensor lovasz_softmax_from_probs(const at::Tensor& probs, const at::Tensor& labels,
                                     int64_t ignore_index) {
  const PointScores pts = drop_ignored(
      flatten_point_scores(probs, labels, ignore_index, "lovasz_softmax"), ignore_index);
  if (pts.labels.numel() == 0) return connected_zero(probs);
  const int64_t c = pts.scores.size(1);
  // Only the K present classes are sorted, one contiguous row each ([K, M]).
  const at::Tensor present = (at::bincount(pts.labels, {}, c) > 0).nonzero().squeeze(1);
  const at::Tensor fg =
      pts.labels.unsqueeze(0).eq(present.unsqueeze(1)).to(pts.scores.scalar_type());  // [K, M]
  const at::Tensor err = (fg - pts.scores.t().index_select(0, present)).abs();
  // The order of tied errors does not matter: tied errors share the sum of their weights.
  const at::Tensor perm = std::get<1>(at::sort(err.detach(), -1, /*descending=*/true));
  const at::Tensor per_class = (err.gather(1, perm) * lovasz_grad(fg.gather(1, perm))).sum(1);
  return per_class.mean();
}

at::Tensor lovasz_softmax(const at::Tensor& logits, const at::Tensor& labels, int64_t ignore_index) {
  TORCH_CHECK(logits.dim() >= 2, "lovasz_softmax: logits must be [N, C] or [B, C, ...], got ",
              logits.sizes());
  return lovasz_softmax_from_probs(at::softmax(logits, 1), labels, ignore_index);
}

}  // namespace limoe::stages::losses
