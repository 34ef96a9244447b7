#include "stages/losses/contrastive_loss.h"

#include <ATen/ATen.h>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace limoe::stages::losses {

ContrastiveForm parse_contrastive_form(const std::string& name) {
  if (name == "released") return ContrastiveForm::kReleased;
  if (name == "paper_eq3") return ContrastiveForm::kPaperEq3;
  throw std::runtime_error("contrastive loss form: unknown value \"" + name +
                           "\" (expected released | paper_eq3)");
}

std::string to_string(ContrastiveForm form) {
  return form == ContrastiveForm::kReleased ? "released" : "paper_eq3";
}

at::Tensor contrastive_loss(const at::Tensor& k, const at::Tensor& q, double temperature,
                            ContrastiveForm form) {
  TORCH_CHECK(k.defined() && q.defined(), "contrastive_loss: k and q must be defined");
  TORCH_CHECK(k.dim() == 2 && q.dim() == 2 && k.sizes() == q.sizes(),
              "contrastive_loss: k and q must both be [S, D] with equal shapes, got k ", k.sizes(),
              " and q ", q.sizes());
  TORCH_CHECK(k.is_floating_point() && k.scalar_type() == q.scalar_type(),
              "contrastive_loss: k and q must share one floating dtype, got ", k.scalar_type(),
              " and ", q.scalar_type());
  TORCH_CHECK(std::isfinite(temperature) && temperature > 0.0,
              "contrastive_loss: temperature must be positive and finite, got ", temperature);
  const int64_t s = k.size(0);
  if (s == 0) return k.sum() * 0.0 + q.sum() * 0.0;
  TORCH_CHECK(form == ContrastiveForm::kReleased || s >= 2,
              "contrastive_loss: the paper_eq3 form needs at least 2 superpixels (its denominator "
              "excludes the positive), got S = ", s);
  const at::Tensor logits = at::mm(k, q.t()) / temperature;  // [S, S]
  const at::Tensor positive = logits.diagonal();
  at::Tensor denom;
  if (form == ContrastiveForm::kReleased) {
    denom = at::logsumexp(logits, {1});
  } else {
    const at::Tensor eye = at::eye(s, logits.options().dtype(at::kBool));
    denom = at::logsumexp(logits.masked_fill(eye, -std::numeric_limits<double>::infinity()), {1});
  }
  return (denom - positive).mean();
}

}  // namespace limoe::stages::losses
