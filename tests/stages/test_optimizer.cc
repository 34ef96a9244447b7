// AdamW with parameter groups against a scalar reference of the decoupled-decay update, group
// assignment by prefix, config strictness, gradient clipping against the hand-computed norm.
#include <cmath>

#include "stages/engine/optimizer.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

using limoe::config::ConfigObject;
using limoe::stages::OptimizerConfig;

// Slow reference: AdamW on one scalar, loss = c * theta^2 (grad 2 c theta), decay before Adam.
std::vector<double> adamw_reference(double theta, double c, double lr, double wd, int steps) {
  const double b1 = 0.9, b2 = 0.999, eps = 1e-8;
  double m = 0, v = 0;
  std::vector<double> out;
  for (int t = 1; t <= steps; ++t) {
    const double g = 2 * c * theta;
    theta *= 1 - lr * wd;
    m = b1 * m + (1 - b1) * g;
    v = b2 * v + (1 - b2) * g * g;
    const double mhat = m / (1 - std::pow(b1, t));
    const double vhat = v / (1 - std::pow(b2, t));
    theta -= lr * mhat / (std::sqrt(vhat) + eps);
    out.push_back(theta);
  }
  return out;
}

OptimizerConfig read_cfg(const nlohmann::json& j) { return OptimizerConfig::read(ConfigObject(j, "optimizer", "cfg.json")); }

}  // namespace

TEST_CASE("AdamW groups: backbone lr 0.001, rest 0.01, each matches the scalar reference", "[stages][optimizer]") {
  auto cfg = read_cfg(nlohmann::json::parse(R"({"type": "adamw", "lr": 0.01, "weight_decay": 0.01,
      "groups": [{"prefix": "backbone.", "lr": 0.001, "weight_decay": 0.05}]})"));
  auto w_backbone = torch::full({3}, 1.5, torch::dtype(torch::kDouble).requires_grad(true));
  auto w_head = torch::full({2}, -0.7, torch::dtype(torch::kDouble).requires_grad(true));
  auto w_other = torch::full({1}, 2.0, torch::dtype(torch::kDouble).requires_grad(true));
  auto built = limoe::stages::build_optimizer(
      {{"backbone.conv.weight", w_backbone}, {"head.weight", w_head}, {"backbone2.bias", w_other}}, cfg);
  REQUIRE(built.groups.size() == 2);
  CHECK(built.groups[0].name == "backbone.");
  CHECK(built.groups[0].max_lr == 0.001);
  CHECK(built.groups[0].weight_decay == 0.05);
  CHECK(built.groups[0].parameters == std::vector<std::string>{"backbone.conv.weight"});
  CHECK(built.groups[1].name == "default");
  CHECK(built.groups[1].max_lr == 0.01);
  CHECK(built.groups[1].parameters == std::vector<std::string>{"head.weight", "backbone2.bias"});

  const auto ref_b = adamw_reference(1.5, 0.5, 0.001, 0.05, 4);
  const auto ref_h = adamw_reference(-0.7, 0.5, 0.01, 0.01, 4);
  const auto ref_o = adamw_reference(2.0, 0.5, 0.01, 0.01, 4);
  for (int t = 0; t < 4; ++t) {
    built.optimizer->zero_grad();
    auto loss = 0.5 * (w_backbone.pow(2).sum() + w_head.pow(2).sum() + w_other.pow(2).sum());
    loss.backward();
    built.optimizer->step();
    INFO("step " << t + 1);
    CHECK(w_backbone[0].item<double>() == Approx(ref_b[t]).epsilon(1e-12));
    CHECK(w_head[1].item<double>() == Approx(ref_h[t]).epsilon(1e-12));
    CHECK(w_other[0].item<double>() == Approx(ref_o[t]).epsilon(1e-12));
  }
  // The backbone moved ~10x less than the head in the first step (Adam's step ~ lr).
  CHECK(std::abs(1.5 - ref_b[0]) < std::abs(-0.7 - ref_h[0]) / 5);
}

