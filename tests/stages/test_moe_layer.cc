// MoE layer (docs/architecture.md section 7): parameter layout, hand-computed outputs, the noise rule,
// zero-init gates, gradients (central differences in double), mixing strategies, errors.
#include "stages/common/moe_layer.h"

#include "limoe/config/config.h"
#include "tests/support/tensor_values.h"

#include <torch/torch.h>

#include <cmath>
#include <functional>
#include <map>
#include <string>
#include <vector>

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace st = limoe::stages;
using Catch::Matchers::Contains;

using limoe::test::dbl;

std::map<std::string, std::vector<int64_t>> param_shapes(torch::nn::Module& m) {
  std::map<std::string, std::vector<int64_t>> out;
  for (const auto& p : m.named_parameters()) out[p.key()] = p.value().sizes().vec();
  return out;
}

// A double-precision layer whose fusion sums expert 0 and expert 1 channel-wise (expert 2, if
// any, is left out of E) plus bias (0.5, -1), so E is easy to work out by hand.
st::MoELayer hand_layer(int64_t experts, const std::vector<double>& w_gate,
                        const std::vector<double>& w_noise, st::MoELayerOptions opts) {
  st::MoELayer layer(opts);
  layer->to(torch::kDouble);
  torch::NoGradGuard no_grad;
  layer->fusion->weight.zero_();
  for (int64_t d = 0; d < 2; ++d) {
    layer->fusion->weight[d][d] = 1.0;      // expert 0, channel d
    layer->fusion->weight[d][2 + d] = 1.0;  // expert 1, channel d
  }
  layer->fusion->bias.copy_(dbl({0.5, -1.0}, {2}));
  layer->w_gate.copy_(dbl(w_gate, {2, experts}));
  layer->w_noise.copy_(dbl(w_noise, {2, experts}));
  return layer;
}

double softplus(double x) { return std::log1p(std::exp(x)); }

}  // namespace

TEST_CASE("MoELayer: parameter names, shapes and zero init", "[stages][moe]") {
  st::MoELayer moe(st::MoELayerOptions(4, 3));
  const auto shapes = param_shapes(*moe);
  const std::map<std::string, std::vector<int64_t>> expect{{"fusion.weight", {4, 12}},
                                                           {"fusion.bias", {4}},
                                                           {"w_gate", {4, 3}},
                                                           {"w_noise", {4, 3}}};
  CHECK(shapes == expect);
  CHECK(moe->w_gate.abs().max().item<float>() == 0.0f);
  CHECK(moe->w_noise.abs().max().item<float>() == 0.0f);

  st::MoELayer two(st::MoELayerOptions(5, 2));
  CHECK(param_shapes(*two) == std::map<std::string, std::vector<int64_t>>{
                                  {"fusion.weight", {5, 10}}, {"fusion.bias", {5}},
                                  {"w_gate", {5, 2}}, {"w_noise", {5, 2}}});
  st::MoELayer concat(st::MoELayerOptions(4, 3).strategy(st::MixStrategy::kConcat));
  CHECK(param_shapes(*concat) == std::map<std::string, std::vector<int64_t>>{
                                     {"fusion.weight", {4, 12}}, {"fusion.bias", {4}}});
  st::MoELayer add(st::MoELayerOptions(4, 3).strategy(st::MixStrategy::kAdd));
  CHECK(add->parameters().empty());
  st::MoELayer avg(st::MoELayerOptions(4, 2).strategy(st::MixStrategy::kAverage));
  CHECK(avg->parameters().empty());

  // Zero init: uniform gates when the noise is off (eval), and the fused output is the mean.
  torch::manual_seed(1);
  std::vector<torch::Tensor> x{torch::randn({6, 4}), torch::randn({6, 4}), torch::randn({6, 4})};
  moe->eval();
  const st::MoEOutput out = moe->forward(x);
  CHECK(out.gates.sizes() == std::vector<int64_t>{6, 3});
  CHECK(torch::equal(out.gates, torch::full({6, 3}, 1.0f / 3.0f)));
  CHECK(torch::allclose(out.fused, (x[0] + x[1] + x[2]) / 3.0, 1e-5, 1e-6));
  // In training the noise eps * softplus(0) = eps * ln 2 already moves the gates.
  moe->train();
  const st::MoEOutput noisy = moe->forward(x);
  CHECK((noisy.gates - 1.0f / 3.0f).abs().max().item<float>() > 1e-3f);
  CHECK(torch::allclose(noisy.gates.sum(1), torch::ones({6}), 1e-5, 1e-6));
}

