// SuperFlow's loss terms: id matching between two clouds' superpoints, then InfoNCE.
#include "stages/losses/superflow_loss.h"

#include <ATen/ATen.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace limoe::stages::losses {
namespace {

void check_superpoints(const Superpoints& s, const char* what) {
  TORCH_CHECK(s.k.defined() && s.k.dim() == 2, "superflow loss: ", what, ".k must be [S, D]");
  TORCH_CHECK(s.ids.defined() && s.ids.dim() == 1 && s.ids.scalar_type() == at::kLong && s.ids.size(0) == s.k.size(0),
              "superflow loss: ", what, ".ids must be [S] int64 with S = k.size(0) = ", s.k.size(0));
  if (s.ids.size(0) > 1)
    TORCH_CHECK((s.ids.narrow(0, 1, s.ids.size(0) - 1) > s.ids.narrow(0, 0, s.ids.size(0) - 1)).all().item<bool>(),
                "superflow loss: ", what, ".ids must be strictly ascending");
}

}  // namespace

std::pair<at::Tensor, at::Tensor> matched_rows(const Superpoints& a, const Superpoints& b) {
  check_superpoints(a, "a");
  check_superpoints(b, "b");
  // Both id lists are sorted: searchsorted finds each a-id's slot in b, equality says it is there.
  if (a.ids.size(0) == 0 || b.ids.size(0) == 0)
    return {a.k.narrow(0, 0, 0), b.k.narrow(0, 0, 0)};
  const at::Tensor pos = at::searchsorted(b.ids, a.ids).clamp_max(b.ids.size(0) - 1);
  const at::Tensor hit = b.ids.index_select(0, pos).eq(a.ids);
  const at::Tensor rows_a = hit.nonzero().view({-1});
  const at::Tensor rows_b = pos.index_select(0, rows_a);
  return {a.k.index_select(0, rows_a), b.k.index_select(0, rows_b)};
}

at::Tensor d2s_consistency_loss(const Superpoints& sparse, const Superpoints& dense, double temperature,
                                ContrastiveForm form) {
  const auto [ks, kd] = matched_rows(sparse, dense);
  return contrastive_loss(ks, kd, temperature, form);
}

at::Tensor temporal_contrastive_loss(const Superpoints& key, const std::vector<Superpoints>& neighbours,
                                     double temperature, ContrastiveForm form) {
  check_superpoints(key, "key");
  if (neighbours.empty()) return key.k.sum() * 0.0;
  at::Tensor sum;
  for (const Superpoints& n : neighbours) {
    const auto [kk, kn] = matched_rows(key, n);
    const at::Tensor term = contrastive_loss(kk, kn, temperature, form);
    sum = sum.defined() ? sum + term : term;
  }
  return sum / static_cast<double>(neighbours.size());
}

SuperflowLosses superflow_total(const std::vector<at::Tensor>& spatial, const at::Tensor& d2s,
                                const at::Tensor& temporal, const SuperflowWeights& w) {
  if (spatial.empty()) throw std::invalid_argument("superflow_total: no spatial term");
  for (const double x : {w.spatial, w.d2s, w.temporal})
    if (!std::isfinite(x) || x < 0)
      throw std::invalid_argument("superflow_total: weights must be finite and >= 0, got " + std::to_string(x));
  SuperflowLosses out;
  out.spatial = at::stack(spatial).mean();
  out.d2s = d2s;
  out.temporal = temporal;
  out.total = out.spatial * w.spatial + d2s * w.d2s + temporal * w.temporal;
  return out;
}

}  // namespace limoe::stages::losses
