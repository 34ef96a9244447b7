// OneCycle against its closed form (docs/architecture.md 7.1), written out here independently.
#include <cmath>

#include "stages/engine/one_cycle.h"
#include "stages/engine/optimizer.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

using limoe::stages::LrSchedule;
using limoe::stages::SchedulerConfig;

double cos_interp(double a, double b, double frac) { return a + (b - a) * (1 - std::cos(M_PI * frac)) / 2; }

}  // namespace

TEST_CASE("OneCycle matches the closed form at the ends, the peak and in between", "[stages][one_cycle]") {
  const double max_lr = 0.01;
  const int64_t T = 100;  // t_up = 20
  LrSchedule s(SchedulerConfig{}, T, {max_lr});
  // Hand values: start max/25, peak max, end max/(25*100).
  CHECK(s.lr_at(0, max_lr) == Approx(0.0004).epsilon(1e-12));
  CHECK(s.lr_at(20, max_lr) == Approx(0.01).epsilon(1e-12));
  CHECK(s.lr_at(100, max_lr) == Approx(4e-6).epsilon(1e-12));
  CHECK(s.lr_at(10, max_lr) == Approx((0.0004 + 0.01) / 2).epsilon(1e-12));   // cos midpoint = mean
  CHECK(s.lr_at(60, max_lr) == Approx((0.01 + 4e-6) / 2).epsilon(1e-12));
  for (int64_t t : {1, 5, 13, 19, 21, 37, 80, 99}) {
    const double expect = t <= 20 ? cos_interp(0.0004, 0.01, t / 20.0) : cos_interp(0.01, 4e-6, (t - 20) / 80.0);
    INFO("step " << t);
    CHECK(s.lr_at(t, max_lr) == Approx(expect).epsilon(1e-12));
  }
  // Past the end it stays at the final value; rising then falling everywhere.
  CHECK(s.lr_at(150, max_lr) == Approx(4e-6).epsilon(1e-12));
  for (int64_t t = 0; t < 20; ++t) CHECK(s.lr_at(t + 1, max_lr) > s.lr_at(t, max_lr));
  for (int64_t t = 20; t < 100; ++t) CHECK(s.lr_at(t + 1, max_lr) < s.lr_at(t, max_lr));
}

TEST_CASE("OneCycle with a non-integer warm-up and linear annealing", "[stages][one_cycle]") {
  SchedulerConfig c;
  c.pct_start = 0.3;
  c.anneal = "linear";
  c.div_factor = 10;
  c.final_div_factor = 4;
  LrSchedule s(c, 7, {1.0});  // t_up = 2.1
  CHECK(s.lr_at(0, 1.0) == Approx(0.1));
  CHECK(s.lr_at(2, 1.0) == Approx(0.1 + 0.9 * 2 / 2.1));
  CHECK(s.lr_at(3, 1.0) == Approx(1.0 + (0.025 - 1.0) * (0.9 / 4.9)));
  CHECK(s.lr_at(7, 1.0) == Approx(0.025));
}

TEST_CASE("The schedule scales every optimizer group by its own peak lr", "[stages][one_cycle]") {
  auto a = torch::zeros({3}, torch::requires_grad());
  auto b = torch::zeros({2}, torch::requires_grad());
  limoe::stages::OptimizerConfig oc;
  oc.lr = 0.01;
  auto built = limoe::stages::build_optimizer({{"backbone.w", a}, {"head.w", b}}, oc,
                                              {{"backbone.", 0.001, std::nullopt, std::nullopt}});
  REQUIRE(built.groups.size() == 2);
  LrSchedule s(SchedulerConfig{}, 50, {built.groups[0].max_lr, built.groups[1].max_lr});
  for (int64_t t : {0, 5, 10, 33, 50}) {
    s.apply(*built.optimizer, t);
    const auto& g = built.optimizer->param_groups();
    CHECK(g[0].options().get_lr() == Approx(s.lr_at(t, 0.001)));
    CHECK(g[1].options().get_lr() == Approx(s.lr_at(t, 0.01)));
    CHECK(g[1].options().get_lr() == Approx(10 * g[0].options().get_lr()));
  }
  // beta1 untouched unless cycling is on.
  auto& o0 = static_cast<torch::optim::AdamWOptions&>(built.optimizer->param_groups()[0].options());
  CHECK(std::get<0>(o0.betas()) == 0.9);
}

TEST_CASE("Cycled momentum moves inversely to the lr", "[stages][one_cycle]") {
  SchedulerConfig c;
  c.cycle_momentum = true;
  LrSchedule s(c, 10, {0.01});
  CHECK(s.momentum_at(0) == Approx(0.95));
  CHECK(s.momentum_at(2) == Approx(0.85));
  CHECK(s.momentum_at(10) == Approx(0.95));
  CHECK(s.momentum_at(1) == Approx(cos_interp(0.95, 0.85, 0.5)));
  auto p = torch::zeros({1}, torch::requires_grad());
  torch::optim::AdamW opt({p}, torch::optim::AdamWOptions(0.01));
  s.apply(opt, 2);
  auto& o = static_cast<torch::optim::AdamWOptions&>(opt.param_groups()[0].options());
  CHECK(std::get<0>(o.betas()) == Approx(0.85));
  CHECK(std::get<1>(o.betas()) == 0.999);
}

TEST_CASE("Scheduler config: defaults, constant type, errors naming the key", "[stages][one_cycle][errors]") {
  using limoe::config::ConfigObject;
  nlohmann::json empty = nlohmann::json::object();
  auto d = SchedulerConfig::read(ConfigObject(empty, "scheduler", "cfg.json"));
  CHECK(d.pct_start == 0.2);
  CHECK(d.div_factor == 25);
  CHECK(d.final_div_factor == 100);
  CHECK(d.anneal == "cos");
  nlohmann::json constant = {{"type", "constant"}};
  LrSchedule s(SchedulerConfig::read(ConfigObject(constant, "scheduler", "cfg.json")), 10, {0.5});
  CHECK(s.lr_at(0, 0.5) == 0.5);
  CHECK(s.lr_at(7, 0.5) == 0.5);
  nlohmann::json bad = {{"pct_start", 1.5}};
  CHECK_THROWS_WITH(SchedulerConfig::read(ConfigObject(bad, "scheduler", "cfg.json")),
                    Catch::Contains("cfg.json: scheduler.pct_start"));
  nlohmann::json typo = {{"div", 25}};
  CHECK_THROWS_WITH(SchedulerConfig::read(ConfigObject(typo, "scheduler", "cfg.json")),
                    Catch::Contains("scheduler.div: unknown key"));
  CHECK_THROWS_WITH(LrSchedule(SchedulerConfig{}, 0, {0.1}), Catch::Contains("total_steps"));
}
