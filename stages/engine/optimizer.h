// AdamW with parameter groups (per-group learning rate and weight decay, chosen by name prefix)
// built from a typed config, and gradient clipping by global norm. Not for: the learning-rate
// schedule (one_cycle.h), which rescales every group's lr each step.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "limoe/config/config.h"

namespace limoe::stages {

using NamedParameters = std::vector<std::pair<std::string, torch::Tensor>>;

// One entry of "optimizer.groups": parameters whose name starts with `prefix` (first matching
// entry wins). Learning rate: `lr` if given, else base lr * `lr_mult` (default 1).
struct ParamGroupConfig {
  std::string prefix;
  std::optional<double> lr;
  std::optional<double> lr_mult;
  std::optional<double> weight_decay;  // default: the optimizer's
};

// "optimizer": {"type": "adamw", "lr", "weight_decay", "betas": [b1, b2], "eps",
//               "groups": [{"prefix", "lr" | "lr_mult", "weight_decay"}], "clip_grad_norm"}
struct OptimizerConfig {
  std::string type = "adamw";
  double lr = 0.01;
  double weight_decay = 0.01;
  std::array<double, 2> betas{0.9, 0.999};
  double eps = 1e-8;
  std::vector<ParamGroupConfig> groups;
  double clip_grad_norm = 0.0;  // <= 0: no clipping

  // Reads exactly these keys and calls finish() (unknown keys are errors naming the JSON path).
  static OptimizerConfig read(config::ConfigObject obj);
};

// What each optimizer param group holds, in the optimizer's group order.
struct ParamGroupInfo {
  std::string name;        // the prefix, or "default" for parameters no prefix matched
  double max_lr = 0.0;     // the peak lr the schedule scales
  double weight_decay = 0.0;
  std::vector<std::string> parameters;
};

struct BuiltOptimizer {
  std::unique_ptr<torch::optim::AdamW> optimizer;
  std::vector<ParamGroupInfo> groups;
};

// Groups `params` by the configured prefixes (in config order, then "default" for the rest; an
// empty group is left out, except that a configured prefix matching nothing is an error naming
// it, since it is almost always a typo). Throws for an unknown type or bad numbers.
BuiltOptimizer build_optimizer(const NamedParameters& params, const OptimizerConfig& cfg,
                               const std::vector<ParamGroupConfig>& groups);
inline BuiltOptimizer build_optimizer(const NamedParameters& params, const OptimizerConfig& cfg) {
  return build_optimizer(params, cfg, cfg.groups);
}

// Scales all gradients so their global L2 norm is at most max_norm; returns the norm before
// clipping. Parameters without a gradient are skipped.
double clip_grad_norm(const std::vector<torch::Tensor>& params, double max_norm);

// Global L2 norm of the gradients (no change).
double grad_norm(const std::vector<torch::Tensor>& params);

}  // namespace limoe::stages
