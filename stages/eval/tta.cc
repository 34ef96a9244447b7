// TTA views (flips and z-rotations) and the softmax-sum vote over them.
#include "stages/eval/tta.h"

#include <ATen/ATen.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <utility>

namespace limoe::stages {

std::pair<double, double> TtaView::cos_sin() const {
  if ((4 * turn) % turns == 0) {
    switch ((4 * turn / turns) % 4) {
      case 0: return {1.0, 0.0};
      case 1: return {0.0, 1.0};
      case 2: return {-1.0, 0.0};
      default: return {0.0, -1.0};
    }
  }
  const double a = 2.0 * M_PI * static_cast<double>(turn) / static_cast<double>(turns);
  return {std::cos(a), std::sin(a)};
}

std::string TtaView::name() const {
  std::string s = flip_y ? "flip y" : "";
  if (turn != 0) {
    const double deg = 360.0 * static_cast<double>(turn) / static_cast<double>(turns);
    char buf[32];
    std::snprintf(buf, sizeof buf, "rot %g deg", deg);
    s += (s.empty() ? "" : " + ") + std::string(buf);
  }
  return s.empty() ? "identity" : s;
}

std::vector<TtaView> tta_views(int64_t n, const std::string& option) {
  if (n < 1 || n > kMaxTta || (n > 1 && n % 2 != 0))
    throw std::invalid_argument(option + " " + std::to_string(n) + ": expected 1 (no TTA) or an even number of views 2.." +
                                std::to_string(kMaxTta) + " (each rotation is seen unflipped and y-flipped)");
  if (n == 1) return {TtaView{}};
  std::vector<TtaView> views;
  const int64_t turns = n / 2;
  for (int64_t k = 0; k < turns; ++k)
    for (bool flip : {false, true}) views.push_back(TtaView{k, turns, flip});
  return views;
}

at::Tensor apply_tta_view(const at::Tensor& points, const TtaView& v) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3, "apply_tta_view: points must be [N, >= 3], got ", points.sizes());
  at::Tensor out = points.clone();
  if (v.turn == 0 && !v.flip_y) return out;
  const at::Tensor x = points.select(1, 0);
  const at::Tensor y = v.flip_y ? points.select(1, 1).neg() : points.select(1, 1);
  const auto [c, s] = v.cos_sin();
  out.select(1, 0).copy_(x * c - y * s);
  out.select(1, 1).copy_(x * s + y * c);
  return out;
}

std::vector<at::Tensor> tta_vote(const std::function<std::vector<at::Tensor>(const backbones::BackboneInput&)>& forward,
                                 const data::Scan& scan, int64_t n) {
  const std::vector<TtaView> views = tta_views(n);
  if (n == 1) return forward(backbones::BackboneInput::from_batch(data::collate({scan})));
  std::vector<at::Tensor> sums;
  for (const TtaView& v : views) {
    data::Scan copy = scan;
    copy.points = apply_tta_view(scan.points, v);
    const std::vector<at::Tensor> out = forward(backbones::BackboneInput::from_batch(data::collate({copy})));
    if (sums.empty()) sums.resize(out.size());
    if (out.size() != sums.size())
      throw std::runtime_error(scan.source + ": the model gave " + std::to_string(out.size()) + " outputs for TTA view " +
                               v.name() + ", " + std::to_string(sums.size()) + " for the first");
    for (size_t k = 0; k < out.size(); ++k) {
      const at::Tensor p = out[k].softmax(1);
      sums[k] = sums[k].defined() ? sums[k] + p : p;
    }
  }
  return sums;
}

at::Tensor tta_logits(const LoadedSegmentor& model, const data::Scan& scan, int64_t n) {
  return tta_vote([&](const backbones::BackboneInput& in) { return std::vector<at::Tensor>{model.logits(in)}; }, scan, n)
      .front();
}

}  // namespace limoe::stages
