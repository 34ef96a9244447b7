// Losses of stages/losses/: hand-computed values, independent slow references and central
// finite-difference gradients in double.
#include "stages/losses/boundary_loss.h"
#include "stages/losses/contrastive_loss.h"
#include "stages/losses/cross_entropy.h"
#include "stages/losses/lovasz_softmax.h"
#include "tests/support/tensor_values.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <vector>

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace ls = limoe::stages::losses;
using Catch::Matchers::Contains;

using limoe::test::dbl;
torch::Tensor lng(std::vector<int64_t> v, std::vector<int64_t> shape) {
  return torch::tensor(v, torch::kLong).reshape(shape);
}

// Max |autograd - central difference| of scalar f at x (double), relative to max(1, |grad|).
double gradient_error(const std::function<torch::Tensor(const torch::Tensor&)>& f, torch::Tensor x,
                      double h = 1e-6) {
  x = x.detach().clone().set_requires_grad(true);
  const torch::Tensor y = f(x);
  REQUIRE(y.dim() == 0);
  const torch::Tensor analytic = torch::autograd::grad({y}, {x})[0].contiguous();
  torch::Tensor xp = x.detach().clone().contiguous();
  auto* data = xp.data_ptr<double>();
  const auto* ga = analytic.data_ptr<double>();
  double worst = 0.0;
  for (int64_t i = 0; i < xp.numel(); ++i) {
    const double keep = data[i];
    data[i] = keep + h;
    const double up = f(xp).item<double>();
    data[i] = keep - h;
    const double down = f(xp).item<double>();
    data[i] = keep;
    const double numeric = (up - down) / (2.0 * h);
    worst = std::max(worst, std::abs(numeric - ga[i]) / std::max(1.0, std::abs(ga[i])));
  }
  return worst;
}

// Slow reference of the Lovasz extension for one class, from its definition in Berman et al.:
// the Jaccard loss of a mispredicted set M is Delta(M) = |M| / |F u M| (F = points of the class);
// sort the errors descending, loss = sum_k e_k (Delta(first k) - Delta(first k-1)).
double lovasz_reference_class(const std::vector<double>& err, const std::vector<bool>& fg) {
  std::vector<size_t> order(err.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return err[a] > err[b]; });
  const auto delta = [&](size_t k) {  // Delta of the set of the first k sorted points
    if (k == 0) return 0.0;
    size_t f_total = 0, outside_f = 0;
    for (bool g : fg) f_total += g ? 1 : 0;
    for (size_t j = 0; j < k; ++j) outside_f += fg[order[j]] ? 0 : 1;
    return static_cast<double>(k) / static_cast<double>(f_total + outside_f);
  };
  double loss = 0.0;
  for (size_t k = 1; k <= order.size(); ++k) loss += err[order[k - 1]] * (delta(k) - delta(k - 1));
  return loss;
}

double lovasz_reference(const torch::Tensor& probs, const torch::Tensor& labels, int64_t ignore) {
  const int64_t c = probs.size(1);
  std::vector<int64_t> rows;
  for (int64_t i = 0; i < labels.size(0); ++i) {
    if (labels[i].item<int64_t>() != ignore) rows.push_back(i);
  }
  double sum = 0.0;
  int present = 0;
  for (int64_t cls = 0; cls < c; ++cls) {
    std::vector<double> err;
    std::vector<bool> fg;
    bool any = false;
    for (int64_t i : rows) {
      const bool g = labels[i].item<int64_t>() == cls;
      any = any || g;
      fg.push_back(g);
      err.push_back(std::abs((g ? 1.0 : 0.0) - probs[i][cls].item<double>()));
    }
    if (!any) continue;
    sum += lovasz_reference_class(err, fg);
    ++present;
  }
  return present == 0 ? 0.0 : sum / present;
}

}  // namespace

