// Learning-rate schedules applied per step to every optimizer group: OneCycle (cosine or linear
// annealing, docs/architecture.md 7.1) and constant. Not for: building the optimizer (optimizer.h).
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include "limoe/config/config.h"

namespace limoe::stages {

// "scheduler": {"type": "onecycle" | "constant", "pct_start", "div_factor", "final_div_factor",
//               "anneal": "cos" | "linear", "cycle_momentum", "base_momentum", "max_momentum"}
struct SchedulerConfig {
  std::string type = "onecycle";
  double pct_start = 0.2;
  double div_factor = 25.0;
  double final_div_factor = 100.0;
  std::string anneal = "cos";
  // When on, AdamW's beta1 moves inversely to the lr: max_momentum at the ends, base_momentum at
  // the peak (as PyTorch's OneCycleLR). Off by default (docs/architecture.md 7.1).
  bool cycle_momentum = false;
  double base_momentum = 0.85;
  double max_momentum = 0.95;

  static SchedulerConfig read(config::ConfigObject obj);
};

// A pure function of the step: the schedule has no state beyond the step counter the trainer
// owns, so resuming needs only the step.
class LrSchedule {
 public:
  // max_lrs: the peak lr of each optimizer group, in group order.
  LrSchedule(SchedulerConfig cfg, int64_t total_steps, std::vector<double> max_lrs);

  // OneCycle as PyTorch's OneCycleLR (two phases) with T = total_steps and t_up = pct_start * T - 1:
  // lr rises from max/div at step 0 to max at step t_up, then falls to max/(div*final_div) at step
  // T - 1; each phase interpolates a + (b - a)(1 - cos(pi * frac))/2 (cos) or a + (b - a) * frac
  // (linear). Steps past T - 1 stay at the final value. `step` is the number of steps done before
  // the one this lr is used for (PyTorch's step count).
  double lr_at(int64_t step, double max_lr) const;
  // beta1 at `step` (only meaningful with cycle_momentum).
  double momentum_at(int64_t step) const;
  // lr_at for every group.
  std::vector<double> lrs_at(int64_t step) const;

  // Sets each group's lr (and beta1 when cycling) for the step about to run.
  void apply(torch::optim::Optimizer& optimizer, int64_t step) const;

  const SchedulerConfig& config() const { return cfg_; }
  int64_t total_steps() const { return total_; }
  const std::vector<double>& max_lrs() const { return max_lrs_; }

 private:
  double phase_value(int64_t step, double start, double peak, double end) const;

  SchedulerConfig cfg_;
  int64_t total_;
  std::vector<double> max_lrs_;
};

}  // namespace limoe::stages
