// Test-time augmentation (`--tta N` of eval / infer): the scan is seen N times, flipped and
// rotated about z, and the softmax scores of the copies are summed per point (the vote FRNet and
// mmdetection3d's Seg3DTTAModel use; docs/evaluation.md §TTA). Not for: training augmentation
// (stages/common/augment.h) or the metrics.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "backbones/backbone.h"
#include "limoe/data/scan.h"
#include "stages/eval/segmentor.h"

namespace limoe::stages {

// One augmented copy: y -> -y first when `flip_y`, then a rotation by 2π·turn/turns about z. Only x and y change; z, intensity and the point order stay.
struct TtaView {
  int64_t turn = 0, turns = 1;
  bool flip_y = false;
  std::string name() const;  // e.g. "identity", "flip y + rot 90 deg"
  // cos and sin of the angle, exactly 0 / ±1 at multiples of a quarter turn.
  std::pair<double, double> cos_sin() const;
};

inline constexpr int64_t kMaxTta = 32;

// The views of --tta n: n = 1 -> the scan alone; n even (2..32) -> n/2 rotations by 2π·k/(n/2),
// each without and with the y flip (n = 2: identity, y flip; n = 4: the four flips of FRNet's TTA
// — identity, y flip, x flip = y flip + rot 180°, rot 180°; n = 8: the 8 symmetries of the square).
// Throws std::invalid_argument naming `option` for 0, odd n > 1 or n > 32.
std::vector<TtaView> tta_views(int64_t n, const std::string& option = "--tta");

// points: [N, >= 3] float. The view applied to x, y (a copy; the input is not changed).
// Quarter turns use exact 0 / ±1 factors, so their copies are exact.
at::Tensor apply_tta_view(const at::Tensor& points, const TtaView& view);

// The outputs of `forward` (one or more [P, C] logit tensors, e.g. an SMS model's per-net and fused
// logits) voted over the views of `n`: n = 1 returns forward's logits unchanged (bit-identical to
// no TTA); n > 1 returns, per tensor, Σ_views softmax(logits) — argmax gives the prediction.
// `scan` is collated alone.
std::vector<at::Tensor> tta_vote(const std::function<std::vector<at::Tensor>(const backbones::BackboneInput&)>& forward,
                                 const data::Scan& scan, int64_t n);

// tta_vote over model.logits.
at::Tensor tta_logits(const LoadedSegmentor& model, const data::Scan& scan, int64_t n);

}  // namespace limoe::stages