TEST_CASE("cross_entropy: hand values, ignore, weights, image layout", "[stages][losses][ce]") {
  // Point 0: uniform over 3 classes, label 1 -> ln 3. Point 1: softmax(0, ln 2, 0) = (1/4, 1/2,
  // 1/4), label 0 -> ln 4. Point 2: ignored (label 3 = C), its logits must not matter.
  const torch::Tensor logits = dbl({0, 0, 0, 0, std::log(2.0), 0, 50, -20, 3}, {3, 3});
  const torch::Tensor labels = lng({1, 0, 3}, {3});
  SECTION("mean over the non-ignored points") {
    const double expect = (std::log(3.0) + std::log(4.0)) / 2.0;
    CHECK(ls::cross_entropy(logits, labels, 3).item<double>() == Approx(expect).epsilon(1e-12));
  }
  SECTION("class weights: sum w_y nll / sum w_y") {
    const torch::Tensor w = dbl({2.0, 1.0, 0.5}, {3});
    const double expect = (1.0 * std::log(3.0) + 2.0 * std::log(4.0)) / 3.0;
    CHECK(ls::cross_entropy(logits, labels, 3, w).item<double>() == Approx(expect).epsilon(1e-12));
    // A weight sum of zero counts nothing: 0, not NaN.
    const torch::Tensor zero_w = dbl({0.0, 0.0, 1.0}, {3});
    CHECK(ls::cross_entropy(logits, labels, 3, zero_w).item<double>() == 0.0);
  }
  SECTION("ignore index inside [0, C) is skipped too") {
    // Label 2 ignored: only point 0 (ln 3) counts; point 1 relabelled 2.
    CHECK(ls::cross_entropy(logits, lng({1, 2, 2}, {3}), 2).item<double>() ==
          Approx(std::log(3.0)).epsilon(1e-12));
  }
  SECTION("nothing counted gives 0 and a zero gradient, not NaN") {
    const torch::Tensor x = logits.clone().set_requires_grad(true);
    const torch::Tensor loss = ls::cross_entropy(x, lng({3, 3, 3}, {3}), 3);
    CHECK(loss.item<double>() == 0.0);
    loss.backward();
    CHECK(x.grad().abs().max().item<double>() == 0.0);
    CHECK(ls::cross_entropy(torch::zeros({0, 3}, torch::kDouble), lng({}, {0}), 3).item<double>() ==
          0.0);
  }
  SECTION("[B, C, H, W] logits with [B, H, W] labels") {
    // The same two counted points as pixels of a 1x1x3 image (C moved to dim 1).
    const torch::Tensor img = logits.t().reshape({1, 3, 1, 3});
    CHECK(ls::cross_entropy(img, labels.reshape({1, 1, 3}), 3).item<double>() ==
          Approx((std::log(3.0) + std::log(4.0)) / 2.0).epsilon(1e-12));
  }
  SECTION("bad labels and shapes throw naming the problem") {
    CHECK_THROWS_WITH(ls::cross_entropy(logits, lng({1, 5, 0}, {3}), 3), Contains("label 5"));
    CHECK_THROWS_WITH(ls::cross_entropy(logits, lng({1, 0}, {2}), 3), Contains("labels must have"));
    CHECK_THROWS_WITH(ls::cross_entropy(logits, labels, 3, dbl({1, 1}, {2})),
                      Contains("class_weights"));
  }
  SECTION("gradient = central differences (double)") {
    torch::manual_seed(3);
    const torch::Tensor x = torch::randn({6, 4}, torch::kDouble);
    const torch::Tensor y = lng({0, 3, 4, 2, 1, 3}, {6});
    const torch::Tensor w = dbl({0.5, 1.0, 2.0, 1.5}, {4});
    CHECK(gradient_error([&](const torch::Tensor& t) { return ls::cross_entropy(t, y, 4, w); }, x) <
          1e-7);
    // And the value equals LibTorch's own weighted CrossEntropyLoss with ignore_index.
    namespace F = torch::nn::functional;
    const double ref =
        F::cross_entropy(x, y, F::CrossEntropyFuncOptions().weight(w).ignore_index(4)).item<double>();
    CHECK(ls::cross_entropy(x, y, 4, w).item<double>() == Approx(ref).epsilon(1e-12));
  }
}

