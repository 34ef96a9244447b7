// build_optimizer(): name-prefix grouping onto torch::optim::AdamW param groups.
#include "stages/engine/optimizer.h"

#include <cmath>
#include <stdexcept>

namespace limoe::stages {
namespace {

void check_positive(double v, const std::string& what, bool allow_zero) {
  if (!std::isfinite(v) || v < 0 || (!allow_zero && v == 0))
    throw std::runtime_error("optimizer: " + what + " must be " + (allow_zero ? ">= 0" : "> 0") +
                             ", got " + std::to_string(v));
}

}  // namespace

OptimizerConfig OptimizerConfig::read(config::ConfigObject obj) {
  OptimizerConfig c;
  c.type = obj.get<std::string>("type", c.type);
  if (c.type != "adamw") obj.fail("type", "unknown optimizer \"" + c.type + "\" (known: adamw)");
  c.lr = obj.get<double>("lr", c.lr);
  c.weight_decay = obj.get<double>("weight_decay", c.weight_decay);
  c.eps = obj.get<double>("eps", c.eps);
  c.clip_grad_norm = obj.get<double>("clip_grad_norm", c.clip_grad_norm);
  if (obj.has("betas")) {
    auto b = obj.require<std::vector<double>>("betas");
    if (b.size() != 2 || !(b[0] >= 0 && b[0] < 1) || !(b[1] >= 0 && b[1] < 1))
      obj.fail("betas", "expected two numbers in [0, 1)");
    c.betas = {b[0], b[1]};
  }
  if (!(c.lr > 0)) obj.fail("lr", "must be > 0");
  if (!(c.weight_decay >= 0)) obj.fail("weight_decay", "must be >= 0");
  if (!(c.eps > 0)) obj.fail("eps", "must be > 0");
  if (obj.has("groups")) {
    const auto& arr = obj.raw("groups");
    if (!arr.is_array()) obj.fail("groups", std::string("expected an array, got ") + arr.type_name());
    for (size_t i = 0; i < arr.size(); ++i) {
      config::ConfigObject g(arr[i], obj.key_path("groups") + "[" + std::to_string(i) + "]", obj.source());
      ParamGroupConfig pg;
      pg.prefix = g.require<std::string>("prefix");
      if (g.has("lr")) pg.lr = g.require<double>("lr");
      if (g.has("lr_mult")) pg.lr_mult = g.require<double>("lr_mult");
      if (g.has("weight_decay")) pg.weight_decay = g.require<double>("weight_decay");
      if (pg.lr && pg.lr_mult) g.fail("lr_mult", "give either lr or lr_mult, not both");
      if (pg.lr && !(*pg.lr > 0)) g.fail("lr", "must be > 0");
      if (pg.lr_mult && !(*pg.lr_mult > 0)) g.fail("lr_mult", "must be > 0");
      if (pg.weight_decay && !(*pg.weight_decay >= 0)) g.fail("weight_decay", "must be >= 0");
      g.finish();
      c.groups.push_back(pg);
    }
  }
  obj.finish();
  return c;
}

BuiltOptimizer build_optimizer(const NamedParameters& params, const OptimizerConfig& cfg,
                               const std::vector<ParamGroupConfig>& groups) {
  if (cfg.type != "adamw") throw std::runtime_error("optimizer: unknown type \"" + cfg.type + "\"");
  check_positive(cfg.lr, "lr", false);
  check_positive(cfg.weight_decay, "weight_decay", true);
  if (params.empty()) throw std::runtime_error("optimizer: no trainable parameters");

  std::vector<std::vector<torch::Tensor>> tensors(groups.size() + 1);
  BuiltOptimizer out;
  std::vector<ParamGroupInfo> infos(groups.size() + 1);
  for (size_t g = 0; g < groups.size(); ++g) {
    infos[g].name = groups[g].prefix;
    infos[g].max_lr = groups[g].lr ? *groups[g].lr : cfg.lr * groups[g].lr_mult.value_or(1.0);
    infos[g].weight_decay = groups[g].weight_decay.value_or(cfg.weight_decay);
    check_positive(infos[g].max_lr, "lr of group \"" + groups[g].prefix + "\"", false);
  }
  infos.back().name = "default";
  infos.back().max_lr = cfg.lr;
  infos.back().weight_decay = cfg.weight_decay;

  for (const auto& [name, t] : params) {
    size_t g = 0;
    while (g < groups.size() && name.compare(0, groups[g].prefix.size(), groups[g].prefix) != 0) ++g;
    tensors[g].push_back(t);
    infos[g].parameters.push_back(name);
  }
  for (size_t g = 0; g < groups.size(); ++g) {
    if (tensors[g].empty())
      throw std::runtime_error("optimizer.groups: prefix \"" + groups[g].prefix +
                               "\" matches no trainable parameter (first names: " +
                               params.front().first + (params.size() > 1 ? ", " + params[1].first : "") + ")");
  }

  std::vector<torch::optim::OptimizerParamGroup> torch_groups;
  for (size_t g = 0; g < infos.size(); ++g) {
    if (tensors[g].empty()) continue;
    auto opts = std::make_unique<torch::optim::AdamWOptions>(infos[g].max_lr);
    opts->betas(std::make_tuple(cfg.betas[0], cfg.betas[1])).eps(cfg.eps).weight_decay(infos[g].weight_decay);
    torch_groups.emplace_back(tensors[g], std::move(opts));
    out.groups.push_back(infos[g]);
  }
  torch::optim::AdamWOptions defaults(cfg.lr);
  defaults.betas(std::make_tuple(cfg.betas[0], cfg.betas[1])).eps(cfg.eps).weight_decay(cfg.weight_decay);
  out.optimizer = std::make_unique<torch::optim::AdamW>(std::move(torch_groups), defaults);
  return out;
}

double grad_norm(const std::vector<torch::Tensor>& params) {
  double sq = 0.0;
  for (const auto& p : params) {
    if (!p.grad().defined()) continue;
    sq += p.grad().to(torch::kDouble).pow(2).sum().item<double>();
  }
  return std::sqrt(sq);
}

double clip_grad_norm(const std::vector<torch::Tensor>& params, double max_norm) {
  if (!(max_norm > 0)) throw std::runtime_error("clip_grad_norm: max_norm must be > 0");
  return torch::nn::utils::clip_grad_norm_(params, max_norm);
}

}  // namespace limoe::stages
