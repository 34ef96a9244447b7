// limoe::dense_linear against ATen's matmul in float64 (an independent reference), the split of
// the columns into inputs, strided inputs, every tile ISA and 1 vs 2 threads (bit for bit), the
// bf16 path within its rounding, and the refusals.
#include <ATen/ATen.h>
#include <torch/torch.h>

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "ops/dense_linear.h"
#include "tests/ops/op_test_utils.h"

namespace {

// [x_1 | x_2 | ...] W^T + b in float64.
at::Tensor dense_reference(const std::vector<at::Tensor>& xs, const at::Tensor& w, const at::Tensor& b) {
  std::vector<at::Tensor> d;
  for (const auto& x : xs) d.push_back(x.to(at::kDouble));
  at::Tensor y = at::matmul(at::cat(d, 1), w.to(at::kDouble).t());
  return b.defined() ? y + b.to(at::kDouble) : y;
}

// What |error| a float32 dot product of length k can reach: k ulps of the sum of |terms|.
at::Tensor dense_bound(const std::vector<at::Tensor>& xs, const at::Tensor& w, const at::Tensor& b,
                       double rel) {
  std::vector<at::Tensor> d;
  for (const auto& x : xs) d.push_back(x.to(at::kDouble).abs());
  at::Tensor s = at::matmul(at::cat(d, 1), w.to(at::kDouble).abs().t());
  if (b.defined()) s = s + b.to(at::kDouble).abs();
  return s * rel + 1e-30;
}

}  // namespace

TEST_CASE("dense_linear fp32 equals the float64 product to fp32 rounding, for split and strided inputs",
          "[ops][dense_linear]") {
  for (auto [n, k1, k2, o] : std::vector<std::array<int64_t, 4>>{{1, 3, 5, 7}, {250, 64, 64, 128}, {97, 40, 24, 33}}) {
    INFO(n << " rows, " << k1 << "+" << k2 << " -> " << o);
    at::Tensor a = at::randn({n, k1}), w = at::randn({o, k1 + k2}), b = at::randn({o});
    at::Tensor planes = at::randn({k2, n});  // its transpose is a strided [n, k2] input
    at::Tensor bt = planes.t();
    if (n > 1) REQUIRE(!bt.is_contiguous());
    at::Tensor y = limoe::ops::dense_linear({a, bt}, w, b);
    REQUIRE(y.sizes() == at::IntArrayRef({n, o}));
    REQUIRE(y.scalar_type() == at::kFloat);
    at::Tensor ref = dense_reference({a, bt}, w, b);
    const double rel = (k1 + k2 + 1) * std::ldexp(1.0, -24);
    CHECK(((y.to(at::kDouble) - ref).abs() <= dense_bound({a, bt}, w, b, rel)).all().item<bool>());
    // The same FMA chain whatever the split of the columns: one contiguous input gives the same bits.
    at::Tensor whole = limoe::ops::dense_linear({at::cat({a, bt}, 1)}, w, b);
    CHECK(limoe::test::bit_identical(whole, y));
    // Without bias.
    at::Tensor nob = limoe::ops::dense_linear({a, bt}, w, c10::nullopt);
    CHECK(((nob.to(at::kDouble) - dense_reference({a, bt}, w, at::Tensor())).abs() <=
           dense_bound({a, bt}, w, at::Tensor(), rel))
              .all()
              .item<bool>());
  }
}

TEST_CASE("dense_linear: bit-identical over tile ISAs and thread counts, float64 too", "[ops][dense_linear]") {
  for (auto dtype : {at::kFloat, at::kDouble}) {
    at::Tensor a = at::randn({301, 48}, at::kDouble).to(dtype);
    at::Tensor bt = at::randn({80, 301}, at::kDouble).to(dtype).t();
    at::Tensor w = at::randn({70, 128}, at::kDouble).to(dtype), b = at::randn({70}, at::kDouble).to(dtype);
    auto run = [&] { return limoe::ops::dense_linear({a, bt}, w, b); };
    const at::Tensor want = limoe::test::with_threads(1, run);
    if (dtype == at::kDouble)
      CHECK(at::allclose(want, dense_reference({a, bt}, w, b), 1e-12, 1e-12));
    for (const std::string& isa : limoe::ops::cpu::available_tile_isas()) {
      INFO(dtype << " tile ISA " << isa);
      const at::Tensor got = limoe::test::with_tile_isa(isa, [&] { return limoe::test::with_threads(2, run); });
      CHECK(limoe::test::bit_identical(got, want));
    }
  }
}