TEST_CASE("lovasz_softmax: hand value over present classes", "[stages][losses][lovasz]") {
  // Worked by hand (docs/architecture.md 7.1). Class 0: fg (1,1,0), errors (0.2, 0.6, 0.3); sorted 0.6 (g 1),
  // 0.3 (g 0), 0.2 (g 1); G = 2; J = 1 - (1/2, 1/3, 0) = (1/2, 2/3, 1); w = (1/2, 1/6, 1/3);
  // loss_0 = 0.3 + 0.05 + 0.2/3 = 5/12. Class 1: fg (0,0,1), same errors; sorted g (0, 1, 0),
  // G = 1; J = (1/2, 1, 1); w = (1/2, 1/2, 0); loss_1 = 0.45. Mean = 13/30.
  // Class 2 has probability 0 everywhere and no label: absent, so not averaged in (it would
  // give 0 and pull the mean to 26/90). A 4th point carries the ignore label.
  const torch::Tensor probs =
      dbl({0.8, 0.2, 0.0, 0.4, 0.6, 0.0, 0.3, 0.7, 0.0, 0.1, 0.1, 0.8}, {4, 3});
  SECTION("ignore outside [0, C)") {
    CHECK(ls::lovasz_softmax_from_probs(probs, lng({0, 0, 1, 3}, {4}), 3).item<double>() ==
          Approx(13.0 / 30.0).epsilon(1e-12));
  }
  SECTION("ignore inside [0, C): the ignored class 2 becomes absent") {
    CHECK(ls::lovasz_softmax_from_probs(probs, lng({0, 0, 1, 2}, {4}), 2).item<double>() ==
          Approx(13.0 / 30.0).epsilon(1e-12));
  }
  SECTION("lovasz_grad weights") {
    const torch::Tensor w = ls::lovasz_grad(dbl({1, 0, 1}, {3}));
    CHECK(w[0].item<double>() == Approx(0.5));
    CHECK(w[1].item<double>() == Approx(1.0 / 6.0));
    CHECK(w[2].item<double>() == Approx(1.0 / 3.0));
  }
  SECTION("hard predictions give the mean Jaccard loss 1 - IoU") {
    // labels (0,0,1,1,2), predictions (0,1,1,1,0): IoU_0 = 1/3, IoU_1 = 2/3, IoU_2 = 0.
    const torch::Tensor hard =
        torch::one_hot(lng({0, 1, 1, 1, 0}, {5}), 3).to(torch::kDouble);
    const double expect = ((1 - 1.0 / 3) + (1 - 2.0 / 3) + 1.0) / 3.0;
    CHECK(ls::lovasz_softmax_from_probs(hard, lng({0, 0, 1, 1, 2}, {5}), 3).item<double>() ==
          Approx(expect).epsilon(1e-12));
    // A perfect prediction costs nothing.
    CHECK(ls::lovasz_softmax_from_probs(torch::one_hot(lng({0, 2, 1}, {3}), 3).to(torch::kDouble),
                                        lng({0, 2, 1}, {3}), 3)
              .item<double>() == Approx(0.0).margin(1e-15));
  }
  SECTION("no counted point gives 0") {
    CHECK(ls::lovasz_softmax_from_probs(probs, lng({3, 3, 3, 3}, {4}), 3).item<double>() == 0.0);
  }
}

