// with_precision: every Backbone inside a loaded segmentor through backbones::apply_precision.
#include "stages/eval/precision.h"

#include <torch/torch.h>

#include <set>

namespace limoe::stages {

LoadedSegmentor with_precision(LoadedSegmentor s, const std::string& precision, const std::string& who) {
  const backbones::Precision p = backbones::parse_precision(precision, "--precision");
  if (p == backbones::Precision::kFloat32) return s;
  backbones::require_bf16(who);
  if (!s.model) throw std::runtime_error(who + ": no model loaded");
  int64_t nets = 0;
  // The nets of a probe / finetune (backbone) or SMS (nets) model; the heads and the MoE gate
  // around them are no Backbone and stay fp32.
  // Pre-order walk; a backbone inside a converted one (none today) is not converted twice.
  std::set<const torch::nn::Module*> done;
  for (const auto& m : s.model->modules(/*include_self=*/false)) {
    auto* net = dynamic_cast<backbones::Backbone*>(m.get());
    if (!net || done.count(m.get())) continue;
    backbones::apply_precision(*net, p, who);
    for (const auto& inner : net->modules(/*include_self=*/true)) done.insert(inner.get());
    ++nets;
  }
  if (nets == 0) throw std::runtime_error(who + ": " + s.path + ": the model holds no backbone to convert to bf16");
  s.model->eval();
  s.precision = backbones::precision_name(p);
  return s;
}

}  // namespace limoe::stages
