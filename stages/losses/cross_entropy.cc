#include "stages/losses/cross_entropy.h"

#include "stages/losses/point_scores.h"

#include <ATen/ATen.h>

namespace limoe::stages::losses {

at::Tensor cross_entropy(const at::Tensor& logits, const at::Tensor& labels, int64_t ignore_index,
                         const at::Tensor& class_weights) {
  const PointScores all = flatten_point_scores(logits, labels, ignore_index, "cross_entropy");
  const int64_t c = all.scores.size(1);
  if (class_weights.defined()) {
    TORCH_CHECK(class_weights.dim() == 1 && class_weights.size(0) == c,
                "cross_entropy: class_weights must be [", c, "], got ", class_weights.sizes());
    TORCH_CHECK(class_weights.is_floating_point(),
                "cross_entropy: class_weights must be floating point, got ",
                class_weights.scalar_type());
  }
  const PointScores pts = drop_ignored(all, ignore_index);
  if (pts.labels.numel() == 0) return connected_zero(logits);
  const at::Tensor nll =
      -at::log_softmax(pts.scores, 1).gather(1, pts.labels.unsqueeze(1)).squeeze(1);
  if (!class_weights.defined()) return nll.mean();
  const at::Tensor w = class_weights.to(nll.scalar_type()).index_select(0, pts.labels);
  const at::Tensor denom = w.sum();
  if (denom.item<double>() == 0.0) return connected_zero(logits);
  return (w * nll).sum() / denom;
}

}  // namespace limoe::stages::losses