TEST_CASE("lovasz_softmax: slow reference, image layout, gradients", "[stages][losses][lovasz]") {
  torch::manual_seed(11);
  for (int trial = 0; trial < 4; ++trial) {
    const int64_t n = 5 + 7 * trial, c = 2 + trial;
    const torch::Tensor probs = torch::softmax(torch::randn({n, c}, torch::kDouble) * 2.0, 1);
    // Labels over [0, C] (C = ignore); class C-1 left out in odd trials to test absence.
    torch::Tensor labels = torch::randint(0, c + 1, {n}, torch::kLong);
    if (trial % 2 == 1) labels.masked_fill_(labels == c - 1, c);
    const double expect = lovasz_reference(probs, labels, c);
    CHECK(ls::lovasz_softmax_from_probs(probs, labels, c).item<double>() ==
          Approx(expect).epsilon(1e-12));
  }
  // [B, C, H, W] with [B, H, W]: pixels pooled over the batch like points.
  const torch::Tensor logits = torch::randn({2, 3, 2, 4}, torch::kDouble);
  const torch::Tensor labels = torch::randint(0, 4, {2, 2, 4}, torch::kLong);
  const torch::Tensor rows = torch::softmax(logits, 1).permute({0, 2, 3, 1}).reshape({-1, 3});
  CHECK(ls::lovasz_softmax(logits, labels, 3).item<double>() ==
        Approx(lovasz_reference(rows, labels.reshape({-1}), 3)).epsilon(1e-12));
  // Gradient through the softmax (the sorted order is constant almost everywhere).
  const torch::Tensor x = torch::randn({7, 3}, torch::kDouble);
  const torch::Tensor y = lng({0, 1, 2, 3, 1, 1, 0}, {7});
  CHECK(gradient_error([&](const torch::Tensor& t) { return ls::lovasz_softmax(t, y, 3); }, x) <
        1e-7);
  CHECK_THROWS_WITH(ls::lovasz_softmax(x, lng({0, 1, 2, 3, 1, 1, -1}, {7}), 3),
                    Contains("label -1"));
}

