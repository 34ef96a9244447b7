// limoe::scatter_reduce, limoe::scatter_max and limoe::segment_mean against slow loops, hand-made
// ties, central-difference gradients and thread-count determinism.
#include <ATen/ATen.h>

#include <cmath>
#include <limits>

#include "ops/scatter_reduce.h"
#include "ops/segment_mean.h"
#include "tests/ops/op_test_utils.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

// Slow reference: per target and channel, loop over all rows in order.
void reference_reduce(const at::Tensor& src, const at::Tensor& index, int64_t size,
                      const std::string& reduce, bool skip_negative, at::Tensor& out,
                      at::Tensor& argmax) {
  const at::Tensor s = src.to(at::kDouble).contiguous();
  const int64_t n = s.size(0), c = s.size(1);
  out = at::zeros({size, c}, at::kDouble);
  argmax = at::full({size, c}, -1, at::kLong);
  auto sa = s.accessor<double, 2>();
  auto ia = index.accessor<int64_t, 1>();
  auto oa = out.accessor<double, 2>();
  auto aa = argmax.accessor<int64_t, 2>();
  for (int64_t t = 0; t < size; ++t) {
    for (int64_t j = 0; j < c; ++j) {
      double acc = 0;
      int64_t count = 0;
      for (int64_t i = 0; i < n; ++i) {
        if (ia[i] != t) continue;
        if (reduce == "max") {
          if (count == 0 || sa[i][j] > acc) {
            acc = sa[i][j];
            aa[t][j] = i;
          }
        } else {
          acc += sa[i][j];
        }
        ++count;
      }
      if (reduce == "mean" && count > 0) acc /= count;
      oa[t][j] = acc;
    }
  }
  (void)skip_negative;
}

}  // namespace

TEST_CASE("scatter_reduce equals a slow loop", "[ops][scatter]") {
  for (auto dtype : {at::kFloat, at::kDouble}) {
    for (std::string reduce : {"sum", "mean", "max"}) {
      for (int64_t n : {0, 1, 6, 500}) {
        DYNAMIC_SECTION(reduce << " dtype " << dtype << " N " << n) {
          const int64_t size = 13;  // more targets than some N: empty targets give 0
          at::Tensor src = at::randn({n, 5}, at::kDouble).to(dtype);
          at::Tensor index = at::randint(0, size, {n}, at::kLong);
          at::Tensor out = limoe::ops::scatter_reduce(src, index, size, reduce);
          at::Tensor want, want_arg;
          reference_reduce(src, index, size, reduce, false, want, want_arg);
          REQUIRE(out.sizes() == want.sizes());
          REQUIRE(out.scalar_type() == dtype);
          const double tol = dtype == at::kFloat ? 1e-5 : 1e-12;
          CHECK(at::allclose(out.to(at::kDouble), want, tol, tol));
          if (reduce == "max") {
            auto [mx, arg] = limoe::ops::scatter_max(src, index, size);
            CHECK(at::equal(arg, want_arg));
            CHECK(at::equal(mx, out));
          }
        }
      }
    }
  }
}

TEST_CASE("scatter_max keeps the lowest row on ties and accepts 1-D input", "[ops][scatter]") {
  at::Tensor src = at::tensor({2.0, 5.0, 5.0, 1.0, 5.0, -3.0}, at::kDouble);
  at::Tensor index = at::tensor({0, 0, 1, 0, 1, 3}, at::kLong);
  auto [mx, arg] = limoe::ops::scatter_max(src, index, 4);
  CHECK(at::equal(mx, at::tensor({5.0, 5.0, 0.0, -3.0}, at::kDouble)));
  CHECK(at::equal(arg, at::tensor({1, 2, -1, 5}, at::kLong)));
  // Backward goes to the argmax row only.
  at::Tensor x = src.clone().requires_grad_(true);
  limoe::ops::scatter_reduce(x, index, 4, "max").sum().backward();
  CHECK(at::equal(x.grad(), at::tensor({0.0, 1.0, 1.0, 0.0, 0.0, 1.0}, at::kDouble)));
  // A NaN wins its target (as torch's amax does).
  at::Tensor with_nan = at::tensor({1.0, NAN, 3.0}, at::kDouble);
  auto [m2, a2] = limoe::ops::scatter_max(with_nan, at::zeros({3}, at::kLong), 1);
  CHECK(std::isnan(m2[0].item<double>()));
  CHECK(a2[0].item<int64_t>() == 1);
}