TEST_CASE("MoELayer: hand-computed gates and output, eval has no noise", "[stages][moe]") {
  const double l3 = std::log(3.0), l4 = std::log(4.0);
  SECTION("3 experts") {
    // Point 0: experts (1,2), (3,-1), (0,4) -> E = (1+3+.5, 2-1-1) = (4.5, 0). With
    // Z_g = ((0, ln3/4.5, ln4/4.5), (7, -2, 5)), G = (0, ln 3, ln 4): gates (1, 3, 4)/8 and
    // fused = ((1 + 9 + 0)/8, (2 - 3 + 16)/8) = (1.25, 1.875). Column 2 weighs expert 2.
    // Point 1: experts (2,0), (-2,1), (1,1) -> E = (.5, 0), G = (0, ln3/9, ln4/9).
    st::MoELayer layer = hand_layer(3, {0, l3 / 4.5, l4 / 4.5, 7, -2, 5},
                                    {0.3, -0.2, 0.1, 0.05, 0.4, -0.3}, st::MoELayerOptions(2, 3));
    layer->eval();
    const std::vector<torch::Tensor> x{dbl({1, 2, 2, 0}, {2, 2}), dbl({3, -1, -2, 1}, {2, 2}),
                                       dbl({0, 4, 1, 1}, {2, 2})};
    const st::MoEOutput out = layer->forward(x);
    const double a = 1.0, b = std::pow(3.0, 1.0 / 9.0), c = std::pow(4.0, 1.0 / 9.0);
    const double s = a + b + c;
    const torch::Tensor gates = dbl({1.0 / 8, 3.0 / 8, 4.0 / 8, a / s, b / s, c / s}, {2, 3});
    const torch::Tensor fused =
        dbl({1.25, 1.875, (2 * a - 2 * b + c) / s, (0 * a + b + c) / s}, {2, 2});
    CHECK(torch::allclose(out.gates, gates, 0, 1e-12));
    CHECK(torch::allclose(out.fused, fused, 0, 1e-12));
    // Eval twice with different seeds: the nonzero w_noise has no effect (zeta = 0).
    torch::manual_seed(123);
    const st::MoEOutput again = layer->forward(x);
    CHECK(torch::equal(again.fused, out.fused));
  }
  SECTION("2 experts") {
    // Experts (1,2), (3,-1): E = (4.5, 0); Z_g = ((0, ln3/4.5), (7, -2)): G = (0, ln 3), gates
    // (1/4, 3/4), fused = (1/4 + 9/4, 2/4 - 3/4) = (2.5, -0.25).
    st::MoELayer layer = hand_layer(2, {0, l3 / 4.5, 7, -2}, {0.3, -0.2, 0.1, 0.05},
                                    st::MoELayerOptions(2, 2));
    layer->eval();
    const st::MoEOutput out = layer->forward({dbl({1, 2}, {1, 2}), dbl({3, -1}, {1, 2})});
    CHECK(torch::allclose(out.gates, dbl({0.25, 0.75}, {1, 2}), 0, 1e-12));
    CHECK(torch::allclose(out.fused, dbl({2.5, -0.25}, {1, 2}), 0, 1e-12));
  }
}

