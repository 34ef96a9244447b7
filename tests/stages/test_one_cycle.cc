// OneCycle against its closed form (docs/architecture.md 7.1), written out here independently.
#include <cmath>
#include <vector>

#include "stages/engine/one_cycle.h"
#include "stages/engine/optimizer.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

using limoe::stages::LrSchedule;
using limoe::stages::SchedulerConfig;

double cos_interp(double a, double b, double frac) { return a + (b - a) * (1 - std::cos(M_PI * frac)) / 2; }

}  // namespace

// Learning rates and beta1 that torch.optim.lr_scheduler.OneCycleLR (torch 1.13, cycle_momentum on,
// base 0.85, max 0.95) used at every step, generated once by
//   /usr/bin/python3 tests/stages/reference/one_cycle_table.py
struct TorchOneCycleCase {
  int64_t total;
  double pct;
  const char* anneal;
  double div, final_div, max_lr;
  std::vector<double> lrs, betas;
};
const std::vector<TorchOneCycleCase> kTorchOneCycle = {
  {10, 0.2, "cos", 25, 100, 0.01, {0.00039999999999999931, 0.01, 0.0096195499034914117, 0.0085361196923703642, 0.0069146517949607187, 0.0050019999999999995, 0.0030893482050392816, 0.0014678803076296359, 0.00038445009650858887, 3.9999999999999998e-06}, {0.94999999999999996, 0.84999999999999998, 0.85380602337443567, 0.8646446609406726, 0.88086582838174543, 0.89999999999999991, 0.91913417161825439, 0.93535533905932733, 0.94619397662556426, 0.94999999999999996}},
  {7, 0.3, "linear", 10, 4, 1, {0.10000000000000001, 0.9181818181818181, 0.82091836734693879, 0.62193877551020416, 0.42295918367346941, 0.22397959183673477, 0.025000000000000022}, {0.94999999999999996, 0.85909090909090913, 0.86836734693877549, 0.88877551020408163, 0.90918367346938767, 0.92959183673469381, 0.94999999999999996}},
  {23, 0.25, "cos", 25, 100, 0.002, {7.9999999999999993e-05, 0.00028242511097946216, 0.00080433393234483281, 0.0014256276076668505, 0.0018842948011582295, 0.0019989640881772691, 0.0019742094030404098, 0.001917244416984851, 0.0018299533378822255, 0.0017152234575543573, 0.0015768496499860213, 0.0014194088498084975, 0.0012481086628785029, 0.0010686151163993253, 0.00088686524602394517, 0.00070887071892095695, 0.00054051898828394028, 0.00038737855641639702, 0.00025451478762665363, 0.00014632236321533002, 6.6379920374193236e-05, 1.7331683046911472e-05, 8.0000000000000007e-07}, {0.94999999999999996, 0.93945702546981968, 0.91227427435703989, 0.87991522876735151, 0.85602631243967553, 0.85005181631766358, 0.85129004586632606, 0.85413943492472733, 0.85850573540004871, 0.86424452493225501, 0.87116598389425659, 0.87904117397916681, 0.88760961070035493, 0.89658787933176642, 0.90567900930252376, 0.91458229697274118, 0.92300325188655752, 0.93066333751418573, 0.93730918429238419, 0.94272097022732437, 0.94671969185803351, 0.94917308508168707, 0.94999999999999996}},
  {2, 0.2, "cos", 25, 100, 0.01, {0.0069146517949607196, 3.9999999999999998e-06}, {0.88086582838174543, 0.94999999999999996}},
  {1, 0.2, "cos", 25, 100, 0.01, {3.9999999999999998e-06}, {0.94999999999999996}},
};

TEST_CASE("OneCycle = PyTorch's OneCycleLR at every step (phase ends included)", "[stages][one_cycle]") {
  for (const auto& c : kTorchOneCycle) {
    SchedulerConfig cfg;
    cfg.pct_start = c.pct;
    cfg.anneal = c.anneal;
    cfg.div_factor = c.div;
    cfg.final_div_factor = c.final_div;
    cfg.cycle_momentum = true;
    LrSchedule s(cfg, c.total, {c.max_lr});
    REQUIRE(c.lrs.size() == static_cast<size_t>(c.total));
    for (int64_t t = 0; t < c.total; ++t) {
      INFO("T " << c.total << " pct " << c.pct << " " << c.anneal << " step " << t);
      CHECK(s.lr_at(t, c.max_lr) == Approx(c.lrs[static_cast<size_t>(t)]).epsilon(1e-12).margin(1e-18));
      CHECK(s.momentum_at(t) == Approx(c.betas[static_cast<size_t>(t)]).epsilon(1e-12));
    }
    // Past the last step the schedule stays at its final value (PyTorch raises instead).
    CHECK(s.lr_at(c.total + 5, c.max_lr) == Approx(c.lrs.back()).epsilon(1e-12));
  }
}

TEST_CASE("OneCycle hand values: start, peak at pct*T - 1, floor at T - 1", "[stages][one_cycle]") {
  const double max_lr = 0.01;
  const int64_t T = 101;  // t_up = 0.2 * 101 - 1 = 19.2, the last step 100
  LrSchedule s(SchedulerConfig{}, T, {max_lr});
  CHECK(s.lr_at(0, max_lr) == Approx(0.0004).epsilon(1e-12));
  CHECK(s.lr_at(100, max_lr) == Approx(4e-6).epsilon(1e-12));
  for (int64_t t : {1, 9, 19, 20, 37, 99}) {
    const double expect = t <= 19.2 ? cos_interp(0.0004, 0.01, t / 19.2) : cos_interp(0.01, 4e-6, (t - 19.2) / 80.8);
    INFO("step " << t);
    CHECK(s.lr_at(t, max_lr) == Approx(expect).epsilon(1e-12));
  }
  for (int64_t t = 0; t < 19; ++t) CHECK(s.lr_at(t + 1, max_lr) > s.lr_at(t, max_lr));
  for (int64_t t = 20; t < 100; ++t) CHECK(s.lr_at(t + 1, max_lr) < s.lr_at(t, max_lr));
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
  LrSchedule s(c, 21, {0.01});  // t_up = 3.2
  CHECK(s.momentum_at(0) == Approx(0.95));
  CHECK(s.momentum_at(20) == Approx(0.95));
  CHECK(s.momentum_at(1) == Approx(cos_interp(0.95, 0.85, 1 / 3.2)));
  auto p = torch::zeros({1}, torch::requires_grad());
  torch::optim::AdamW opt({p}, torch::optim::AdamWOptions(0.01));
  s.apply(opt, 3);
  auto& o = static_cast<torch::optim::AdamWOptions&>(opt.param_groups()[0].options());
  CHECK(std::get<0>(o.betas()) == Approx(cos_interp(0.95, 0.85, 3 / 3.2)));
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