TEST_CASE("scatter_reduce and segment_mean gradients equal central differences",
          "[ops][scatter][grad]") {
  at::Tensor src = at::randn({40, 3}, at::kDouble);
  at::Tensor index = at::randint(0, 9, {40}, at::kLong);
  for (std::string reduce : {"sum", "mean", "max"}) {
    DYNAMIC_SECTION(reduce) {
      auto f = [&](const std::vector<at::Tensor>& in) {
        return limoe::ops::scatter_reduce(in[0], index, 9, reduce);
      };
      CHECK(limoe::test::gradient_error(f, {src}, 0) < 1e-6);
    }
  }
  SECTION("segment_mean with skipped rows") {
    at::Tensor ids = at::randint(-1, 7, {40}, at::kLong);
    auto f = [&](const std::vector<at::Tensor>& in) {
      return limoe::ops::segment_mean(in[0], ids, 7);
    };
    CHECK(limoe::test::gradient_error(f, {src}, 0) < 1e-6);
  }
}

TEST_CASE("segment_mean equals a slow loop and skips negative ids", "[ops][segment_mean]") {
  for (auto dtype : {at::kFloat, at::kDouble}) {
    for (int64_t n : {0, 1, 9, 400}) {
      DYNAMIC_SECTION("dtype " << dtype << " N " << n) {
        const int64_t segments = 11;
        at::Tensor feats = at::randn({n, 4}, at::kDouble).to(dtype);
        at::Tensor ids = at::randint(-2, segments, {n}, at::kLong);
        at::Tensor out = limoe::ops::segment_mean(feats, ids, segments);
        at::Tensor want = at::zeros({segments, 4}, at::kDouble);
        std::vector<int64_t> count(segments, 0);
        auto fa = feats.to(at::kDouble).contiguous();
        for (int64_t i = 0; i < n; ++i) {
          const int64_t s = ids[i].item<int64_t>();
          if (s < 0) continue;
          want[s] += fa[i];
          ++count[s];
        }
        for (int64_t s = 0; s < segments; ++s)
          if (count[s]) want[s] /= static_cast<double>(count[s]);
        const double tol = dtype == at::kFloat ? 1e-5 : 1e-12;
        CHECK(at::allclose(out.to(at::kDouble), want, tol, tol));
      }
    }
  }
  // Hand-computed: rows 0 and 2 in segment 1, row 1 skipped, segment 0 empty.
  at::Tensor out = limoe::ops::segment_mean(at::tensor({1.0, 100.0, 3.0}, at::kDouble),
                                            at::tensor({1, -1, 1}, at::kLong), 2);
  CHECK(at::equal(out, at::tensor({0.0, 2.0}, at::kDouble)));
}

TEST_CASE("scatter ops reject bad input, naming the argument", "[ops][scatter][errors]") {
  using limoe::ops::scatter_reduce;
  at::Tensor src = at::randn({4, 2});
  at::Tensor index = at::tensor({0, 1, 2, 3}, at::kLong);
  LIMOE_REQUIRE_THROWS_WITH_ALL(scatter_reduce(src, index, 4, "min"), "reduce", "\"min\"");
  LIMOE_REQUIRE_THROWS_WITH_ALL(scatter_reduce(src, index, 3, "sum"), "index[3] = 3",
                                "outside");
  LIMOE_REQUIRE_THROWS_WITH_ALL(scatter_reduce(src, -index, 4, "sum"), "index[1] = -1");
  LIMOE_REQUIRE_THROWS_WITH_ALL(scatter_reduce(src, index.to(at::kInt), 4, "sum"), "index",
                                "Long");
  LIMOE_REQUIRE_THROWS_WITH_ALL(scatter_reduce(src, index.slice(0, 0, 3), 4, "sum"), "index",
                                "[3]");
  LIMOE_REQUIRE_THROWS_WITH_ALL(scatter_reduce(src.to(at::kInt), index, 4, "sum"), "src",
                                "float32 or float64");
  LIMOE_REQUIRE_THROWS_WITH_ALL(scatter_reduce(at::randn({4, 2, 2}), index, 4, "sum"), "src",
                                "[N, C]");
  LIMOE_REQUIRE_THROWS_WITH_ALL(scatter_reduce(src, index, -1, "sum"), "size");
  LIMOE_REQUIRE_THROWS_WITH_ALL(limoe::ops::segment_mean(src, index, 2), "segment_ids[2] = 2");
}

TEST_CASE("scatter ops are bit-identical for 1 and 2 threads", "[ops][scatter][determinism]") {
  at::Tensor src = at::randn({100000, 8});
  at::Tensor index = at::randint(0, 3000, {100000}, at::kLong);
  at::Tensor grad = at::randn({3000, 8});
  for (std::string reduce : {"sum", "mean", "max"}) {
    auto run = [&] {
      at::Tensor x = src.clone().requires_grad_(true);
      at::Tensor out = limoe::ops::scatter_reduce(x, index, 3000, reduce);
      out.backward(grad);
      return std::make_pair(out.detach(), x.grad());
    };
    limoe::test::check_pair_same_at_1_and_2_threads(run);
  }
}