TEST_CASE("MoELayer: training noise is eps * softplus(E Z_n)", "[stages][moe]") {
  const double l3 = std::log(3.0), l4 = std::log(4.0);
  const std::vector<double> zn{0.3, -0.2, 0.1, 0.05, 0.4, -0.3};
  const std::vector<torch::Tensor> x{dbl({1, 2, 2, 0}, {2, 2}), dbl({3, -1, -2, 1}, {2, 2}),
                                     dbl({0, 4, 1, 1}, {2, 2})};
  st::MoELayer layer =
      hand_layer(3, {0, l3 / 4.5, l4 / 4.5, 7, -2, 5}, zn, st::MoELayerOptions(2, 3));
  layer->train();
  // eps: the one [N, E] standard-normal draw the layer makes after this seed.
  torch::manual_seed(42);
  const torch::Tensor eps = torch::randn({2, 3}, torch::kDouble);
  torch::manual_seed(42);
  const st::MoEOutput out = layer->forward(x);
  // By hand: E = (4.5, 0) and (0.5, 0), so E Z_n = e0 * Z_n[0, :]; clean G as in the eval test.
  const double e0[2] = {4.5, 0.5};
  const double clean[2][3] = {{0, l3, l4}, {0, l3 / 9, l4 / 9}};
  std::vector<double> g(6);
  for (int n = 0; n < 2; ++n) {
    double sum = 0;
    for (int j = 0; j < 3; ++j) {
      const double logit = clean[n][j] + eps[n][j].item<double>() * softplus(e0[n] * zn[j]);
      g[n * 3 + j] = std::exp(logit);
      sum += g[n * 3 + j];
    }
    for (int j = 0; j < 3; ++j) g[n * 3 + j] /= sum;
  }
  CHECK(torch::allclose(out.gates, dbl(g, {2, 3}), 0, 1e-12));
  const torch::Tensor fused = out.gates.select(1, 0).unsqueeze(1) * x[0] +
                              out.gates.select(1, 1).unsqueeze(1) * x[1] +
                              out.gates.select(1, 2).unsqueeze(1) * x[2];
  CHECK(torch::allclose(out.fused, fused, 0, 1e-12));

  // Same seed twice: identical; another seed: different.
  torch::manual_seed(42);
  CHECK(torch::equal(layer->forward(x).fused, out.fused));
  torch::manual_seed(43);
  CHECK(!torch::allclose(layer->forward(x).fused, out.fused, 0, 1e-6));

  // noise_in_eval keeps the noise in eval (same draw => same result as training).
  st::MoELayer keep = hand_layer(3, {0, l3 / 4.5, l4 / 4.5, 7, -2, 5}, zn,
                                 st::MoELayerOptions(2, 3).noise_in_eval(true));
  keep->eval();
  torch::manual_seed(42);
  CHECK(torch::allclose(keep->forward(x).fused, out.fused, 0, 1e-14));
  // noise(false): training equals the clean eval output whatever the seed.
  st::MoELayer quiet = hand_layer(3, {0, l3 / 4.5, l4 / 4.5, 7, -2, 5}, zn,
                                  st::MoELayerOptions(2, 3).noise(false));
  quiet->train();
  torch::manual_seed(42);
  const torch::Tensor q1 = quiet->forward(x).fused;
  quiet->eval();
  CHECK(torch::equal(q1, quiet->forward(x).fused));
}

TEST_CASE("MoELayer: gradients reach w_gate and w_noise and match central differences",
          "[stages][moe]") {
  torch::manual_seed(9);
  const int64_t n = 5, d = 3;
  std::vector<torch::Tensor> x;
  for (int i = 0; i < 3; ++i) x.push_back(torch::randn({n, d}, torch::kDouble));
  const torch::Tensor target = torch::randn({n, d}, torch::kDouble);
  st::MoELayer layer(st::MoELayerOptions(d, 3));
  layer->to(torch::kDouble);
  layer->train();
  const auto loss_of = [&](const st::MoEOutput& o) { return ((o.fused - target).pow(2)).sum(); };

  SECTION("nonzero right from the zero init (training, noise on)") {
    torch::manual_seed(2);
    loss_of(layer->forward(x)).backward();
    CHECK(layer->w_gate.grad().abs().max().item<double>() > 1e-6);
    CHECK(layer->w_noise.grad().abs().max().item<double>() > 1e-6);
  }
  SECTION("perturbed weights: analytic = central differences for every parameter and input") {
    {
      torch::NoGradGuard no_grad;
      layer->w_gate.copy_(torch::randn({d, 3}, torch::kDouble) * 0.5);
      layer->w_noise.copy_(torch::randn({d, 3}, torch::kDouble) * 0.5);
    }
    std::vector<torch::Tensor> inputs;
    for (auto& p : layer->parameters()) inputs.push_back(p);
    for (auto& t : x) inputs.push_back(t.clone().set_requires_grad(true));
    const auto evaluate = [&]() {
      torch::manual_seed(77);  // the same eps for every evaluation
      std::vector<torch::Tensor> ex(inputs.end() - 3, inputs.end());
      return loss_of(layer->forward(ex));
    };
    const torch::Tensor loss = evaluate();
    const auto grads = torch::autograd::grad({loss}, inputs);
    const double h = 1e-6;
    double worst = 0;
    for (size_t k = 0; k < inputs.size(); ++k) {
      torch::NoGradGuard no_grad;
      torch::Tensor flat = inputs[k].view({-1});
      const torch::Tensor g = grads[k].reshape({-1});
      CHECK(g.abs().max().item<double>() > 1e-8);
      for (int64_t i = 0; i < flat.numel(); ++i) {
        const double keep = flat[i].item<double>();
        flat[i] = keep + h;
        const double up = evaluate().item<double>();
        flat[i] = keep - h;
        const double down = evaluate().item<double>();
        flat[i] = keep;
        const double numeric = (up - down) / (2 * h);
        worst = std::max(worst, std::abs(numeric - g[i].item<double>()) /
                                    std::max(1.0, std::abs(numeric)));
      }
    }
    CHECK(worst < 1e-7);
  }
}

