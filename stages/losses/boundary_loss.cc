#include "stages/losses/boundary_loss.h"

#include <ATen/ATen.h>

namespace limoe::stages::losses {
namespace {

constexpr double kEps = 1e-7;

void check_inputs(const at::Tensor& scores, const at::Tensor& labels, const char* what) {
  TORCH_CHECK(scores.defined() && labels.defined(), what, ": inputs must be defined");
  TORCH_CHECK(scores.dim() == 4, what, ": expected [B, C, H, W] range images, got ",
              scores.sizes());
  TORCH_CHECK(scores.is_floating_point(), what, ": scores must be floating point, got ",
              scores.scalar_type());
  TORCH_CHECK(!labels.is_floating_point() && labels.scalar_type() != at::kBool, what,
              ": labels must be integral, got ", labels.scalar_type());
  TORCH_CHECK(labels.dim() == 3 && labels.size(0) == scores.size(0) &&
                  labels.size(1) == scores.size(2) && labels.size(2) == scores.size(3),
              what, ": labels must be [B, H, W] = [", scores.size(0), ", ", scores.size(2), ", ",
              scores.size(3), "], got ", labels.sizes());
}

// maxpool3x3(a) - a, with a = 1 - x. `valid` (undefined = all valid) [B, 1, H, W] bool: invalid
// pixels are kept out of every window by a value below any valid one (a is in [0, 1]) and their
// own boundary value is zeroed.
at::Tensor boundary_map(const at::Tensor& x, const at::Tensor& valid) {
  at::Tensor a = 1.0 - x;
  if (valid.defined()) a = at::where(valid, a, at::full({}, -1.0, a.options()));
  at::Tensor b = at::max_pool2d(a, {3, 3}, {1, 1}, {1, 1}) - a;
  if (valid.defined()) b = b * valid.to(b.scalar_type());
  return b;
}

// Mean over (b, c) of 1 - BF1 of the boundary maps yb, pb [B, C, H, W].
at::Tensor mean_one_minus_bf1(const at::Tensor& yb, const at::Tensor& pb) {
  const at::Tensor inter = (pb * yb).sum({2, 3});
  const at::Tensor prec = inter / (pb.sum({2, 3}) + kEps);
  const at::Tensor rec = inter / (yb.sum({2, 3}) + kEps);
  const at::Tensor bf1 = 2.0 * prec * rec / (prec + rec + kEps);
  return (1.0 - bf1).mean();
}

// Throws naming the first id outside [0, limit).
void check_boundary_ids(const at::Tensor& ids, int64_t limit, int64_t c, int64_t ignore_index) {
  if (ids.numel() == 0) return;
  const at::Tensor bad = (ids < 0).logical_or(ids >= limit);
  if (bad.any().item<bool>()) {
    TORCH_CHECK(false, "boundary_loss: label ", ids.masked_select(bad)[0].item<int64_t>(),
                " is outside [0, ", c, ") and is not the ignore index ", ignore_index);
  }
}

}  // namespace

at::Tensor boundary_loss_from_probs(const at::Tensor& probs, const at::Tensor& labels,
                                    int64_t ignore_index) {
  check_inputs(probs, labels, "boundary_loss");
  if (probs.numel() == 0) return probs.sum() * 0.0;
  const int64_t c = probs.size(1);
  const at::Tensor lab = labels.to(at::kLong);
  const bool ignore_is_class = ignore_index >= 0 && ignore_index < c;
  at::Tensor valid;  // [B, 1, H, W] bool, undefined when every pixel counts
  at::Tensor ids = lab;
  if (!ignore_is_class) {
    const at::Tensor v = lab != ignore_index;
    if (!v.all().item<bool>()) {
      valid = v.unsqueeze(1);
      ids = at::where(v, lab, at::zeros_like(lab));
    }
  }
  check_boundary_ids(ids, c, c, ignore_index);
  const at::Tensor y = at::one_hot(ids, c).permute({0, 3, 1, 2}).to(probs.scalar_type());
  return mean_one_minus_bf1(boundary_map(y, valid), boundary_map(probs, valid));
}

at::Tensor boundary_loss_unlabelled_as_class_from_probs(const at::Tensor& probs,
                                                        const at::Tensor& labels,
                                                        int64_t ignore_index) {
  check_inputs(probs, labels, "boundary_loss");
  const int64_t c = probs.size(1);
  TORCH_CHECK(ignore_index < 0 || ignore_index >= c, "boundary_loss: ignore index ", ignore_index,
              " lies inside [0, ", c, "); the unlabelled-as-class form needs it outside");
  if (probs.numel() == 0) return probs.sum() * 0.0;
  const at::Tensor lab = labels.to(at::kLong);
  const at::Tensor ids = at::where(lab == ignore_index, at::full_like(lab, c), lab);
  check_boundary_ids(ids, c + 1, c, ignore_index);
  // One-hot over C + 1 classes, keeping the C predicted channels: unlabelled pixels are 0 in each.
  const at::Tensor y = at::one_hot(ids, c + 1)
                           .narrow(3, 0, c)
                           .permute({0, 3, 1, 2})
                           .to(probs.scalar_type());
  return mean_one_minus_bf1(boundary_map(y, at::Tensor()), boundary_map(probs, at::Tensor()));
}

at::Tensor boundary_loss_unlabelled_as_class(const at::Tensor& logits, const at::Tensor& labels,
                                             int64_t ignore_index) {
  check_inputs(logits, labels, "boundary_loss");
  return boundary_loss_unlabelled_as_class_from_probs(at::softmax(logits, 1), labels, ignore_index);
}

at::Tensor boundary_loss(const at::Tensor& logits, const at::Tensor& labels, int64_t ignore_index) {
  check_inputs(logits, labels, "boundary_loss");
  return boundary_loss_from_probs(at::softmax(logits, 1), labels, ignore_index);
}

}  // namespace limoe::stages::losses
