#include "stages/losses/point_scores.h"

#include <ATen/ATen.h>

namespace limoe::stages::losses {

PointScores flatten_point_scores(const at::Tensor& scores, const at::Tensor& labels,
                                 int64_t ignore_index, const std::string& what) {
  TORCH_CHECK(scores.defined() && labels.defined(), what, ": scores and labels must be defined");
  TORCH_CHECK(scores.is_floating_point(), what, ": scores must be floating point, got ",
              scores.scalar_type());
  TORCH_CHECK(scores.dim() >= 2, what, ": scores must be [N, C] or [B, C, ...], got ",
              scores.sizes());
  TORCH_CHECK(!labels.is_floating_point() && labels.scalar_type() != at::kBool, what,
              ": labels must be integral, got ", labels.scalar_type());
  std::vector<int64_t> expect(scores.sizes().begin(), scores.sizes().end());
  expect.erase(expect.begin() + 1);
  TORCH_CHECK(labels.sizes() == at::IntArrayRef(expect), what, ": labels must have shape ",
              at::IntArrayRef(expect), " for scores ", scores.sizes(), ", got ", labels.sizes());
  const int64_t c = scores.size(1);
  TORCH_CHECK(c > 0, what, ": scores have no classes (size of dim 1 is 0)");
  PointScores out;
  out.scores = scores.dim() == 2 ? scores : scores.movedim(1, -1).reshape({-1, c});
  out.labels = labels.reshape({-1}).to(at::kLong);
  if (out.labels.numel() > 0) {
    const at::Tensor bad = (out.labels < 0).logical_or(out.labels >= c)
                               .logical_and(out.labels != ignore_index);
    if (bad.any().item<bool>()) {
      const int64_t v = out.labels.masked_select(bad)[0].item<int64_t>();
      TORCH_CHECK(false, what, ": label ", v, " is outside [0, ", c, ") and is not the ignore index ",
                  ignore_index);
    }
  }
  return out;
}

PointScores drop_ignored(const PointScores& in, int64_t ignore_index) {
  const at::Tensor keep = (in.labels != ignore_index).nonzero().squeeze(1);
  if (keep.numel() == in.labels.numel()) return in;
  return PointScores{in.scores.index_select(0, keep), in.labels.index_select(0, keep)};
}

at::Tensor connected_zero(const at::Tensor& x) { return x.sum() * 0.0; }

}  // namespace limoe::stages::losses