TEST_CASE("MoELayer: concat, add and average strategies", "[stages][moe]") {
  const std::vector<torch::Tensor> x{dbl({1, 2, -1, 0}, {2, 2}), dbl({3, -1, 2, 2}, {2, 2}),
                                     dbl({0, 4, 5, -3}, {2, 2})};
  const torch::Tensor uniform = torch::full({2, 3}, 1.0 / 3.0, torch::kDouble);
  SECTION("add: sum of experts") {
    st::MoELayer layer(st::MoELayerOptions(2, 3).strategy(st::MixStrategy::kAdd));
    const st::MoEOutput out = layer->forward(x);
    CHECK(torch::allclose(out.fused, dbl({4, 5, 6, -1}, {2, 2}), 0, 1e-15));
    CHECK(torch::allclose(out.gates, uniform, 0, 1e-15));
  }
  SECTION("average: mean of experts") {
    st::MoELayer layer(st::MoELayerOptions(2, 3).strategy(st::MixStrategy::kAverage));
    const st::MoEOutput out = layer->forward(x);
    CHECK(torch::allclose(out.fused, dbl({4.0 / 3, 5.0 / 3, 2, -1.0 / 3}, {2, 2}), 0, 1e-15));
    CHECK(torch::allclose(out.gates, uniform, 0, 1e-15));
  }
  SECTION("concat: Linear(E*D -> D) of the concatenation") {
    st::MoELayer layer(st::MoELayerOptions(2, 3).strategy(st::MixStrategy::kConcat));
    layer->to(torch::kDouble);
    {
      torch::NoGradGuard no_grad;
      // Row 0 takes expert 0 ch 0 minus expert 2 ch 1; row 1 = 2 * expert 1 ch 1 + 1.
      layer->fusion->weight.copy_(dbl({1, 0, 0, 0, 0, -1, 0, 0, 0, 2, 0, 0}, {2, 6}));
      layer->fusion->bias.copy_(dbl({0, 1}, {2}));
    }
    const st::MoEOutput out = layer->forward(x);
    CHECK(torch::allclose(out.fused, dbl({1 - 4, 2 * -1 + 1, -1 + 3, 2 * 2 + 1}, {2, 2}), 0, 1e-15));
    CHECK(torch::allclose(out.gates, uniform, 0, 1e-15));
  }
  CHECK(st::parse_mix_strategy("concat") == st::MixStrategy::kConcat);
  CHECK(st::to_string(st::MixStrategy::kAverage) == "average");
  CHECK_THROWS_WITH(st::parse_mix_strategy("max"), Contains("\"max\""));
}

TEST_CASE("MoELayer: options from config and input errors", "[stages][moe]") {
  const limoe::config::Json j = {{"strategy", "average"}, {"noise", false}, {"noise_in_eval", true}};
  limoe::config::ConfigObject cfg(j, "model.moe", "test.json");
  const st::MoELayerOptions o = st::MoELayerOptions::from_config(cfg, 16, 2);
  cfg.finish();
  CHECK(o.dim() == 16);
  CHECK(o.num_experts() == 2);
  CHECK(o.strategy() == st::MixStrategy::kAverage);
  CHECK(!o.noise());
  CHECK(o.noise_in_eval());
  const limoe::config::Json bad = {{"strategy", "sum"}};
  limoe::config::ConfigObject bad_cfg(bad, "model.moe", "test.json");
  CHECK_THROWS_WITH(st::MoELayerOptions::from_config(bad_cfg, 4, 3),
                    Contains("model.moe.strategy") && Contains("sum"));

  CHECK_THROWS_WITH(st::MoELayer(st::MoELayerOptions(4, 4)), Contains("num_experts"));
  st::MoELayer layer(st::MoELayerOptions(4, 3));
  const torch::Tensor a = torch::randn({5, 4});
  CHECK_THROWS_WITH(layer->forward({a, a}), Contains("expected 3 expert tensors"));
  CHECK_THROWS_WITH(layer->forward({a, a, torch::randn({5, 3})}), Contains("expert 2"));
  CHECK_THROWS_WITH(layer->forward({a, torch::randn({4, 4}), a}), Contains("expert 1 has 4 rows"));
  CHECK_THROWS_WITH(layer->forward({a.to(torch::kDouble), a.to(torch::kDouble), a.to(torch::kDouble)}),
                    Contains("->to()"));
  // No points: empty output, no error.
  const torch::Tensor none = torch::zeros({0, 4});
  const st::MoEOutput empty = layer->forward({none, none, none});
  CHECK(empty.fused.sizes() == std::vector<int64_t>{0, 4});
  CHECK(empty.gates.sizes() == std::vector<int64_t>{0, 3});
}