TEST_CASE("boundary_loss: hand values", "[stages][losses][boundary]") {
  const double e = 1e-7;
  const auto bf1 = [e](double inter, double sum_p, double sum_y) {
    const double prec = inter / (sum_p + e), rec = inter / (sum_y + e);
    return 2.0 * prec * rec / (prec + rec + e);
  };
  SECTION("1x3 row: padding never wins the max") {
    // labels (0, 0, 1). Class 0: 1-Y = (0,0,1), pooled (0,1,1), Y_b = (0,1,0); P(0) = (.9,.6,.2):
    // 1-P = (.1,.4,.8), pooled (.4,.8,.8), P_b = (.3,.4,0): inter .4, sum P_b .7, sum Y_b 1.
    // Class 1: Y_b = (0,0,1); 1-P = (.9,.6,.2), pooled (.9,.9,.6), P_b = (0,.3,.4): same sums.
    // Without the 1e-7 terms BF1 = 8/17 for both classes, loss 9/17.
    const torch::Tensor probs = dbl({0.9, 0.6, 0.2, 0.1, 0.4, 0.8}, {1, 2, 1, 3});
    const double expect = 1.0 - bf1(0.4, 0.7, 1.0);
    CHECK(expect == Approx(9.0 / 17.0).epsilon(1e-6));
    CHECK(ls::boundary_loss_from_probs(probs, lng({0, 0, 1}, {1, 1, 3}), 2).item<double>() ==
          Approx(expect).epsilon(1e-12));
    // The same on logits: log-probabilities are logits whose softmax is probs.
    CHECK(ls::boundary_loss(probs.log(), lng({0, 0, 1}, {1, 1, 3}), 2).item<double>() ==
          Approx(expect).epsilon(1e-12));
  }
  SECTION("3x3 windows (diagonals) and the per-sample mean") {
    // Sample 0: class 1 only at the centre. Y_b(1) = centre; Y_b(0) = the 8 outer pixels (each
    // 3x3 window of a 3x3 image holds the centre). P(1) = .7 centre, .2 elsewhere: P_b(1) = .5 at
    // the centre only; P_b(0) = .5 at the 8 outer pixels. Both classes: Prec 1, Rec 1/2, BF1 2/3.
    // Sample 1: P = Y exactly, so P_b = Y_b and BF1 = 1 (up to the 1e-7 terms).
    std::vector<double> p(2 * 2 * 9);
    std::vector<int64_t> y(2 * 9, 0);
    for (int i = 0; i < 9; ++i) {
      const bool centre = i == 4;
      p[0 * 9 + i] = centre ? 0.3 : 0.8;  // sample 0, class 0
      p[1 * 9 + i] = centre ? 0.7 : 0.2;  // sample 0, class 1
      p[2 * 9 + i] = centre ? 0.0 : 1.0;  // sample 1, class 0
      p[3 * 9 + i] = centre ? 1.0 : 0.0;  // sample 1, class 1
      y[i] = y[9 + i] = centre ? 1 : 0;
    }
    const torch::Tensor probs = dbl(p, {2, 2, 3, 3});
    const double s0 = 2.0 - bf1(0.5, 0.5, 1.0) - bf1(4.0, 4.0, 8.0);
    const double s1 = 2.0 - bf1(1.0, 1.0, 1.0) - bf1(8.0, 8.0, 8.0);
    CHECK(s0 / 2.0 == Approx(1.0 / 3.0).epsilon(1e-6));
    CHECK(ls::boundary_loss_from_probs(probs, lng(y, {2, 3, 3}), 2).item<double>() ==
          Approx((s0 + s1) / 4.0).epsilon(1e-12));
  }
  SECTION("ignore index inside [0, C) is its own one-hot class (FRNet)") {
    // The 1x3 row with a third, all-zero class channel used as the ignore class (index 2) for
    // pixel 2: class 0 as before; class 1: Y_b = 0 and P_b = 0, BF1 = 0; class 2 (the ignore
    // label) plays the old class 1.
    const torch::Tensor probs = dbl({0.9, 0.6, 0.2, 0, 0, 0, 0.1, 0.4, 0.8}, {1, 3, 1, 3});
    const double expect = (2.0 * (1.0 - bf1(0.4, 0.7, 1.0)) + 1.0) / 3.0;
    CHECK(ls::boundary_loss_from_probs(probs, lng({0, 0, 2}, {1, 1, 3}), 2).item<double>() ==
          Approx(expect).epsilon(1e-12));
  }
  SECTION("ignore index outside [0, C): ignored pixels are left out") {
    // A 4th ignored pixel after the 1x3 row behaves as the image border, whatever P says there.
    const double expect = 1.0 - bf1(0.4, 0.7, 1.0);
    for (double q : {0.0, 0.35, 1.0}) {
      const torch::Tensor probs = dbl({0.9, 0.6, 0.2, q, 0.1, 0.4, 0.8, 1.0 - q}, {1, 2, 1, 4});
      CHECK(ls::boundary_loss_from_probs(probs, lng({0, 0, 1, 2}, {1, 1, 4}), 2).item<double>() ==
            Approx(expect).epsilon(1e-12));
    }
  }
  SECTION("bad input throws") {
    const torch::Tensor probs = torch::full({1, 2, 1, 3}, 0.5, torch::kDouble);
    CHECK_THROWS_WITH(ls::boundary_loss_from_probs(probs, lng({0, 7, 1}, {1, 1, 3}), 2),
                      Contains("label 7"));
    CHECK_THROWS_WITH(ls::boundary_loss_from_probs(probs, lng({0, 1}, {1, 1, 2}), 2),
                      Contains("labels must be [B, H, W]"));
    CHECK_THROWS_WITH(ls::boundary_loss(probs[0], lng({0, 1, 1}, {1, 1, 3}), 2),
                      Contains("[B, C, H, W]"));
  }
}

TEST_CASE("boundary_loss: gradient = central differences", "[stages][losses][boundary]") {
  torch::manual_seed(5);
  const torch::Tensor x = torch::randn({2, 3, 3, 4}, torch::kDouble);
  const torch::Tensor y = torch::randint(0, 4, {2, 3, 4}, torch::kLong);  // 3 = ignore (C)
  CHECK(gradient_error([&](const torch::Tensor& t) { return ls::boundary_loss(t, y, 3); }, x) <
        1e-6);
  // FRNet's layout: ignore label inside C.
  CHECK(gradient_error([&](const torch::Tensor& t) { return ls::boundary_loss(t, y.clamp_max(2), 2); },
                       x) < 1e-6);
}