TEST_CASE("AdamW groups by lr_mult; first matching prefix wins; all-matched leaves no default group",
          "[stages][optimizer]") {
  auto cfg = read_cfg(nlohmann::json::parse(R"({"lr": 0.02, "groups": [{"prefix": "a.b.", "lr_mult": 0.5},
      {"prefix": "a.", "lr_mult": 0.1}]})"));
  auto p1 = torch::zeros({1}, torch::requires_grad()), p2 = torch::zeros({1}, torch::requires_grad());
  auto built = limoe::stages::build_optimizer({{"a.b.w", p1}, {"a.c.w", p2}}, cfg);
  REQUIRE(built.groups.size() == 2);
  CHECK(built.groups[0].max_lr == Approx(0.01));
  CHECK(built.groups[1].max_lr == Approx(0.002));
  CHECK(built.groups[1].parameters == std::vector<std::string>{"a.c.w"});
  CHECK(built.optimizer->param_groups().size() == 2);
  CHECK(built.optimizer->param_groups()[1].options().get_lr() == Approx(0.002));
}

TEST_CASE("Optimizer config errors name the JSON path or the prefix", "[stages][optimizer][errors]") {
  CHECK_THROWS_WITH(read_cfg({{"type", "sgd"}}), Catch::Contains("cfg.json: optimizer.type: unknown optimizer"));
  CHECK_THROWS_WITH(read_cfg({{"lr", 0.1}, {"momentum", 0.9}}), Catch::Contains("optimizer.momentum: unknown key"));
  CHECK_THROWS_WITH(read_cfg({{"betas", {0.9}}}), Catch::Contains("optimizer.betas"));
  CHECK_THROWS_WITH(read_cfg(nlohmann::json::parse(R"({"groups": [{"prefix": "x.", "lr": 0.1, "lr_mult": 2}]})")),
                    Catch::Contains("optimizer.groups[0].lr_mult: give either lr or lr_mult"));
  CHECK_THROWS_WITH(read_cfg(nlohmann::json::parse(R"({"groups": [{"prefx": "x."}]})")),
                    Catch::Contains("optimizer.groups[0].prefix: missing required key"));
  auto cfg = read_cfg(nlohmann::json::parse(R"({"groups": [{"prefix": "backbnoe."}]})"));
  auto p = torch::zeros({1}, torch::requires_grad());
  CHECK_THROWS_WITH(limoe::stages::build_optimizer({{"backbone.w", p}}, cfg),
                    Catch::Contains("prefix \"backbnoe.\" matches no trainable parameter"));
  auto full = read_cfg(nlohmann::json::parse(R"({"lr": 0.003, "weight_decay": 0.2, "betas": [0.8, 0.99], "eps": 1e-6,
      "clip_grad_norm": 5})"));
  CHECK(full.betas[0] == 0.8);
  CHECK(full.eps == 1e-6);
  CHECK(full.clip_grad_norm == 5);
}

TEST_CASE("Gradient clipping by global norm", "[stages][optimizer]") {
  auto a = torch::zeros({2}, torch::requires_grad());
  auto b = torch::zeros({1}, torch::requires_grad());
  auto unused = torch::zeros({1}, torch::requires_grad());
  a.mutable_grad() = torch::tensor({3.0f, 0.0f});
  b.mutable_grad() = torch::tensor({4.0f});  // global norm 5
  CHECK(limoe::stages::grad_norm({a, b, unused}) == Approx(5.0));
  const double before = limoe::stages::clip_grad_norm({a, b, unused}, 1.0);
  CHECK(before == Approx(5.0));
  CHECK(a.grad()[0].item<float>() == Approx(0.6f).epsilon(1e-5));
  CHECK(b.grad()[0].item<float>() == Approx(0.8f).epsilon(1e-5));
  CHECK(limoe::stages::grad_norm({a, b}) == Approx(1.0).epsilon(1e-5));
  // Below the threshold: unchanged.
  limoe::stages::clip_grad_norm({a, b}, 10.0);
  CHECK(b.grad()[0].item<float>() == Approx(0.8f).epsilon(1e-5));
}