TEST_CASE("dense_linear bf16: inputs and weight rounded once, fp32 accumulation, fp32 result",
          "[ops][dense_linear][bf16]") {
  std::vector<std::string> isas = {"scalar"};
  if (limoe::ops::cpu::cpu_has_bf16()) isas.push_back("avx512");
  at::Tensor a = at::randn({203, 37});                          // fp32 input, rounded by the op
  at::Tensor planes = at::randn({64, 203}).to(at::kBFloat16);  // a strided bf16 input
  at::Tensor bt = planes.t();
  at::Tensor w = (at::randn({45, 101}) / 10).to(at::kBFloat16);
  at::Tensor b = at::randn({45});
  // The reference on exactly the values the op multiplies: a rounded to bf16.
  const std::vector<at::Tensor> rounded{a.to(at::kBFloat16), bt};
  at::Tensor ref = dense_reference(rounded, w, b);
  at::Tensor bound = dense_bound(rounded, w, b, 2e-6);
  for (const std::string& isa : isas) {
    INFO("tile ISA " << isa);
    at::Tensor y = limoe::test::with_tile_isa(isa, [&] {
      at::Tensor one = limoe::test::with_threads(1, [&] { return limoe::ops::dense_linear({a, bt}, w, b); });
      at::Tensor two = limoe::test::with_threads(2, [&] { return limoe::ops::dense_linear({a, bt}, w, b); });
      CHECK(limoe::test::bit_identical(one, two));
      return two;
    });
    REQUIRE(y.scalar_type() == at::kFloat);
    CHECK(((y.to(at::kDouble) - ref).abs() <= bound).all().item<bool>());
  }
  // Rounding really happens: the exact fp32 input gives a different (un-rounded) product.
  at::Tensor exact = dense_reference({a, bt}, w, b);
  CHECK((exact - ref).abs().max().item<double>() > 1e-4);
}

TEST_CASE("dense_linear refuses bad arguments and gradients with a message", "[ops][dense_linear]") {
  at::Tensor x = at::randn({4, 3}), w = at::randn({2, 3});
  using Catch::Matchers::Contains;
  CHECK_THROWS_WITH(limoe::ops::dense_linear({}, w, c10::nullopt), Contains("at least one"));
  CHECK_THROWS_WITH(limoe::ops::dense_linear({x}, at::randn({2, 4}), c10::nullopt), Contains("columns"));
  CHECK_THROWS_WITH(limoe::ops::dense_linear({x, at::randn({5, 1})}, at::randn({2, 4}), c10::nullopt),
                    Contains("rows"));
  CHECK_THROWS_WITH(limoe::ops::dense_linear({x.to(at::kDouble)}, w, c10::nullopt), Contains("inputs[0]"));
  CHECK_THROWS_WITH(limoe::ops::dense_linear({x}, w, at::randn({3})), Contains("bias"));
  CHECK_THROWS_WITH(limoe::ops::dense_linear({x}, w.to(at::kInt), c10::nullopt), Contains("weight"));
  at::Tensor wg = w.clone().requires_grad_(true);
  CHECK_THROWS_WITH(limoe::ops::dense_linear({x}, wg, c10::nullopt), Contains("inference only"));
  torch::NoGradGuard no_grad;
  CHECK(limoe::ops::dense_linear({x}, wg, c10::nullopt).sizes() == at::IntArrayRef({4, 2}));
  CHECK(limoe::ops::dense_linear({at::randn({0, 3})}, w, c10::nullopt).size(0) == 0);
}
