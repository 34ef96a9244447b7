// LrSchedule: the closed-form OneCycle of docs/architecture.md 7.1, evaluated afresh every step.
#include "stages/engine/one_cycle.h"

#include <cmath>
#include <stdexcept>

namespace limoe::stages {

SchedulerConfig SchedulerConfig::read(config::ConfigObject obj) {
  SchedulerConfig c;
  c.type = obj.get<std::string>("type", c.type);
  if (c.type != "onecycle" && c.type != "constant")
    obj.fail("type", "unknown scheduler \"" + c.type + "\" (known: onecycle, constant)");
  c.pct_start = obj.get<double>("pct_start", c.pct_start);
  c.div_factor = obj.get<double>("div_factor", c.div_factor);
  c.final_div_factor = obj.get<double>("final_div_factor", c.final_div_factor);
  c.anneal = obj.get<std::string>("anneal", c.anneal);
  c.cycle_momentum = obj.get<bool>("cycle_momentum", c.cycle_momentum);
  c.base_momentum = obj.get<double>("base_momentum", c.base_momentum);
  c.max_momentum = obj.get<double>("max_momentum", c.max_momentum);
  if (!(c.pct_start > 0 && c.pct_start < 1)) obj.fail("pct_start", "must be in (0, 1)");
  if (!(c.div_factor > 0)) obj.fail("div_factor", "must be > 0");
  if (!(c.final_div_factor > 0)) obj.fail("final_div_factor", "must be > 0");
  if (c.anneal != "cos" && c.anneal != "linear") obj.fail("anneal", "expected \"cos\" or \"linear\"");
  if (!(c.base_momentum >= 0 && c.base_momentum < 1)) obj.fail("base_momentum", "must be in [0, 1)");
  if (!(c.max_momentum >= 0 && c.max_momentum < 1)) obj.fail("max_momentum", "must be in [0, 1)");
  obj.finish();
  return c;
}

LrSchedule::LrSchedule(SchedulerConfig cfg, int64_t total_steps, std::vector<double> max_lrs)
    : cfg_(std::move(cfg)), total_(total_steps), max_lrs_(std::move(max_lrs)) {
  if (total_ <= 0) throw std::runtime_error("scheduler: total_steps must be > 0, got " + std::to_string(total_));
  if (max_lrs_.empty()) throw std::runtime_error("scheduler: no optimizer groups");
}

double LrSchedule::phase_value(int64_t step, double start, double peak, double end) const {
  // PyTorch's OneCycleLR phase ends: the warm-up ends at step pct_start * T - 1, the annealing at
  // step T - 1 (the last step that runs), so the first step uses `start`, the last one `end`.
  const double last = static_cast<double>(total_ - 1);
  const double t_up = cfg_.pct_start * static_cast<double>(total_) - 1.0;
  const double t = static_cast<double>(std::max<int64_t>(0, std::min(step, total_ - 1)));
  double a, b, frac;
  if (t_up >= 0 && t <= t_up) {
    // t_up = 0 divides by zero in PyTorch; the warm-up is then the single step 0, at the peak.
    a = start, b = peak, frac = t_up > 0 ? t / t_up : 1.0;
  } else {
    a = peak, b = end, frac = (t - t_up) / (last - t_up);  // last - t_up = T (1 - pct) > 0
  }
  if (cfg_.anneal == "linear") return a + (b - a) * frac;
  return a + (b - a) * (1.0 - std::cos(M_PI * frac)) / 2.0;
}

double LrSchedule::lr_at(int64_t step, double max_lr) const {
  if (cfg_.type == "constant") return max_lr;
  const double initial = max_lr / cfg_.div_factor;
  return phase_value(step, initial, max_lr, initial / cfg_.final_div_factor);
}

double LrSchedule::momentum_at(int64_t step) const {
  return phase_value(step, cfg_.max_momentum, cfg_.base_momentum, cfg_.max_momentum);
}

std::vector<double> LrSchedule::lrs_at(int64_t step) const {
  std::vector<double> out;
  for (double m : max_lrs_) out.push_back(lr_at(step, m));
  return out;
}

void LrSchedule::apply(torch::optim::Optimizer& optimizer, int64_t step) const {
  auto& groups = optimizer.param_groups();
  if (groups.size() != max_lrs_.size())
    throw std::runtime_error("scheduler: optimizer has " + std::to_string(groups.size()) + " groups, schedule " +
                             std::to_string(max_lrs_.size()));
  for (size_t g = 0; g < groups.size(); ++g) {
    groups[g].options().set_lr(lr_at(step, max_lrs_[g]));
    if (cfg_.cycle_momentum && cfg_.type == "onecycle") {
      auto* adamw = dynamic_cast<torch::optim::AdamWOptions*>(&groups[g].options());
      if (!adamw) throw std::runtime_error("scheduler: cycle_momentum needs AdamW groups");
      adamw->betas(std::make_tuple(momentum_at(step), std::get<1>(adamw->betas())));
    }
  }
}

}  // namespace limoe::stages