TEST_CASE("contrastive_loss: hand values, forms, gradients", "[stages][losses][contrastive]") {
  // k = ((1,0), (.6,.8)), q = ((.6,.8), (0,1)): k q^T = ((.6, 0), (1, .8)); tau = .5 gives
  // s = ((1.2, 0), (2, 1.6)). Released: loss_0 = ln(1 + e^-1.2), loss_1 = ln(1 + e^.4).
  // Paper eq. 3 (positive out of the denominator): loss_0 = 0 - 1.2, loss_1 = 2 - 1.6.
  const torch::Tensor k = dbl({1, 0, 0.6, 0.8}, {2, 2});
  const torch::Tensor q = dbl({0.6, 0.8, 0, 1}, {2, 2});
  const double released = (std::log1p(std::exp(-1.2)) + std::log1p(std::exp(0.4))) / 2.0;
  CHECK(ls::contrastive_loss(k, q, 0.5).item<double>() == Approx(released).epsilon(1e-12));
  CHECK(ls::contrastive_loss(k, q, 0.5, ls::ContrastiveForm::kPaperEq3).item<double>() ==
        Approx(-0.4).epsilon(1e-12));
  // Default tau 0.07 and the released form: k = I, q = ((.6,.8), (.8,.6)) gives s_00 = s_11 =
  // .6/tau and s_01 = s_10 = .8/tau, so each row costs ln(1 + e^(.2/.07)).
  const torch::Tensor eye = torch::eye(2, torch::kDouble);
  CHECK(ls::contrastive_loss(eye, dbl({0.6, 0.8, 0.8, 0.6}, {2, 2})).item<double>() ==
        Approx(std::log1p(std::exp(0.2 / 0.07))).epsilon(1e-12));
  // Direction: softmax over q (superpixels) for each k row; swapping k and q changes the value.
  CHECK(ls::contrastive_loss(q, k, 0.5).item<double>() != Approx(released).epsilon(1e-6));
  CHECK(ls::parse_contrastive_form("paper_eq3") == ls::ContrastiveForm::kPaperEq3);
  CHECK(ls::parse_contrastive_form("released") == ls::ContrastiveForm::kReleased);
  CHECK_THROWS_WITH(ls::parse_contrastive_form("infonce"), Contains("infonce"));
  // Edge cases.
  CHECK(ls::contrastive_loss(torch::zeros({0, 4}, torch::kDouble), torch::zeros({0, 4}, torch::kDouble))
            .item<double>() == 0.0);
  CHECK_THROWS_WITH(ls::contrastive_loss(k.narrow(0, 0, 1), q.narrow(0, 0, 1), 0.5,
                                         ls::ContrastiveForm::kPaperEq3),
                    Contains("at least 2"));
  CHECK_THROWS_WITH(ls::contrastive_loss(k, q.narrow(0, 0, 1)), Contains("equal shapes"));
  CHECK_THROWS_WITH(ls::contrastive_loss(k, q, 0.0), Contains("temperature"));
  // Gradients in k and in q, both forms.
  torch::manual_seed(7);
  const torch::Tensor a = torch::randn({4, 3}, torch::kDouble);
  const torch::Tensor b = torch::randn({4, 3}, torch::kDouble);
  for (auto form : {ls::ContrastiveForm::kReleased, ls::ContrastiveForm::kPaperEq3}) {
    CHECK(gradient_error([&](const torch::Tensor& t) { return ls::contrastive_loss(t, b, 0.3, form); },
                         a) < 1e-7);
    CHECK(gradient_error([&](const torch::Tensor& t) { return ls::contrastive_loss(a, t, 0.3, form); },
                         b) < 1e-7);
  }
}

