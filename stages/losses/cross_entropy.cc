#include "stages/losses/cross_entropy.h"

#include "stages/losses/point_scores.h"

#include <ATen/ATen.h>

namespace limoe::stages::losses {
namespace {

void check_ce_weights(const at::Tensor& class_weights, int64_t c) {
  if (!class_weights.defined()) return;
  TORCH_CHECK(class_weights.dim() == 1 && class_weights.size(0) == c,
              "cross_entropy: class_weights must be [", c, "], got ", class_weights.sizes());
  TORCH_CHECK(class_weights.is_floating_point(),
              "cross_entropy: class_weights must be floating point, got ",
              class_weights.scalar_type());
}

}  // namespace

at::Tensor cross_entropy(const at::Tensor& logits, const at::Tensor& labels, int64_t ignore_index,
                         const at::Tensor& class_weights) {
  const PointScores all = flatten_point_scores(logits, labels, ignore_index, "cross_entropy");
  check_ce_weights(class_weights, all.scores.size(1));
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

at::Tensor cross_entropy_over_all(const at::Tensor& logits, const at::Tensor& labels,
                                  int64_t ignore_index, const at::Tensor& class_weights) {
  const PointScores all = flatten_point_scores(logits, labels, ignore_index, "cross_entropy");
  check_ce_weights(class_weights, all.scores.size(1));
  const int64_t n_all = all.labels.numel();
  const PointScores pts = drop_ignored(all, ignore_index);
  if (pts.labels.numel() == 0) return connected_zero(logits);
  at::Tensor nll = -at::log_softmax(pts.scores, 1).gather(1, pts.labels.unsqueeze(1)).squeeze(1);
  if (class_weights.defined())
    nll = nll * class_weights.to(nll.scalar_type()).index_select(0, pts.labels);
  return nll.sum() / static_cast<double>(n_all);
}

}  // namespace limoe::stages::losses
