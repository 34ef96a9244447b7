#include "stages/common/moe_layer.h"

#include "limoe/config/config.h"

#include <stdexcept>

namespace limoe::stages {

MixStrategy parse_mix_strategy(const std::string& name) {
  if (name == "moe") return MixStrategy::kMoE;
  if (name == "concat") return MixStrategy::kConcat;
  if (name == "add") return MixStrategy::kAdd;
  if (name == "average") return MixStrategy::kAverage;
  throw std::runtime_error("MoE strategy: unknown value \"" + name +
                           "\" (expected moe | concat | add | average)");
}

std::string to_string(MixStrategy strategy) {
  switch (strategy) {
    case MixStrategy::kMoE: return "moe";
    case MixStrategy::kConcat: return "concat";
    case MixStrategy::kAdd: return "add";
    case MixStrategy::kAverage: return "average";
  }
  return "unknown";
}

MoELayerOptions MoELayerOptions::from_config(config::ConfigObject& cfg, int64_t dim,
                                             int64_t num_experts) {
  MoELayerOptions o(dim, num_experts);
  const std::string strategy = cfg.get<std::string>("strategy", to_string(o.strategy()));
  try {
    o.strategy(parse_mix_strategy(strategy));
  } catch (const std::runtime_error& e) {
    cfg.fail("strategy", e.what());
  }
  o.noise(cfg.get<bool>("noise", o.noise()));
  o.noise_in_eval(cfg.get<bool>("noise_in_eval", o.noise_in_eval()));
  return o;
}

MoELayerImpl::MoELayerImpl(const MoELayerOptions& options) : options_(options) {
  const int64_t d = options_.dim();
  const int64_t e = options_.num_experts();
  TORCH_CHECK(d > 0, "MoELayerOptions: dim must be positive, got ", d);
  TORCH_CHECK(e == 2 || e == 3, "MoELayerOptions: num_experts must be 2 or 3, got ", e);
  const MixStrategy s = options_.strategy();
  if (s == MixStrategy::kMoE || s == MixStrategy::kConcat) {
    fusion = register_module("fusion", torch::nn::Linear(e * d, d));
  }
  if (s == MixStrategy::kMoE) {
    // Zero init: every expert starts with the same weight (uniform gates without noise).
    w_gate = register_parameter("w_gate", torch::zeros({d, e}));
    w_noise = register_parameter("w_noise", torch::zeros({d, e}));
  }
}

void MoELayerImpl::check_experts(const std::vector<torch::Tensor>& experts) const {
  const int64_t e = options_.num_experts();
  TORCH_CHECK(static_cast<int64_t>(experts.size()) == e, "MoELayer.forward: expected ", e,
              " expert tensors, got ", experts.size());
  const torch::Tensor& first = experts[0];
  for (int64_t i = 0; i < e; ++i) {
    const torch::Tensor& x = experts[i];
    TORCH_CHECK(x.defined(), "MoELayer.forward: expert ", i, " is undefined");
    TORCH_CHECK(x.dim() == 2 && x.size(1) == options_.dim(), "MoELayer.forward: expert ", i,
                " must be [N, ", options_.dim(), "], got ", x.sizes());
    TORCH_CHECK(x.is_floating_point(), "MoELayer.forward: expert ", i,
                " must be floating point, got ", x.scalar_type());
    TORCH_CHECK(x.size(0) == first.size(0), "MoELayer.forward: expert ", i, " has ", x.size(0),
                " rows but expert 0 has ", first.size(0));
    TORCH_CHECK(x.scalar_type() == first.scalar_type() && x.device() == first.device(),
                "MoELayer.forward: expert ", i, " has dtype/device ", x.scalar_type(), "/",
                x.device(), " but expert 0 has ", first.scalar_type(), "/", first.device());
  }
  if (fusion) {
    const torch::Tensor& w = fusion->weight;
    TORCH_CHECK(w.scalar_type() == first.scalar_type() && w.device() == first.device(),
                "MoELayer.forward: experts are ", first.scalar_type(), "/", first.device(),
                " but the layer's parameters are ", w.scalar_type(), "/", w.device(),
                " (move the layer with ->to())");
  }
}

MoEOutput MoELayerImpl::forward(const std::vector<torch::Tensor>& experts) {
  check_experts(experts);
  const int64_t e = options_.num_experts();
  const int64_t n = experts[0].size(0);
  const auto opts = experts[0].options();
  MoEOutput out;
  switch (options_.strategy()) {
    case MixStrategy::kAdd: {
      out.fused = experts[0];
      for (int64_t i = 1; i < e; ++i) out.fused = out.fused + experts[i];
      out.gates = torch::full({n, e}, 1.0 / static_cast<double>(e), opts);
      return out;
    }
    case MixStrategy::kAverage: {
      out.fused = torch::stack(experts, 0).mean(0);
      out.gates = torch::full({n, e}, 1.0 / static_cast<double>(e), opts);
      return out;
    }
    case MixStrategy::kConcat: {
      out.fused = fusion(torch::cat(experts, 1));
      out.gates = torch::full({n, e}, 1.0 / static_cast<double>(e), opts);
      return out;
    }
    case MixStrategy::kMoE:
      break;
  }
  // E = Linear([E_1, ..., E_e]); the paper's listing gates on an undefined `feats`: it is E.
  const torch::Tensor fused_in = fusion(torch::cat(experts, 1));
  torch::Tensor logits = torch::mm(fused_in, w_gate);
  const bool zeta = options_.noise() && (is_training() || options_.noise_in_eval());
  if (zeta) {
    const torch::Tensor eps = torch::randn_like(logits);
    logits = logits + eps * torch::softplus(torch::mm(fused_in, w_noise));
  }
  out.gates = torch::softmax(logits, 1);
  // Column i weighs expert i (the listing's gates[2:3] slip means column 2).
  out.fused = out.gates.select(1, 0).unsqueeze(1) * experts[0];
  for (int64_t i = 1; i < e; ++i) {
    out.fused = out.fused + out.gates.select(1, i).unsqueeze(1) * experts[i];
  }
  return out;
}

}  // namespace limoe::stages