// FRNet's frustum-head forms: values from tests/stages/reference/frnet_range_losses.py (PyTorch,
// written from docs/upstream.md 2.4 / 2.5), run once with
//   /usr/bin/python3 tests/stages/reference/frnet_range_losses.py
// on the closed-form inputs rebuilt here: B 2, C 3, 3x4 images, 6 of 24 pixels ignored (label 3).
TEST_CASE("FRNet range forms: CE over all pixels and unlabelled-as-class boundary = PyTorch",
          "[stages][losses][frnet]") {
  const int64_t b = 2, c = 3, h = 3, w = 4;
  std::vector<double> x(static_cast<size_t>(b * c * h * w));
  for (size_t i = 0; i < x.size(); ++i) x[i] = 2.0 * std::sin(0.7 * static_cast<double>(i + 1));
  std::vector<int64_t> y(static_cast<size_t>(b * h * w));
  for (size_t i = 0; i < y.size(); ++i) y[i] = static_cast<int64_t>((i * 5 + i / 4) % 4);
  const torch::Tensor logits = dbl(x, {b, c, h, w});
  const torch::Tensor labels = lng(y, {b, h, w});
  REQUIRE((labels == 3).sum().item<int64_t>() == 6);
  SECTION("CE: sum of the labelled pixels' nll over all 24 pixels (mmdet avg_non_ignore=False)") {
    CHECK(ls::cross_entropy_over_all(logits, labels, 3).item<double>() ==
          Approx(1.4030030941759).epsilon(1e-12));
    CHECK(ls::cross_entropy_over_all(logits, labels, 3, dbl({0.5, 2.0, 1.5}, {3})).item<double>() ==
          Approx(2.12752443246862).epsilon(1e-12));
    // = the labelled mean scaled by 18 / 24: the two forms differ exactly by the ignored share.
    CHECK(ls::cross_entropy_over_all(logits, labels, 3).item<double>() ==
          Approx(ls::cross_entropy(logits, labels, 3).item<double>() * 18.0 / 24.0).epsilon(1e-12));
    // Every pixel ignored: nothing labelled contributes, the loss is exactly 0 (not NaN).
    CHECK(ls::cross_entropy_over_all(dbl({0.1, 0.2, 0.3, 0.4, 0.5, 0.6}, {1, 3, 1, 2}), lng({3, 3}, {1, 1, 2}), 3,
                                     torch::Tensor())
              .item<double>() == 0.0);
  }
  SECTION("boundary: unlabelled pixels are 'not c' in every channel, so they form boundaries") {
    const double got = ls::boundary_loss_unlabelled_as_class(logits, labels, 3).item<double>();
    CHECK(got == Approx(0.714074231400305).epsilon(1e-12));
    // The masked form (ignored pixels left out) is a different number on the same input.
    CHECK(std::abs(got - ls::boundary_loss(logits, labels, 3).item<double>()) > 1e-3);
    // Hand case: a 1x3 row (0, 0, ignore), C 2. Class 0: 1-Y = (0,0,1) -> Y_b = (0,1,0), as if
    // the ignored pixel were class 1; P(0) = (.9,.6,.2) as in "hand values": BF1(.4, .7, 1).
    // Class 1: Y = 0 everywhere -> Y_b = 0, BF1 = 0, term 1.
    const double e = 1e-7, prec = 0.4 / (0.7 + e), rec = 0.4 / (1.0 + e);
    const double bf1 = 2.0 * prec * rec / (prec + rec + e);
    const torch::Tensor probs = dbl({0.9, 0.6, 0.2, 0.1, 0.4, 0.8}, {1, 2, 1, 3});
    CHECK(ls::boundary_loss_unlabelled_as_class_from_probs(probs, lng({0, 0, 2}, {1, 1, 3}), 2)
              .item<double>() == Approx((1.0 - bf1 + 1.0) / 2.0).epsilon(1e-12));
    CHECK_THROWS_WITH(ls::boundary_loss_unlabelled_as_class(logits, labels, 1), Contains("inside [0, 3)"));
    CHECK_THROWS_WITH(ls::boundary_loss_unlabelled_as_class(logits, labels.clamp_max(2) + 2, 3),
                      Contains("label 4"));
  }
  SECTION("gradients = central differences") {
    CHECK(gradient_error([&](const torch::Tensor& t) { return ls::cross_entropy_over_all(t, labels, 3); },
                         logits) < 1e-7);
    CHECK(gradient_error(
              [&](const torch::Tensor& t) { return ls::boundary_loss_unlabelled_as_class(t, labels, 3); },
              logits) < 1e-6);
  }
}
